"""Particle generation: sizes by mass from a gradation, clumps from the database, placement, the sample database."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from pavedem.scenarios.generate import (
    GenerationError,
    add_particles,
    check_database,
    draw_sizes,
    make_particles,
    parse_size_class,
    place_particles,
    sample_build_fingerprint,
    sample_database,
)
from pavedem.scenarios.gradation import Gradation

SMA = Gradation.builtin("SMA 11 S")
#: sizes the gen_db fixture's size classes (5.6-8, 8-11.2 mm) serve
SERVED = {"name": "served", "sieves_mm": [5.6, 8.0, 11.2], "passing_pct": [0.0, 40.0, 100.0]}


def _moments(a: float, b: float) -> tuple[float, float]:
    """E[d^2], E[d^4] under the number density ~ d^-3 on [a, b] (mass uniform in log d)."""
    z = a**-2 - b**-2
    return 2.0 * math.log(b / a) / z, (b * b - a * a) / z


def _mass_shares(sizes, edges):
    m = sizes**2
    return np.array([m[(sizes >= lo) & (sizes <= hi)].sum() for lo, hi in edges]) / m.sum()


# --------------------------------------------------------------------------------------------------
# sizes
# --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_count_target_matches_the_gradation_by_mass(seed):
    n = 4000
    sizes, info = draw_sizes(SMA, seed, count=n, cutoff_mm=2.0, return_info=True)
    edges, frac, counts = info["edges_mm"], info["mass_fraction"], info["counts"]
    assert len(sizes) == n and counts.sum() == n
    assert np.all(np.diff(sizes) <= 0) and sizes.min() >= 2.0 and sizes.max() <= 16.0
    assert info["dropped_fraction"] == pytest.approx(SMA.passing(2.0) / 100)
    mean = np.array([_moments(a, b)[0] for a, b in edges])
    second = np.array([_moments(a, b)[1] for a, b in edges])
    # nominal mass shares of the integer counts: the gradation up to the rounding of the counts
    expected = counts * mean / (counts * mean).sum()
    np.testing.assert_allclose(expected, frac, atol=1.0 / counts.min())
    # sampled shares: within 4 standard deviations (delta method on M_k / sum M)
    got = _mass_shares(sizes, edges)
    var_m = counts * (second - mean**2)  # variance of each interval's mass
    total = (counts * mean).sum()
    sd = np.sqrt((1 - expected) ** 2 * var_m + expected**2 * (var_m.sum() - var_m)) / total
    assert np.all(np.abs(got - expected) <= 4 * sd), (got, expected, sd)
    # inside each interval the mass is uniform in log d: half of it below the geometric middle
    for (a, b), k in zip(edges, counts, strict=True):
        inside = sizes[(sizes >= a) & (sizes <= b)]
        half = (inside[inside < math.sqrt(a * b)] ** 2).sum() / (inside**2).sum()
        m1, m2 = _moments(a, b)
        assert abs(half - 0.5) <= 4 * 0.5 * math.sqrt(m2 / k) / m1, (a, b, half)


def test_drawn_curve_follows_the_passing_curve_between_sieves():
    """The mass-weighted distribution of the sizes against the log-interpolated curve, at many sizes."""
    sizes = draw_sizes(SMA, 7, count=6000, cutoff_mm=2.0)
    grid = np.geomspace(2.0, 16.0, 40)
    m = sizes**2
    drawn = np.array([m[sizes <= d].sum() for d in grid]) / m.sum()
    curve = (SMA.passing(grid) - SMA.passing(2.0)) / (100 - SMA.passing(2.0))
    assert np.max(np.abs(drawn - curve)) < 0.03


def test_solid_area_target():
    area = 0.02  # m^2 per unit thickness
    sizes, info = draw_sizes(SMA, 3, solid_area_m2=area, cutoff_mm=2.0, area_factor=0.6, return_info=True)
    drawn = 0.6 * np.pi / 4 * (sizes * 1e-3) ** 2
    assert info["solid_area_m2"] == pytest.approx(drawn.sum())
    # every interval is filled to its share within half a particle of the largest size there
    for (a, b), f in zip(info["edges_mm"], info["mass_fraction"], strict=True):
        inside = drawn[(sizes >= a) & (sizes <= b)].sum()
        assert abs(inside - f * area) <= 0.5 * 0.6 * np.pi / 4 * (b * 1e-3) ** 2
    # the mass split follows the gradation within sampling error
    got = _mass_shares(sizes, info["edges_mm"])
    np.testing.assert_allclose(got, info["mass_fraction"], atol=0.01)


def test_sizes_depend_only_on_the_draw_arguments():
    a = draw_sizes(SMA, 11, count=300, cutoff_mm=4.0)
    np.testing.assert_array_equal(a, draw_sizes(SMA, 11, count=300, cutoff_mm=4.0))
    np.testing.assert_array_equal(a, draw_sizes("SMA 11 S", 11, count=300, cutoff_mm=4.0))
    assert not np.array_equal(a, draw_sizes(SMA, 12, count=300, cutoff_mm=4.0))
    assert a.min() >= 4.0


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({}, "give exactly one target"),
        ({"count": 10, "solid_area_m2": 1.0}, "give exactly one target"),
        ({"count": 0}, r"count = 0: expected an integer >= 1"),
        ({"solid_area_m2": -1.0}, r"solid_area_m2 = -1.0: expected a solid area > 0"),
        ({"count": 5, "cutoff_mm": 20.0}, r"cutoff_mm = 20: expected a size below the largest sieve"),
        ({"count": 5, "area_factor": 1.5}, r"area_factor = 1.5"),
        ({"solid_area_m2": 1e3, "cutoff_mm": 0.0}, r"needs about .* particles"),
    ],
)
def test_bad_size_draws(kwargs, message):
    with pytest.raises(GenerationError, match=message) as exc:
        draw_sizes(SMA, 0, **kwargs)
    assert "\n" not in str(exc.value)


def test_bad_gradation_is_a_generation_error():
    with pytest.raises(GenerationError, match="passing_pct = .* non-decreasing values, but 50 follows 60"):
        draw_sizes({"sieves_mm": [1, 2, 4], "passing_pct": [0, 60, 50]}, 0, count=5)


# --------------------------------------------------------------------------------------------------
# particles
# --------------------------------------------------------------------------------------------------
def test_parse_size_class():
    assert parse_size_class("8-11.2") == (8.0, 11.2)
    assert parse_size_class("2-5.6 mm") == (2.0, 5.6)
    assert parse_size_class(None) is None and parse_size_class("fine") is None and parse_size_class("8-4") is None


def test_discs_and_clumps_get_the_same_sizes(gen_db):
    sizes = draw_sizes(SERVED, 4, count=40)
    discs = make_particles("discs", sizes, seed=1, density=2650.0, thickness=0.01)
    clumps = make_particles("clumps", sizes, seed=1, density=2650.0, thickness=0.01, database=gen_db)
    np.testing.assert_array_equal(discs.sizes_m, clumps.sizes_m)
    np.testing.assert_allclose(discs.radius_m, sizes * 0.5e-3)
    np.testing.assert_allclose(discs.mass_kg, 2650.0 * 0.01 * np.pi * discs.radius_m**2)


def test_clumps_are_scaled_to_their_circumscribed_diameter(gen_db):
    from pavedem.database.read import get_particle
    from pavedem.shape.geometry import principal_frame
    from pavedem.shape.templates import template_size

    sizes = draw_sizes(SERVED, 5, count=40)
    density, thickness = 2500.0, 0.02
    ps = make_particles("clumps", sizes, seed=2, density=density, thickness=thickness, database=gen_db)
    assert ps.kind == "clumps" and len(ps) == 40 and ps.template_index.tolist() == list(range(40))
    ratios = []
    for k, (peb, mass, inertia) in enumerate(ps.templates):
        size = sizes[k] * 1e-3
        centre = -ps.centre_offset[k]
        # the pebble union's enclosing circle about the outline's circumscribed centre
        reach = np.max(np.hypot(peb[:, 0] - centre[0], peb[:, 1] - centre[1]) + peb[:, 2])
        ratios.append(2 * reach / size)
        assert ps.radius_m[k] == pytest.approx(max(size / 2, reach))
        # the outline itself, scaled by the pebbles' factor: circumscribed diameter = drawn size, about `centre`
        rec = get_particle(gen_db, ps.uuids[k])
        stored = next(t for t in rec["templates"] if t["method"] == "bubblepack")
        s = peb[0, 2] / (stored["pebbles"][0, 2] * 1e-3)  # template mm -> m at this size
        local, _ = principal_frame(rec["contour"])
        outline = local * 1e-3 * s
        assert template_size(outline) == pytest.approx(size, rel=1e-9)
        assert np.max(np.hypot(*(outline - centre).T)) == pytest.approx(size / 2, rel=1e-6)
        np.testing.assert_allclose(peb, stored["pebbles"] * 1e-3 * s)
        # mass and inertia from the outline
        assert mass == pytest.approx(density * thickness * stored["area_mm2"] * (1e-3 * s) ** 2)
        assert inertia == pytest.approx(density * thickness * stored["polar_inertia_mm4"] * (1e-3 * s) ** 4)
        assert ps.mass_kg[k] == mass and ps.inertia_kg_m2[k] == inertia
        # the pebble union's circumscribed circle differs from the outline's by at most their Hausdorff distance
        assert abs(2 * reach - size) <= 2 * stored["hausdorff_mm"] * 1e-3 * s + 1e-12
        # the template's size class holds the size
        lo, hi = parse_size_class(ps.labels[k]["size_class"])
        assert lo <= sizes[k] <= hi
    assert max(ratios) <= 1.001  # pebbles lie inside the outline (a hair out at most)


def test_template_choice_is_seeded_and_filtered(gen_db):
    sizes = draw_sizes(SERVED, 6, count=30)
    a = make_particles("clumps", sizes, seed=3, density=2650.0, database=gen_db)
    b = make_particles("clumps", sizes, seed=3, density=2650.0, database=gen_db)
    c = make_particles("clumps", sizes, seed=4, density=2650.0, database=gen_db)
    assert a.uuids == b.uuids and a.uuids != c.uuids
    for (p, m, j), (q, n, i) in zip(a.templates, b.templates, strict=True):
        np.testing.assert_array_equal(p, q)
        assert (m, j) == (n, i)
    # the digest a run's manifest records: the same particles, the same digest; one pebble moved, another
    assert a.sha256() == b.sha256() != c.sha256()
    poses = np.zeros(len(sizes))
    assert a.sha256(poses) != a.sha256(poses + 1e-12)
    a.templates[0][0][0, 0] = np.nextafter(a.templates[0][0][0, 0], np.inf)
    assert a.sha256() != b.sha256()
    basalt = make_particles("clumps", sizes, seed=3, density=2650.0, database=gen_db, where={"mineral": "basalt"})
    assert {lab["mineral"] for lab in basalt.labels} == {"basalt"}
    after = make_particles(
        "clumps", sizes, seed=3, density=2650.0, database=gen_db, where={"abrasion": "after", "source": "generated"}
    )
    assert {lab["abrasion"] for lab in after.labels} == {"after"}


def test_unserved_sizes_and_bad_databases(gen_db, gen_db_unlabelled, tmp_path):
    with pytest.raises(
        GenerationError,
        match=r"size 3 mm: no bubblepack template of a size class containing it .*"
        r"size classes present: \['5.6-8', '8-11.2'\]",
    ) as exc:
        make_particles("clumps", [9.0, 3.0], seed=0, density=2650.0, database=gen_db)
    assert "\n" not in str(exc.value) and "class_match = false" in str(exc.value)
    ps = make_particles("clumps", [9.0, 3.0], seed=0, density=2650.0, database=gen_db, class_match=False)
    assert ps.labels[0]["size_class"] == "8-11.2" and len(ps) == 2
    with pytest.raises(GenerationError, match=r"size classes present: none"):
        make_particles("clumps", [9.0], seed=0, density=2650.0, database=gen_db_unlabelled)
    assert (
        len(make_particles("clumps", [9.0], seed=0, density=2650.0, database=gen_db_unlabelled, class_match=False)) == 1
    )
    with pytest.raises(
        GenerationError, match=r"where = \{'source': 'gan'\}: matches no particle .*present: source \['generated'\]"
    ):
        make_particles("clumps", [9.0], seed=0, density=2650.0, database=gen_db, where={"source": "gan"})
    with pytest.raises(GenerationError, match="no such file"):
        make_particles("clumps", [9.0], seed=0, density=2650.0, database=tmp_path / "nope.sqlite")
    with pytest.raises(GenerationError, match="database = None"):
        make_particles("clumps", [9.0], seed=0, density=2650.0)
    with pytest.raises(GenerationError, match="kind = 'balls'"):
        make_particles("balls", [9.0], seed=0, density=2650.0)
    with pytest.raises(GenerationError, match="density = -1"):
        make_particles("discs", [9.0], seed=0, density=-1)


def test_check_database_lists_problems_without_raising(
    gen_db, gen_db_unlabelled, gen_db_no_templates, gen_db_empty, tmp_path
):
    assert check_database(gen_db, [6.0, 10.0]) == []
    assert check_database(gen_db, gradation=SERVED) == []
    assert check_database(gen_db, gradation="8/11", where={"mineral": "greywacke"}) == []
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"this is not a database at all")
    cases = {
        "missing": (check_database(tmp_path / "nope.sqlite", [6.0]), "no such file"),
        "junk": (check_database(junk, [6.0]), "not a pavedem database"),
        "empty": (check_database(gen_db_empty, [6.0]), "holds no particles"),
        "no templates": (check_database(gen_db_no_templates, [6.0]), "have no bubblepack templates"),
        "edt": (check_database(gen_db, [6.0], method="edt"), "have no edt templates"),
        "filter": (check_database(gen_db, [6.0], where={"mineral": "granite"}), "matches no particle"),
        "bad key": (check_database(gen_db, [6.0], where={"colour": "red"}), "cannot filter by 'colour'"),
        "sizes": (check_database(gen_db, [2.5, 3.0, 6.0]), "2 drawn sizes (2.5-3 mm) are not served"),
        "unlabelled": (check_database(gen_db_unlabelled, gradation="5/8"), "size classes present: none"),
    }
    for name, (problems, text) in cases.items():
        assert len(problems) == 1 and text in problems[0], (name, problems)
        assert "\n" not in problems[0]
    problems = check_database(gen_db, gradation=SMA, cutoff_mm=2.0)  # one message per uncovered range
    assert len(problems) == 2 and "needs sizes 2-5.6 mm, which no size class serves" in problems[0]
    assert "needs sizes 11.2-16 mm" in problems[1]
    # the upper gap alone
    problems = check_database(gen_db, gradation={"sieves_mm": [5.6, 11.2, 16], "passing_pct": [0, 50, 100]})
    assert len(problems) == 1 and "needs sizes 11.2-16 mm" in problems[0]
    assert check_database(gen_db, gradation=SMA, cutoff_mm=2.0, class_match=False) == []


# --------------------------------------------------------------------------------------------------
# placement
# --------------------------------------------------------------------------------------------------
def _assert_no_overlap(centres, radii, region):
    d = np.hypot(*(centres[:, None, :] - centres[None, :, :]).transpose(2, 0, 1))
    gap = d - (radii[:, None] + radii[None, :])
    np.fill_diagonal(gap, np.inf)
    assert gap.min() >= -1e-12
    xmin, xmax, ymin, ymax = region
    assert np.all(centres[:, 0] - radii >= xmin - 1e-12) and np.all(centres[:, 0] + radii <= xmax + 1e-12)
    assert np.all(centres[:, 1] - radii >= ymin - 1e-12) and np.all(centres[:, 1] + radii <= ymax + 1e-12)


@pytest.mark.parametrize("kind", ["discs", "clumps"])
def test_placement_without_overlap_and_in_the_world(kind, gen_db):
    from pavedem.dem import World

    thickness = 0.05
    sizes = draw_sizes(SERVED, 8, count=120)
    ps = make_particles(kind, sizes, seed=8, density=2650.0, thickness=thickness, database=gen_db)
    region = (0.0, 0.12, 0.0, 0.25)
    x, y, theta = place_particles(ps, region, seed=9)
    centres = ps.circle_centres(x, y, theta)
    _assert_no_overlap(centres, ps.radius_m, region)
    if kind == "clumps":
        assert theta.std() > 1.0 and np.all((theta >= 0) & (theta < 2 * np.pi))
    else:
        np.testing.assert_array_equal(centres, np.column_stack([x, y]))
    w = World(dt=1e-6, thickness=thickness)
    ids = add_particles(w, ps, x, y, theta)
    assert len(ids) == len(ps) == w.n_bodies
    np.testing.assert_allclose(w.positions, np.column_stack([x, y]), rtol=0, atol=1e-15)
    np.testing.assert_allclose(w.masses, ps.mass_kg, rtol=1e-9)
    # every element of every body lies inside the circle that was placed for it
    el = w.elements
    body = el[:, 3].astype(int)
    reach = np.hypot(el[:, 0] - centres[body, 0], el[:, 1] - centres[body, 1]) + el[:, 2]
    assert np.all(reach <= ps.radius_m[body] * (1 + 1e-9))
    # same seed, same poses; another seed, other poses
    again = place_particles(ps, region, seed=9)
    for a, b in zip((x, y, theta), again, strict=True):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(x, place_particles(ps, region, seed=10)[0])


def test_placement_errors():
    from pavedem.dem import World

    ps = make_particles("discs", draw_sizes(SERVED, 8, count=200), seed=0, density=2650.0)
    with pytest.raises(GenerationError, match=r"cannot hold 200 particles without overlap .*enlarge the region") as exc:
        place_particles(ps, (0.0, 0.05, 0.0, 0.05), seed=0, max_attempts=200)
    assert "\n" not in str(exc.value)
    with pytest.raises(GenerationError, match="cannot hold the largest particle"):
        place_particles(ps, (0.0, 0.005, 0.0, 1.0), seed=0)
    with pytest.raises(GenerationError, match="expected xmin < xmax"):
        place_particles(ps, (1.0, 0.0, 0.0, 1.0), seed=0)
    x, y, t = place_particles(ps, (0.0, 0.3, 0.0, 0.3), seed=0)
    with pytest.raises(GenerationError, match="differs from the world's"):
        add_particles(World(dt=1e-6, thickness=0.1), ps, x, y, t)


# --------------------------------------------------------------------------------------------------
# the sample database
# --------------------------------------------------------------------------------------------------
def test_sample_database_is_built_once_and_cached(tmp_path):
    from pavedem.database.read import stats

    path = sample_database(tmp_path, n_particles=32)
    assert path.parent == tmp_path and path.is_file()
    # named by the code and libraries that built it: a cache from other code is not read
    assert path.stem.endswith(f"-n32-{sample_build_fingerprint()}")
    assert [p.name for p in tmp_path.iterdir() if not p.name.startswith(".")] == [path.name]
    assert not any(p.name.startswith(".sample-build-") for p in tmp_path.iterdir())
    s = stats(path)
    assert s["n_particles"] == 32 and s["templates"]["bubblepack"]["n"] == 32
    assert s["by_label"]["source"] == {"generated": 32}
    assert set(s["by_label"]["size_class"]) == {"2-5.6", "5.6-8", "8-11.2", "11.2-16"}
    assert set(s["by_label"]["mineral"]) == {"basalt", "greywacke"}
    mtime = path.stat().st_mtime_ns
    t0 = time.perf_counter()
    assert sample_database(tmp_path, n_particles=32) == path
    assert time.perf_counter() - t0 < 0.5 and path.stat().st_mtime_ns == mtime
    # it serves the 2-16 mm part of SMA 11 S, with clumps whose pebbles reach the circumscribed circle closely
    assert check_database(path, gradation=SMA, cutoff_mm=2.0) == []
    sizes = draw_sizes(SMA, 0, count=100, cutoff_mm=2.0)
    ps = make_particles("clumps", sizes, seed=0, density=2650.0, database=path)
    reach = np.array(
        [
            np.max(np.hypot(*(p[:, :2] + o).T) + p[:, 2])
            for (p, _, _), o in zip(ps.templates, ps.centre_offset, strict=True)
        ]
    )
    ratio = 2 * reach / ps.sizes_m
    assert ratio.max() <= 1.001 and ratio.min() >= 0.9 and np.median(ratio) >= 0.99
