"""The repose-angle test: the profile measurement on synthetic piles, and the test itself on small runs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pavedem.scenarios import ScenarioError, load_scenario, run, shipped
from pavedem.scenarios import repose as rp
from pavedem.scenarios.repose import measure_repose_angle

D = 0.0065  # grain size [m]


def triangle(
    angle_deg: float,
    half_base: float,
    x0: float = 0.0,
    n: int = 161,
    noise: float = 0.0,
    seed: int = 0,
    span: float = 0.4,
):
    """A (K, 2) surface of a triangular pile on a floor at 0, with Gaussian noise of sd ``noise`` [m]."""
    x = np.linspace(x0 - span, x0 + span, n)
    top = np.maximum(0.0, half_base - np.abs(x - x0)) * math.tan(math.radians(angle_deg))
    top = top + np.random.default_rng(seed).normal(0.0, noise, n) * (top > 0)
    return np.column_stack([x, top])


def packed_triangle(angle_deg: float, half_base: float, r: float, seed: int = 0):
    """Elements (E, 4) of discs on a hexagonal lattice (jittered radii) filling a triangular pile."""
    rng = np.random.default_rng(seed)
    t = math.tan(math.radians(angle_deg))
    rows = []
    dy = r * math.sqrt(3)
    j = 0
    while j * dy + r < half_base * t:
        y = r + j * dy
        x = np.arange(-half_base, half_base, 2 * r) + (r if j % 2 else 0.0)
        ok = (half_base - np.abs(x)) * t >= y + r * 0.5
        rows.append(np.column_stack([x[ok], np.full(ok.sum(), y)]))
        j += 1
    c = np.vstack(rows)
    rr = r * rng.uniform(0.9, 1.0, len(c))
    return np.column_stack([c, rr, np.arange(len(c))])


@pytest.mark.parametrize("angle", [22.0, 35.0, 45.0])
def test_noisy_triangle_gives_its_angle(angle):
    m = measure_repose_angle(triangle(angle, 0.2, noise=0.002, seed=int(angle)), 0.0, particle_size=D)
    assert m.is_pile and m.reason is None
    assert m.left.angle_deg == pytest.approx(angle, abs=1.5)
    assert m.right.angle_deg == pytest.approx(angle, abs=1.5)
    assert m.angle_deg == pytest.approx(angle, abs=1.0)
    assert m.left.r2 > 0.95 and m.right.r2 > 0.95
    assert m.left.points >= 8 and m.right.points >= 8
    # the crest and the toe are left out: the fitted span stays inside the flank
    assert -0.2 < m.left.x_range[0] < m.left.x_range[1] < 0.0 < m.right.x_range[0] < m.right.x_range[1] < 0.2
    # the toe is where the surface falls below 1.5 grain sizes (the noise moves it by a few bins)
    toe = 0.2 - 1.5 * D / math.tan(math.radians(angle))
    assert m.left.toe == pytest.approx(-toe, abs=3 * D) and m.right.toe == pytest.approx(toe, abs=3 * D)


def test_exact_triangle_and_asymmetric_flanks():
    m = measure_repose_angle(triangle(30.0, 0.2), 0.0, particle_size=D)
    assert m.angle_deg == pytest.approx(30.0, abs=1e-6)
    # different slopes on the two sides of the crest
    x = np.linspace(-0.4, 0.4, 321)
    top = np.where(
        x < 0, np.maximum(0, 0.1 + x * math.tan(math.radians(40))), np.maximum(0, 0.1 - x * math.tan(math.radians(25)))
    )
    m = measure_repose_angle(np.column_stack([x, top]), 0.0, particle_size=D)
    assert m.left.angle_deg == pytest.approx(40.0, abs=0.5)
    assert m.right.angle_deg == pytest.approx(25.0, abs=0.5)
    assert m.flank_difference_deg == pytest.approx(15.0, abs=1.0)


def test_crest_and_toe_shapes_do_not_bias_the_angle():
    """A rounded crest and a concave toe (as real repose slopes have) are dropped by the crest/toe fractions."""
    x = np.linspace(-0.35, 0.35, 281)
    t = math.tan(math.radians(33.0))
    h = np.maximum(0.0, 0.2 - np.abs(x)) * t
    h = np.where(np.abs(x) < 0.03, 0.2 * t - 0.015 - (x**2) / 0.12, h)  # rounded crest
    foot = 0.04 * t * np.exp(-(np.abs(x) - 0.16) / 0.02)  # a concave foot
    h = np.where(np.abs(x) > 0.16, foot, h)
    m = measure_repose_angle(np.column_stack([x, h]), 0.0, particle_size=D)
    assert m.angle_deg == pytest.approx(33.0, abs=1.5)


def test_disc_packing_from_elements():
    el = packed_triangle(30.0, 0.2, 0.003)
    m = measure_repose_angle(el, 0.0)
    assert m.particle_size == pytest.approx(0.0058, rel=0.1)
    assert m.angle_deg == pytest.approx(30.0, abs=2.0)
    assert m.left.r2 > 0.95 and m.right.r2 > 0.95
    # elements without body ids give the same surface
    m3 = measure_repose_angle(el[:, :3], 0.0)
    assert m3.angle_deg == pytest.approx(m.angle_deg, abs=1.0)


def test_pile_touching_the_walls():
    """A heap in a container: the flanks reach the walls above the toe height, the wall ends are dropped."""
    x = np.linspace(-0.069, 0.069, 139)
    t = math.tan(math.radians(28.0))
    top = 0.03 + (0.07 - np.abs(x)) * t
    surface = np.column_stack([x, top])
    m = measure_repose_angle(surface, 0.0, width=0.14, particle_size=D)
    assert m.left.at_boundary and m.right.at_boundary
    assert m.left.toe == pytest.approx(-0.07, abs=D) and m.right.toe == pytest.approx(0.07, abs=D)
    assert m.angle_deg == pytest.approx(28.0, abs=0.5)
    # a heap that spreads beyond the analysed width is cut at it
    m = measure_repose_angle(triangle(35.0, 0.3), 0.0, width=0.3, particle_size=D)
    assert m.left.at_boundary and m.right.at_boundary
    assert m.angle_deg == pytest.approx(35.0, abs=0.5)


def test_flat_bed_is_no_pile():
    rng = np.random.default_rng(4)
    x = np.linspace(-0.3, 0.3, 200)
    bed = np.column_stack([x, 0.04 + rng.normal(0, 0.001, len(x))])
    m = measure_repose_angle(bed, 0.0, particle_size=D)
    assert not m.is_pile
    assert m.reason.startswith("no pile") and "flat" in m.reason
    assert math.isnan(m.angle_deg) and math.isnan(m.left.angle_deg) and math.isnan(m.right.angle_deg)
    assert m.figures()["pile"] is False and "reason" in m.figures()
    # a single layer of grains spread over the floor is below the toe height: no pile either
    layer = np.column_stack([x, np.full(len(x), D)])
    m = measure_repose_angle(layer, 0.0, particle_size=D)
    assert not m.is_pile and "toe height" in m.reason
    # nothing at all
    m = measure_repose_angle(np.empty((0, 4)), 0.0)
    assert not m.is_pile and "no particles" in m.reason


def test_one_sided_pile_measures_the_real_flank():
    """A heap leaning on the left wall: its surface falls from the wall through the centre to a toe on the right."""
    x = np.linspace(-0.07, 0.35, 300)
    t = math.tan(math.radians(31.0))
    top = np.maximum(0.0, 0.18 - (x + 0.07)) * t
    m = measure_repose_angle(np.column_stack([x, top]), 0.0, width=0.7, particle_size=D)
    assert m.is_pile
    assert not m.left.ok and "falls towards the centre" in m.left.reason
    assert m.right.ok and m.right.angle_deg == pytest.approx(31.0, abs=0.5)
    assert m.angle_deg == pytest.approx(m.right.angle_deg)
    assert math.isnan(m.flank_difference_deg)


def test_short_flank_is_reported():
    m = measure_repose_angle(triangle(30.0, 0.02), 0.0, particle_size=D)
    assert not m.is_pile
    assert "too short" in m.left.reason and "too short" in m.right.reason


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="particle_size"):
        measure_repose_angle(triangle(30, 0.2), 0.0)
    with pytest.raises(ValueError, match="shape"):
        measure_repose_angle(np.zeros((5, 6)), 0.0)
    with pytest.raises(ValueError, match="outside"):
        measure_repose_angle(triangle(30, 0.2), 2.0, particle_size=D)
    with pytest.raises(ValueError, match="crest_drop"):
        measure_repose_angle(triangle(30, 0.2), 0.0, particle_size=D, crest_drop=0.6, toe_drop=0.5)
    with pytest.raises(ValueError, match="finite"):
        measure_repose_angle(np.array([[0.0, np.nan]]), 0.0, particle_size=D)


def test_the_profile_points_are_the_highest_elements_and_empty_bins_sit_on_the_floor():
    # a 45 degree pile of 2 mm bins on a floor at 0.01 m, nothing in the outermost bin of the left side
    x = np.arange(-0.029, 0.03, 0.002)
    top = 0.01 + np.maximum(0.0, 0.02 - np.abs(x))
    keep = x > -0.028
    m = measure_repose_angle(np.column_stack([x[keep], top[keep]]), 0.0, particle_size=0.002, floor=0.01,
                             width=0.06)  # fmt: skip
    assert len(m.profile_x) == 30  # 15 bins of 2 mm a side
    assert m.profile_x[0] == pytest.approx(-0.029) and m.profile_top[0] == 0.01  # empty: its centre, the floor
    assert np.array_equal(m.profile_x[1:], x[keep]) and np.array_equal(m.profile_top[1:], top[keep])


# ------------------------------------------------------------------------------------------ the test through the runner

#: Small, fast versions of the shipped files: an 8 cm fill (about 260 discs), E = 1 MPa (docs/repose.md: the
#: angle changes little between 0.5 and 50 MPa), a 0.1 m/s lift (flatter piles than the shipped 0.03 m/s, the
#: same ordering), no frames or pictures.
SMALL = [*rp.small_overrides(0.08), "contacts[0].emod=1e6", "contacts[1].emod=1e6", "stages[1].lift_speed=0.1"]


def small_run(tmp_path, model, mu_r, seed=1, extra=()):
    over = [*SMALL, *rp.model_overrides(model, "5/8", mu_r, seed), *extra]
    if model == "discs" and mu_r == 0:
        # discs without rolling resistance roll on over the plate: measure after 1 s instead of waiting
        over += ["stages[1].rest_timeout=measure", "stages[1].max_rest_seconds=1.0"]
    return run(load_scenario(shipped(f"repose-{model}"), overrides=over), out=tmp_path, progress=False)


def test_shipped_repose_files_validate():
    for name in ("repose-discs", "repose-clumps"):
        s = load_scenario(shipped(name))
        assert [g.kind for g in s.geometry] == ["hollow_cylinder"]
        assert [st.kind for st in s.stages] == ["fill", "lift"] and s.analyses[0].kind == "repose_angle"
        assert "stiffness" in s.scaling and "lift_speed" in s.scaling
    assert load_scenario(shipped("repose-clumps")).particles.kind == "clumps"


@pytest.fixture(scope="module")
def disc_runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("repose")
    return {mu: [small_run(tmp, "discs", mu, seed) for seed in (1, 2)] for mu in (0.0, 0.5)}


def test_disc_angle_rises_with_rolling_resistance(disc_runs):
    mean = {mu: np.mean([r.figures["angle_deg"] for r in runs]) for mu, runs in disc_runs.items()}
    assert mean[0.5] > mean[0.0] + 10.0, mean
    for runs in disc_runs.values():
        for r in runs:
            f = r.figures
            assert f["pile"] is True and 3.0 < f["angle_deg"] < 50.0
            assert (r.path / "figures" / "pile.png").stat().st_size > 0


def test_flanks_agree_and_nothing_is_lost(disc_runs):
    diffs = []
    for runs in disc_runs.values():
        for r in runs:
            f = r.figures
            lift = [s for s in r.manifest["stages"] if s["kind"] == "lift"][0]
            assert f["bodies_lost"] == 0 and f["bodies_on_plate"] == f["particles"]
            assert lift["bodies_before"] == lift["bodies_after"] == f["particles"]
            diffs.append(f["angle_left_deg"] - f["angle_right_deg"])
    # small piles (about 12 grains per flank) scatter by several degrees from flank to flank
    assert np.mean(np.abs(diffs)) < 8.0, diffs
    assert np.max(np.abs(diffs)) < 20.0, diffs


def test_clumps_hold_a_steeper_pile_than_discs_without_rolling_resistance(tmp_path, disc_runs):
    r = small_run(tmp_path, "clumps", 0.0, extra=["stages[0].bed_height=0.05"])
    f = r.figures
    assert f["elements"] > 3 * f["particles"] and f["bodies_lost"] == 0
    discs0 = np.mean([q.figures["angle_deg"] for q in disc_runs[0.0]])
    assert f["angle_deg"] > discs0 + 3.0, (f["angle_deg"], discs0)


@pytest.mark.parametrize(
    "override, key",
    [
        ("stages[1].lift_speed=0", "stages[1].lift_speed"),
        ("geometry[0].width=0.006", "geometry[0].width"),
        ("stages[0].bed_height=0.6", "geometry[0].wall_height"),
        ("geometry[0].wall_height=0.2", "geometry[0].wall_height"),
        ("geometry[0].plate_width=0.1", "geometry[0].plate_width"),
        ("analyses[0].toe_drop=0.9", "analyses[0].toe_drop"),
    ],
)
def test_bad_values_fail_before_running(override, key):
    with pytest.raises(ScenarioError) as err:
        load_scenario(shipped("repose-discs"), overrides=[override])
    text = str(err.value)
    assert key in text, text
    assert all(line.count(":") >= 2 for line in err.value.problems)


def test_lift_needs_the_cylinder():
    s = load_scenario(shipped("repose-discs"))
    data = s.resolved()
    data["geometry"] = [{"kind": "box", "name": "box", "width": 0.14, "height": 0.5}]
    from pavedem.scenarios import scenario_from_dict

    with pytest.raises(ScenarioError, match="hollow_cylinder"):
        scenario_from_dict(data, base_dir=s.base_dir)


# ------------------------------------------------------------------------------------------ calibration and figures
def test_calibration_bisects_to_the_target(monkeypatch, tmp_path):
    """A synthetic angle law angle = 20 + 20 mu (seed noise of 1 deg): the target 30 deg is at mu = 0.5."""
    calls = []

    def fake(path, vary, value, seeds, out, workers, overrides, progress):
        calls.append(value)
        rng = np.random.default_rng(int(value * 1e6))
        a = 20.0 + 20.0 * value + rng.normal(0.0, 1.0, 3)
        return {
            "value": value,
            "angles_deg": a.tolist(),
            "mean_deg": float(a.mean()),
            "std_deg": float(a.std(ddof=1)),
            "seeds": 3,
        }

    monkeypatch.setattr(rp, "_evaluate", fake)
    res = rp.calibrate("x.toml", 30.0, "rolling_friction", (0.0, 1.0), seeds=3, iterations=4, out=tmp_path)
    assert len(calls) == 6 and calls[:2] == [0.0, 1.0]
    assert res.bracket[0] <= res.value <= res.bracket[1]
    assert res.value == pytest.approx(0.5, abs=0.08)
    assert 0.005 < res.uncertainty < 0.1 and res.resolved
    assert (tmp_path / "calibration.json").exists() and (tmp_path / "calibration.png").exists()
    with pytest.raises(RuntimeError, match="outside"):
        rp.calibrate("x.toml", 60.0, "rolling_friction", (0.0, 1.0), out=tmp_path)
    with pytest.raises(ValueError, match="--vary"):
        rp.calibrate("x.toml", 30.0, "damping", out=tmp_path)


def test_angle_vs_mu_r_figure(tmp_path):
    rows = [
        {"model": "discs", "size": s, "mu_r": m, "angle_deg": 20 + 10 * m + k}
        for s in ("5/8", "8/11")
        for m in (0.25, 0.5)
        for k in (0, 1)
    ]
    rows += [{"model": "clumps", "size": "5/8", "mu_r": 0.0, "angle_deg": 27.0}]
    p = rp.draw_angle_vs_mu_r(rows, tmp_path / "f.png", lab={"5/8": 38.0})
    assert p.stat().st_size > 0
