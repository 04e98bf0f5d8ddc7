"""Import, duplicates, models, queries, draws: the database API against synthetic analysis folders."""

from __future__ import annotations

import json
import sqlite3

import numpy as np
import pavedem.database as db
import pytest
from synthetic_analysis import write_analysis_dir


def counts(path) -> dict[str, int]:
    con = sqlite3.connect(path)
    try:
        return {
            t: con.execute(f"SELECT count(*) FROM {t}").fetchone()[0]
            for t in ("particles", "templates", "images", "indices", "imports")
        }
    finally:
        con.close()


def test_init_creates_a_versioned_wal_database(tmp_path):
    path = tmp_path / "sub" / "new.sqlite"
    assert db.init_db(path) == db.SCHEMA_VERSION
    con = sqlite3.connect(path)
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert con.execute("PRAGMA user_version").fetchone()[0] == db.SCHEMA_VERSION
    assert con.execute("PRAGMA application_id").fetchone()[0] == db.APPLICATION_ID
    con.close()
    assert db.init_db(path) == db.SCHEMA_VERSION  # idempotent
    assert db.check_db(path).ok


def test_import_stores_particles_indices_templates_and_provenance(built_db, analysis_dir):
    import pyarrow.parquet as pq

    table = pq.read_table(analysis_dir / "particles.parquet").to_pylist()
    c = counts(built_db)
    assert c["particles"] == len(table) == 32 and c["templates"] == 64 and c["images"] == 4 and c["imports"] == 1
    rows = db.query(built_db, contours=True)
    npz = np.load(analysis_dir / "contours.npz")
    by_key = {r["contour_key"]: r for r in rows}
    for rec in table:
        got = by_key[rec["contour_key"]]
        assert (
            got["mineral"] == rec["mineral"]
            and got["size_class"] == rec["size_class"]
            and got["abrasion"] == rec["abrasion"]
        )
        assert got["image_sha256"] == rec["image_sha256"] and got["source"] == "generated"
        assert got["indices"]["circularity"] == rec["circularity"]  # exact
        np.testing.assert_array_equal(got["contour"], npz[rec["contour_key"]])
    con = sqlite3.connect(built_db)
    prov = con.execute("SELECT command, pavedem_version, created_utc, source_manifest, config FROM imports").fetchone()
    con.close()
    assert prov[0] and prov[1] and prov[2].endswith("Z")
    assert json.loads(prov[3])["command"] == "tests/synthetic_analysis.py:write_analysis_dir"
    assert json.loads(prov[4])["templates"] == [["bubblepack", {}], ["edt", {}]]
    s = db.stats(built_db)
    assert s["templates"]["bubblepack"]["coverage_min"] >= 0.95
    assert s["templates"]["bubblepack"]["outside_fraction_max"] <= 0.05
    assert s["by_label"]["mineral"] == {"basalt": 16, "greywacke": 16}


def test_get_particle_returns_templates_in_the_principal_frame(built_db):
    import shapely
    from pavedem.shape.geometry import principal_frame
    from pavedem.shape.templates import make_template

    uuid = db.query(built_db, limit=1)[0]["uuid"]
    rec = db.get_particle(built_db, uuid[:8])
    assert rec["uuid"] == uuid and {t["method"] for t in rec["templates"]} == {"bubblepack", "edt"}
    turned = 0
    for row in db.query(built_db):
        rec = db.get_particle(built_db, row["uuid"])
        local, props = principal_frame(rec["contour"])  # centroid at 0, major axis along +x
        outline = shapely.Polygon(local)
        for t in rec["templates"]:
            assert t["area_mm2"] == pytest.approx(props.area, rel=1e-12)
            assert t["polar_inertia_mm4"] == pytest.approx(props.polar_inertia, rel=1e-12)
            assert t["pebbles"].shape == (t["n_pebbles"], 3)
            # the frame itself: where the template sits in the image, and its pebbles in the local outline
            assert [t["centroid_x_mm"], t["centroid_y_mm"]] == pytest.approx(list(props.centroid), abs=1e-12)
            assert t["angle_rad"] == pytest.approx(props.principal_angle, abs=1e-12)
            assert shapely.contains_xy(outline, t["pebbles"][:, 0], t["pebbles"][:, 1]).all()
            # exactly the pebbles the library packs in that frame
            again = make_template(rec["contour"], t["method"], **t["params"]).pebbles
            np.testing.assert_allclose(t["pebbles"], again, rtol=0, atol=1e-12)
        # a frame that differs from the image's: turned by more than 20 degrees (and not a half turn)
        turned += abs(np.sin(props.principal_angle)) > np.sin(np.radians(20))
    assert turned >= 8, turned
    with pytest.raises(db.DatabaseError, match="no particle"):
        db.get_particle(built_db, "ffffffff")


def test_queries_by_labels_and_index_ranges_match_a_manual_filter(built_db):
    rows = db.query(built_db)
    lo = float(np.median([r["indices"]["circularity"] for r in rows]))
    got = db.query(built_db, where={"mineral": "basalt", "abrasion": ["after"]}, ranges={"circularity": (lo, None)})
    want = [
        r for r in rows if r["mineral"] == "basalt" and r["abrasion"] == "after" and r["indices"]["circularity"] >= lo
    ]
    assert [r["uuid"] for r in got] == [r["uuid"] for r in want] and len(want) > 0
    both = db.query(built_db, ranges={"circularity": (lo, None), "aspect_ratio": (None, 1.5)})
    want = [r for r in rows if r["indices"]["aspect_ratio"] <= 1.5 and r["indices"]["circularity"] >= lo]
    assert [r["uuid"] for r in both] == [r["uuid"] for r in want] and want
    with pytest.raises(db.DatabaseError, match="no index named 'nope'"):
        db.query(built_db, ranges={"nope": (0, 1)})
    with pytest.raises(db.DatabaseError, match="cannot filter by 'colour'"):
        db.query(built_db, where={"colour": "red"})


def test_duplicate_images_are_skipped_or_refused(db_copy, analysis_dir, other_analysis_dir):
    before = counts(db_copy)
    rep = db.import_analysis(db_copy, analysis_dir, on_duplicate="skip", progress=False)
    assert rep.n_imported == 0 and rep.n_skipped_duplicates == 32 and len(rep.skipped_images) == 4
    assert counts(db_copy) == before
    with pytest.raises(db.DuplicateImageError, match="already in"):
        db.import_analysis(db_copy, analysis_dir, on_duplicate="refuse", progress=False)
    assert counts(db_copy) == before
    rep = db.import_analysis(db_copy, other_analysis_dir, on_duplicate="refuse", progress=False)
    assert rep.n_imported == 16 and counts(db_copy)["particles"] == 48


def test_invalid_rows_refuse_the_folder_or_are_skipped(tmp_path):
    from synthetic_analysis import synthetic_outlines

    outlines = synthetic_outlines(4, seed=3)
    outlines[2] = np.array([[0, 0], [3, 2], [3, 0], [0, 1]], dtype=float)  # crosses itself
    folder = write_analysis_dir(tmp_path / "bad", outlines, per_image=2)
    path = tmp_path / "x.sqlite"
    with pytest.raises(db.DatabaseError, match=r"(?s)1 invalid row.*row 2.*crosses itself"):
        db.import_analysis(path, folder, progress=False)
    assert not path.exists() or counts(path)["particles"] == 0
    rep = db.import_analysis(path, folder, on_invalid="skip", progress=False)
    assert rep.n_imported == 3 and len(rep.invalid_rows) == 1


def test_missing_or_broken_analysis_folders_give_clear_errors(tmp_path, analysis_dir):
    with pytest.raises(db.DatabaseError, match="not a folder"):
        db.import_analysis(tmp_path / "x.sqlite", tmp_path / "nowhere", progress=False)
    (tmp_path / "empty").mkdir()
    with pytest.raises(db.DatabaseError, match="neither particles.parquet nor particles.csv"):
        db.import_analysis(tmp_path / "x.sqlite", tmp_path / "empty", progress=False)
    import shutil

    broken = tmp_path / "broken"
    shutil.copytree(analysis_dir, broken)
    (broken / "contours.npz").write_bytes(b"not a zip")
    with pytest.raises(db.DatabaseError, match="contours.npz cannot be read"):
        db.import_analysis(tmp_path / "x.sqlite", broken, progress=False)


def test_csv_only_folder_imports_the_same_values(tmp_path, analysis_dir, built_db):
    import shutil

    folder = tmp_path / "csv_only"
    shutil.copytree(analysis_dir, folder)
    (folder / "particles.parquet").unlink()
    path = tmp_path / "csv.sqlite"
    db.import_analysis(path, folder, progress=False)
    a = {r["uuid"]: r for r in db.query(path)}
    b = {r["uuid"]: r for r in db.query(built_db)}
    assert a.keys() == b.keys()
    for k in a:
        assert a[k]["indices"] == b[k]["indices"] and a[k]["mineral"] == b[k]["mineral"]


def test_models_and_gan_imports(tmp_path, analysis_dir):
    path = tmp_path / "gan.sqlite"
    sha = "ab" * 32
    mid = db.register_model(path, "acwgan-gp", "660 generated particles", {"latent": 128, "epochs": 10}, sha)
    assert db.register_model(path, "acwgan-gp", "660 generated particles", {"epochs": 10, "latent": 128}, sha) == mid
    with pytest.raises(db.DatabaseError, match="different training data or parameters"):
        db.register_model(path, "acwgan-gp", "other", {"latent": 128}, sha)
    with pytest.raises(db.DatabaseError, match="64-character"):
        db.register_model(path, "m", "d", {}, "abc")
    with pytest.raises(db.DatabaseError, match="need a model_id"):
        db.import_analysis(path, analysis_dir, source_override="gan", progress=False)
    with pytest.raises(db.DatabaseError, match="not registered"):
        db.import_analysis(path, analysis_dir, source_override="gan", model_id=mid + 5, progress=False)
    rep = db.import_analysis(path, analysis_dir, source_override="gan", model_id=mid, templates=None, progress=False)
    assert rep.n_imported == 32 and rep.n_templates == 0
    rows = db.query(path, where={"source": "gan", "model_id": mid})
    assert len(rows) == 32 and db.stats(path)["n_models"] == 1


def test_draw_templates_is_seeded_scaled_and_filtered(built_db):
    sizes = np.linspace(5.6, 11.2, 50)
    a = db.draw_templates(built_db, sizes, seed=7)
    b = db.draw_templates(built_db, sizes, seed=7)
    c = db.draw_templates(built_db, sizes, seed=8)
    assert [x.uuid for x in a] == [x.uuid for x in b] and [x.uuid for x in a] != [x.uuid for x in c]
    for size, d in zip(sizes, a, strict=True):
        rec = db.get_particle(built_db, d.uuid)
        tpl = [t for t in rec["templates"] if t["method"] == "bubblepack"][0]
        s = size / tpl["d_circumscribed_mm"]
        assert d.scale == pytest.approx(s, rel=1e-12) and d.size_m == pytest.approx(size * 1e-3)
        np.testing.assert_allclose(d.pebbles, tpl["pebbles"] * s * 1e-3, rtol=1e-12)
        assert d.area == pytest.approx(tpl["area_mm2"] * (s * 1e-3) ** 2, rel=1e-12)
        assert d.mass(2700.0) == pytest.approx(2700.0 * d.area)
        assert d.inertia(2700.0, 0.01) == pytest.approx(27.0 * tpl["polar_inertia_mm4"] * (s * 1e-3) ** 4, rel=1e-12)
        # the scaled pebbles fit inside a circle of the drawn diameter (plus the allowed protrusion)
        reach = np.max(np.hypot(d.pebbles[:, 0], d.pebbles[:, 1]) + d.pebbles[:, 2])
        assert reach <= 1.06 * d.size_m
    turned = db.draw_templates(built_db, sizes, seed=7, random_rotation=True)
    assert [x.uuid for x in turned] == [x.uuid for x in a]
    for x, y in zip(a, turned, strict=True):
        np.testing.assert_allclose(np.hypot(*y.pebbles[:, :2].T), np.hypot(*x.pebbles[:, :2].T), rtol=1e-9, atol=1e-15)
        np.testing.assert_array_equal(y.pebbles[:, 2], x.pebbles[:, 2])
    assert not np.allclose(turned[0].pebbles, a[0].pebbles)
    only = db.draw_templates(built_db, [8.0] * 20, seed=1, where={"mineral": "greywacke"}, method="edt")
    assert {d.labels["mineral"] for d in only} == {"greywacke"}
    with pytest.raises(db.DatabaseError, match="sizes_mm"):
        db.draw_templates(built_db, [1.0, -2.0], seed=1)
    with pytest.raises(db.DatabaseError, match="no bubblepack templates match"):
        db.draw_templates(built_db, [8.0], seed=1, where={"mineral": "granite"})


def test_numeric_columns_become_indices_and_the_rest_extra_fields(tmp_path):
    from synthetic_analysis import synthetic_outlines

    outlines = synthetic_outlines(4, seed=8)
    labels = [
        {"ga_class": [None, "angular", "", "rounded"][i], "operator": None, "depth_mm": [1.0, None, 2.5, 3.0][i]}
        for i in range(4)
    ]
    folder = write_analysis_dir(tmp_path / "mixed", outlines, labels, per_image=4)
    for table in ("particles.parquet", None):
        if table is None:
            (folder / "particles.parquet").unlink()  # the CSV gives the same split
        path = tmp_path / f"mixed_{bool(table)}.sqlite"
        db.import_analysis(path, folder, templates=None, progress=False)
        rows = db.query(path)
        assert [r["indices"].get("depth_mm") for r in rows] == [1.0, None, 2.5, 3.0]
        assert all("ga_class" not in r["indices"] and "operator" not in r["indices"] for r in rows)
        assert rows[1]["extra"]["ga_class"] == "angular"
