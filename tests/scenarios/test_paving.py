"""The paving scenario on small layers: tool geometry, forces only in contact, pre-compaction, work, energy
balance, the floating screed, the comparison table, and bad values refused before anything runs."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from pavedem.dem import ContactModel, Velocity, World, place_discs
from pavedem.scenarios import ScenarioError, run, scenario_from_dict
from pavedem.scenarios.paving import (
    PaverKinematics,
    ToolGeometry,
    drift,
    impacts_per_position,
    work_measures,
)

E = 5.5e6


def _contact(pair, mu):
    return {"pair": pair, "law": "pfc-linear", "emod": E, "kratio": 2.0, "damping_ratio": 0.2, "friction": mu}


def small_scenario(screed="held", weight=600.0, seed=1, **pave):
    """About 110 discs of 5.6-8 mm laid 2.5 cm loose over 0.2 m; a 5 cm screed at 1.8 cm."""
    return {
        "name": "pave-test",
        "seed": seed,
        "engine": {"threads": 1, "track_energy": True},
        "contacts": [_contact(["aggregate", "aggregate"], 0.7), _contact(["aggregate", "wall"], 0.5)],
        "particles": {"kind": "discs", "gradation": "5/8"},
        "geometry": [
            {
                "kind": "paver",
                "layer_length": 0.2,
                "layer_thickness": 0.025,
                "side_height": 0.08,
                "screed_height": 0.018,
                "screed_length": 0.05,
                "screed_thickness": 0.015,
                "attack_rise": 0.001,
                "nose_radius": 0.004,
                "tamper_width": 0.01,
                "tamper_height": 0.05,
                "chamfer_width": 0.004,
                "chamfer_height": 0.004,
                "tamper_stroke": 0.003,
                "start_x": -0.01,
            }
        ],
        "stages": [
            {
                "kind": "fill",
                "region": [0.0, 0.2, 0.0, 0.0],
                "bed_height": 0.025,
                "solid_fraction": 0.8,
                "ke_ratio": 1e-3,
                "max_seconds": 1.0,
            },
            {
                "kind": "pave",
                "speed_scale": 4.0,
                "screed": screed,
                "screed_weight": weight,
                "ahead_length": 0.075,
                **pave,
            },
        ],
        "recorders": {"walls": {"every": 10}, "energy": {"every": 500}, "contacts": None},
        "outputs": {"frames": False, "snapshots": False, "picture": False},
        "analyses": [{"kind": "paving", "steady_bins": 6, "ahead_gap": 0.01, "edge_margin": 0.01}],
    }


@pytest.fixture(scope="module")
def held(tmp_path_factory):
    sc = scenario_from_dict(small_scenario(), source="test.toml")
    return run(sc, out=tmp_path_factory.mktemp("pave"), progress=False)


# --------------------------------------------------------------------------------------------- geometry
def test_tool_shapes_chamfer_and_angle_of_attack():
    g = ToolGeometry(
        screed_length=0.33,
        screed_thickness=0.03,
        attack_rise=0.004,
        nose_radius=0.01,
        tamper_width=0.02,
        tamper_height=0.1,
        chamfer_width=0.01,
        chamfer_height=0.01,
        gap=0.005,
    )
    t = g.tamper_polygon(0.0, 0.05)
    # the chamfer cuts the leading (+x) bottom corner: no vertex at (x_front, bottom)
    assert not np.any(np.all(np.isclose(t, [0.02, 0.05]), axis=1))
    assert np.any(np.all(np.isclose(t, [0.01, 0.05]), axis=1)) and np.any(np.all(np.isclose(t, [0.02, 0.06]), axis=1))
    s = g.screed_polygon(0.0, 0.04)
    bottom_front = s[1]
    # the bottom rises towards the leading edge by the angle of attack
    assert bottom_front[1] > 0.04
    assert math.degrees(g.attack_angle) == pytest.approx(math.degrees(math.atan(0.004 / 0.33)))
    assert g.paver_length == pytest.approx(0.355)
    # impacts per position n = f w / v: 20 Hz, 2 cm, 5 m/min
    assert impacts_per_position(20.0, 0.02, 5 / 60) == pytest.approx(4.8)


def test_work_measures_and_drift():
    t = np.arange(1, 11) * 1e-3
    step = np.arange(1, 11) * 100
    fx = np.zeros(10)
    fy = np.full(10, 3.0)
    m = work_measures(t, step, fx, fy, np.linspace(0.0, 9.0, 10))
    assert m["force_step_area"] == pytest.approx(3.0 * 1000)
    assert m["impulse_n_s_per_m"] == pytest.approx(3.0 * 0.01)
    assert m["work_j_per_m"] == pytest.approx(9.0)
    assert drift([5, 1, 2, 2, 2, 2]) == pytest.approx(0.0)
    assert drift([1, 1, 1, 2, 2, 4]) == pytest.approx(0.5)  # middle third 1.5, last 3


# --------------------------------------------------------------------------------------------- the engine
def _polygon_gap(points, r, poly):
    """Smallest distance between discs and a closed polygon's edges minus the radius (< 0: overlap)."""
    a = poly
    b = np.roll(poly, -1, axis=0)
    ab = b - a
    best = np.full(len(points), np.inf)
    for k in range(len(a)):
        t = np.clip(((points - a[k]) @ ab[k]) / (ab[k] @ ab[k]), 0.0, 1.0)
        d = np.hypot(*(points - (a[k] + t[:, None] * ab[k])).T)
        best = np.minimum(best, d)
    return best - r


def test_tool_forces_only_while_touching():
    rng = np.random.default_rng(3)
    r = np.sort(rng.uniform(0.0028, 0.004, 150))[::-1]
    w = World(dt=1.0, threads=1, track_energy=True)
    w.set_contact(
        "aggregate", "aggregate", ContactModel(emod=E, kratio=2.0, damping_n=0.2, damping_s=0.2, friction=0.7)
    )
    w.set_contact("aggregate", "wall", ContactModel(emod=E, kratio=2.0, damping_n=0.2, damping_s=0.2, friction=0.5))
    c = place_discs(r, (0.0, 0.2, 0.0, 0.09), seed=3)
    w.add_discs(c[:, 0], c[:, 1], r, density=2650.0)
    w.add_wall([[-0.2, 0.0], [0.25, 0.0]])
    w.add_wall([[0.2, 0.0], [0.2, 0.1]])
    start = w.add_wall([[0.0, 0.1], [0.0, -0.01]])
    w.configure(dt=0.2 * w.critical_dt())
    w.settle(ke_per_body=1e-6, max_time=1.0, check_every=500)
    w.set_wall_motion(start, Velocity(vx=-0.3))
    g = ToolGeometry(
        screed_length=0.05,
        screed_thickness=0.015,
        attack_rise=0.001,
        nose_radius=0.004,
        tamper_width=0.01,
        tamper_height=0.05,
        chamfer_width=0.004,
        chamfer_height=0.004,
        gap=0.003,
    )
    kin = PaverKinematics(g, speed=0.3, frequency=60.0, stroke=0.003, screed_height=0.012, tamper_below_screed=-0.003)
    kin.add(w, x_trailing=-0.07)
    kin.start(w)
    touched = {"tamper": 0, "screed": 0}
    free = {"tamper": 0, "screed": 0}
    for _ in range(250):
        w.run(steps=80)
        el = w.elements
        for name, wid in (("tamper", kin.tamper), ("screed", kin.screed)):
            gap = _polygon_gap(
                el[:, :2],
                el[:, 2],
                w.wall_vertices(wid)[:-1]
                if np.allclose(w.wall_vertices(wid)[0], w.wall_vertices(wid)[-1])
                else w.wall_vertices(wid),
            ).min()
            s = w.wall_state(wid)
            f = math.hypot(s["fx"], s["fy"])
            if gap < -1e-9:
                touched[name] += 1
                assert f > 0, f"{name} overlaps material by {-gap:.3g} m but carries no force"
            elif gap > 1e-6:
                free[name] += 1
                assert f == 0.0, f"{name} is {gap:.3g} m clear of the material but carries {f:.3g} N/m"
    # both states occurred for both tools
    assert min(touched.values()) > 5 and min(free.values()) > 5, (touched, free)


# --------------------------------------------------------------------------------------------- a pass
def test_pass_compacts_both_works_positive_energy_closes(held):
    f = held.figures
    assert f["tamper_work_j_per_m"] > 0 and f["screed_work_j_per_m"] > 0
    assert f["tamper_force_step_area"] > 0 and f["screed_force_step_area"] > 0
    assert f["solid_fraction_behind"] > f["solid_fraction_ahead"]
    # (not against the same window before the pass: a rained-in disc bed is near 2D close packing already and
    # the tools' shear dilates it; the shipped clump layers start looser)
    assert f["thickness_behind_m"] < f["thickness_ahead_m"]
    assert abs(f["energy_balance_error"]) < 0.03
    # forces were recorded with and without contact
    assert 0 < f["tamper_contact_fraction"] < 1
    for png in ("forces.png", "displacement.png", "force_chains.png", "steady_state.png", "solid_fraction.png"):
        assert (held.path / "figures" / png).stat().st_size > 1000
    assert (held.path / "figures" / "displacement.vtu").is_file()


def test_floating_screed_steadies_and_heavier_sinks_deeper(tmp_path):
    """A floating screed alone (tamper raised clear) sinks until the layer carries its weight and then holds
    its height; a 4x heavier one settles deeper. (In this 3-grain disc layer both end up riding on about one
    grain layer, so their solid fractions behind are not compared here.)"""
    recs = {}
    for weight in (100.0, 400.0):
        d = small_scenario(screed="floating", weight=weight, servo_gain=1e-3)
        d["geometry"][0].update(tamper_below_screed=-0.03, screed_height=0.022)
        sc = scenario_from_dict(d, source="t.toml")
        recs[weight] = run(sc, out=tmp_path, progress=False, record_name=f"w{int(weight)}").figures
    light, heavy = recs[100.0], recs[400.0]
    for f in (light, heavy):
        assert 0.7 < f["screed_load_over_weight"] < 1.3, f["screed_load_over_weight"]
        assert abs(f["screed_dy_last_third_m"]) < 0.2 * abs(f["screed_dy_first_two_thirds_m"])
        assert f["screed_work_j_per_m"] > 0
    assert heavy["screed_final_dy_m"] < light["screed_final_dy_m"] - 3e-3


# --------------------------------------------------------------------------------------------- bad values
@pytest.mark.parametrize(
    "change, key",
    [
        (lambda d: d["geometry"][0].update(tamper_stroke=0.03), "tamper_stroke"),
        (lambda d: d["stages"][1].update(paving_speed=0.0), "paving_speed"),
        (lambda d: d["geometry"][0].update(start_x=0.1), "start_x"),
        (
            lambda d: d["particles"].update(
                kind="clumps", gradation={"sieves_mm": [22.4, 31.5], "passing_pct": [0, 100]}
            ),
            "database",
        ),
    ],
)
def test_bad_values_fail_before_running(change, key):
    d = small_scenario()
    change(d)
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(d, source="bad.toml")
    msg = str(err.value)
    assert key in msg and all(line.startswith("bad.toml: ") for line in msg.splitlines())


# --------------------------------------------------------------------------------------------- compare
def _fake_record(folder: Path, gradation: str, seed: int, tamper: float, screed: float) -> Path:
    folder.mkdir(parents=True)
    figures = {
        "tamper_work_j_per_m": tamper,
        "screed_work_j_per_m": screed,
        "tamper_force_step_area": 10 * tamper,
        "screed_force_step_area": 10 * screed,
        "solid_fraction_ahead": 0.7,
        "solid_fraction_behind": 0.8,
        "thickness_behind_m": 0.04,
        "elements": 10,
    }
    stages = [{"kind": "fill", "particles": 5, "dropped_mass_fraction": 0.25, "cutoff_mm": 2.0}, {"kind": "pave"}]
    (folder / "manifest.json").write_text(
        json.dumps(
            {"scenario": {"particles": {"gradation": gradation}}, "seed": seed, "figures": figures, "stages": stages}
        )
    )
    return folder


def test_compare_groups_by_gradation_and_gives_ratios(tmp_path):
    from pavedem.scenarios.compare import CompareError, compare

    runs = tmp_path / "runs"
    for seed, (a, b) in enumerate([(3.0, 2.0), (5.0, 2.0), (4.0, 2.0)]):
        _fake_record(runs / f"sma{seed}", "SMA 11 S", seed, a, 1.0)
        _fake_record(runs / f"ac{seed}", "AC 11 D S", seed, b, 1.0)
    s = compare([runs], tmp_path / "cmp")
    assert s["groups"]["SMA 11 S"]["tamper_work_j_per_m"]["mean"] == pytest.approx(4.0)
    assert s["groups"]["SMA 11 S"]["tamper_work_j_per_m"]["std"] == pytest.approx(1.0)
    r = s["ratio"]
    assert (r["numerator"], r["denominator"]) == ("SMA 11 S", "AC 11 D S")
    assert r["values"]["tamper_work_j_per_m"]["ratio"] == pytest.approx(2.0)
    assert r["values"]["tamper_force_step_area"]["paper"] == pytest.approx(8.87 / 5.42)
    for name in ("compare.csv", "compare.md", "compare.json", "compare.png"):
        assert (tmp_path / "cmp" / name).is_file()
    with pytest.raises(CompareError):
        compare([tmp_path / "nothing"], tmp_path / "cmp2")
