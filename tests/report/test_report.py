"""``pavedem report``: the page built for a small fake results folder, and the same page in a real browser.

The fake folder has the layout ``pavedem demo`` writes (1_images ... 4_dem, manifest.json, summary.txt) plus a
repose stage and a paving stage holding scenario run records, a corrupt PNG, an interrupted (``.partial``)
record and a large noisy overlay (embedded scaled down). The unit tests parse the page; the browser test opens
it in headless Chromium (Debian's ``chromium`` package) and fails -- never skips -- when Chromium is missing.
"""

from __future__ import annotations

import base64
import csv
import hashlib
import io
import json
import os
import re
import shutil
import urllib.parse
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from pavedem.report import REPORT_NAME, build_report, headline_figures, write_report
from PIL import Image


# ------------------------------------------------------------------------------------------------ the fake folder
def _png(path: Path, size=(120, 80), colour=(30, 90, 160), noise: bool = False) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    if noise:  # a photograph-like image: large as a PNG, so the report scales it down
        rng = np.random.default_rng(0)
        arr = rng.integers(0, 255, (size[1], size[0], 3), dtype=np.uint8)
        Image.fromarray(arr).save(path)
    else:
        Image.new("RGB", size, colour).save(path)
    return path


def _json(path: Path, data) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1))
    return path


def _csv(path: Path, header, rows) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)
    return path


def _record(folder: Path, figures: dict, gradation=None, seed=1, pngs=("final.png",)) -> Path:
    name = folder.name.split("-2026")[0]
    scen = {
        "name": name,
        "seed": seed,
        "particles": {"kind": "clumps", **({"gradation": gradation} if gradation else {})},
    }
    sha = hashlib.sha256(json.dumps(scen, sort_keys=True).encode()).hexdigest()
    _json(
        folder / "manifest.json",
        {
            "pavedem_version": "0.1.0",
            "git_revision": "abc123def",
            "command": "pavedem run",
            "created_utc": "2026-12-16T10:00:00Z",
            "scenario": scen,
            "scenario_sha256": sha,
            "seed": seed,
            "threads": 1,
            "scaling": None,
            "wall_s": 12.5,
            "timings_s": {"stage:fill": 10.0},
            "figures": figures,
            "stages": [{"stage": "fill", "kind": "fill", "steps": 2000, "t_end_s": 0.2, "placed": 50}],
        },
    )
    _json(folder / "summary.json", {"figures": figures})
    for p in pngs:
        _png(folder / "figures" / p, (160, 100), (200, 120, 40))
    _csv(folder / "series" / "walls.csv", ["t", "fx"], [[0.0, 1.0], [0.1, 2.0]])
    return folder


N_IMAGES = 15
GA_BEFORE = [24.0, 26.0, 22.0]
GA_AFTER = [19.0, 18.0, 20.0]
REPOSE_ANGLE = 31.3
PAVING = {
    "SMA 11 S": {
        "tamper_work_j_per_m": 812.5,
        "screed_work_j_per_m": 410.25,
        "tamper_force_step_area": 3.0e9,
        "solid_fraction_ahead": 0.61,
        "solid_fraction_behind": 0.7125,
    },
    "AC 11 D S": {
        "tamper_work_j_per_m": 625.0,
        "screed_work_j_per_m": 350.5,
        "tamper_force_step_area": 2.0e9,
        "solid_fraction_ahead": 0.63,
        "solid_fraction_behind": 0.7375,
    },
}

SMA_SEED2 = {
    "tamper_work_j_per_m": 787.5,
    "screed_work_j_per_m": 400.0,
    "tamper_force_step_area": 2.8e9,
    "solid_fraction_ahead": 0.6,
    "solid_fraction_behind": 0.7,
}


@pytest.fixture(scope="module")
def _results(tmp_path_factory) -> Path:
    """A demo results folder with every stage, a few run records and some bad files."""
    root = tmp_path_factory.mktemp("fake") / "results"
    a = root / "1_images" / "analysis"
    _png(a / "summary.png", (300, 200))
    _png(a / "overlays" / "basalt_2-5.6_before_000_overlay.png", (1700, 850), noise=True)
    _png(a / "overlays" / "basalt_2-5.6_after_000_overlay.png", (200, 100))
    for state in ("before", "after"):  # a second image of the class: linked, not embedded
        _png(a / "overlays" / f"basalt_2-5.6_{state}_001_overlay.png", (200, 100), (90, 90, 90))
    _png(root / "1_images" / "samples" / "basalt_2-5.6_before_000.png", (200, 100))  # linked, not embedded
    rows = [[f"img{i}.png", i, "basalt", "2-5.6", "before", ga, 1.9] for i, ga in enumerate(GA_BEFORE)]
    rows += [[f"img{i}.png", i, "basalt", "2-5.6", "after", ga, 1.5] for i, ga in enumerate(GA_AFTER)]
    _csv(a / "particles.csv", ["image", "particle_id", "mineral", "size_class", "abrasion", "ga", "form2d"], rows)
    d = root / "2_database"
    _png(d / "template_gallery.png", (400, 150))
    _csv(
        d / "database_stats.csv",
        ["mineral", "abrasion", "n_particles", "ga"],
        [["basalt", "before", 3, 24.0], ["basalt", "after", 3, 19.0]],
    )
    _json(
        d / "database_stats.json",
        {"n_particles": 6, "n_templates": 6, "by_label": {"abrasion": {"before": 3, "after": 3}}},
    )
    g = root / "3_gan"
    _png(g / "train" / "losses.png", (300, 160))
    _png(g / "validation" / "cdf_ga.png", (300, 160))
    _json(
        g / "validation" / "report.json",
        {
            "pass": {
                "ga_ks_within_2x_reference": {"2-5.6 before": True, "2-5.6 after": False},
                "all_ga_ks": False,
                "classifier_ratio": 0.8765,
                "classifier_ratio_ok": True,
                "abrasion_effect_ok": True,
                "abrasion_effect_real": True,
                "passed": False,
            },
            "models": {
                "acwgan": {
                    "per_class": {
                        "2-5.6 before": {
                            "n_gen": 16,
                            "n_real": 5,
                            "ga": {"ks": 0.25, "ks_ref": 0.2, "median_gen": 23.5, "median_real": 24.0},
                        },
                        "2-5.6 after": {
                            "n_gen": 16,
                            "n_real": 5,
                            "ga": {"ks": 0.5, "ks_ref": 0.2, "median_gen": 21.5, "median_real": 19.0},
                        },
                    }
                }
            },
        },
    )
    m = root / "4_dem"
    _png(m / "settled.png", (250, 250))
    (m / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"not really a png")
    _csv(m / "timeseries.csv", ["t", "kinetic"], [[i * 0.01, 1.0 / (i + 1)] for i in range(30)])
    _record(
        root / "5_repose" / "repose-discs-20261216T100000Z-aaaa1111",
        {
            "angle_deg": REPOSE_ANGLE,
            "angle_left_deg": 30.9,
            "angle_right_deg": 31.7,
            "r2_left": 0.97,
            "r2_right": 0.96,
            "bodies": 240,
        },
        pngs=("pile.png", "final.png"),
    )
    _json(root / "5_repose" / ".repose-discs-x.partial" / "manifest.json", {"scenario_sha256": "0" * 64, "figures": {}})
    p = root / "6_paving"
    for grad, figs in PAVING.items():
        tag = "sma11" if grad.startswith("SMA") else "ac11"
        _record(p / "runs" / f"paving-{tag}-seed1", figs, gradation=grad, pngs=("forces.png", "displacement.png"))
    _record(p / "runs" / "paving-sma11-seed2", SMA_SEED2, gradation="SMA 11 S", seed=2, pngs=("forces.png",))
    from pavedem.scenarios.compare import compare  # the real comparison table and figure of the records

    compare([p / "runs"], p / "compare")
    _json(
        root / "manifest.json",
        {
            "pavedem_version": "0.1.0",
            "command": "pavedem demo",
            "seed": 20240601,
            "config": {"quick": True},
            "config_sha256": "f" * 64,
            "timings_s": {"images": 1.5, "database": 2.0, "gan": 3.0, "dem": 0.5},
            "created_utc": "2026-12-16T10:00:00Z",
            "stages": {
                "images": {"particles_analysed": 6, "median_true_outline_iou": 0.987, "paths": {"x": "/nowhere"}},
                "database": {"n_templates": 6, "coverage_median": 0.975},
                "gan": {
                    "passed": False,
                    "classifier_ratio": 0.8765,
                    "ga_ks_max_ratio": 1.25,
                    "sampled": 16,
                    "note": "short demo training",
                },
                "dem": {"discs": 300, "steps": 5000, "coordination_number": 3.1},
            },
        },
    )
    (root / "summary.txt").write_text("pavedem demo (seed 20240601, quick)\n")
    return root


@pytest.fixture()
def results(_results, tmp_path) -> Path:
    """A fresh copy of the fake results folder (tests may change or remove parts of it)."""
    return Path(shutil.copytree(_results, tmp_path / "results"))


# ------------------------------------------------------------------------------------------------ parsing the page
class _Page(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.imgs: list[str] = []
        self.hrefs: list[str] = []
        self.ids: list[str] = []
        self.tags: set[str] = set()

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.add(tag)
        if tag == "img":
            self.imgs.append(a.get("src") or "")
        if "href" in a:
            self.hrefs.append(a["href"])
        if "id" in a:
            self.ids.append(a["id"])


def _parse(text: str) -> _Page:
    p = _Page()
    p.feed(text)
    return p


def _decode_png(src: str) -> Image.Image:
    assert src.startswith("data:image/png;base64,"), src[:40]
    data = base64.b64decode(src.split(",", 1)[1], validate=True)
    assert data.startswith(b"\x89PNG\r\n\x1a\n")
    im = Image.open(io.BytesIO(data))
    im.load()
    return im


# ------------------------------------------------------------------------------------------------ unit tests
def test_report_of_a_fake_results_folder(results):
    out = write_report(results)
    assert out == results / REPORT_NAME
    text = out.read_text(encoding="utf-8")
    page = _parse(text)

    # every image is an embedded PNG that decodes; nothing is fetched or run
    assert "script" not in page.tags and "<script" not in text.lower()
    assert not re.search(r"""(src|href)=["']https?:""", text)
    sizes = [_decode_png(s).size for s in page.imgs]
    # summary, 2 overlays, gallery, losses, cdf, settled, repose pile+final, paving 2 x 2 + 1, compare
    assert len(sizes) == N_IMAGES, sizes
    assert sizes.count((160, 100)) == 7  # the records' figures
    assert (600, 300) in sizes  # the 1700 x 850 overlay, scaled to the width it is shown at
    assert len(text) < 3e6

    # a section per stage, the headline block and the page's own parts
    for sid in (
        "headlines",
        "stage-images",
        "stage-database",
        "stage-gan",
        "stage-dem",
        "stage-repose",
        "stage-paving",
        "about",
        "notes",
    ):
        assert sid in page.ids, sid

    # headline figures from the demo manifest and the run records
    head = text[text.index('id="headlines"') : text.index("<nav>")]
    assert '>6</div><div class="l">particles analysed' in head
    assert "clump templates" in head and "not passed" in head
    assert f"{REPOSE_ANGLE:.1f}°" in head
    sma = (PAVING["SMA 11 S"]["tamper_work_j_per_m"] + SMA_SEED2["tamper_work_j_per_m"]) / 2
    ratio = sma / PAVING["AC 11 D S"]["tamper_work_j_per_m"]
    assert f"{ratio:.2f}" in head and "SMA / AC ratio" in head and "tamper work (F.v dt): SMA 11 S / AC 11 D S" in head

    # the shape-index table: medians before / after abrasion from particles.csv
    sec = text[text.index('id="stage-images"') : text.index('id="stage-database"')]
    assert ">24</td>" in sec and ">19</td>" in sec  # median GA before / after
    assert f">{100 * (19 - 24) / 24:.4g}</td>" in sec
    assert "2 more images with their outlines (not embedded) in" in sec

    # the GAN pass marks, per class ratio KS / (2 ref)
    sec = text[text.index('id="stage-gan"') : text.index('id="stage-dem"')]
    assert "Validation pass marks" in sec and "1 of 2 classes" in sec and ">0.8765</td>" in sec
    assert ">0.625</td>" in sec and ">1.25</td>" in sec

    # every run record's figures table holds the numbers of its manifest; links resolve to the record
    records = [r for r in [*results.glob("5_repose/*-*"), *results.glob("6_paving/runs/*")] if r.name[0] != "."]
    assert len(records) == 4  # repose, SMA seeds 1 and 2, AC
    for rec in records:
        m = json.loads((rec / "manifest.json").read_text())
        card = text[text.index(f'id="rec-{rec.name}"') :]
        card = card[: card.index("</p>", card.index("Files:"))]
        assert m["scenario_sha256"][:16] in card and f"seed:</span> {m['seed']}" in card
        for k, v in m["figures"].items():
            assert f'>{k.replace("_", " ")}</td><td class="n">{v:.4g}</td>' in card, (rec.name, k)
        rel = urllib.parse.quote((rec / "manifest.json").relative_to(results).as_posix())
        assert f'href="{rel}"' in card
    local = [href for href in page.hrefs if not href.startswith(("#", "data:"))]
    assert len(local) >= 8, local
    for href in local:
        assert (results / urllib.parse.unquote(href)).exists(), href
    assert ".partial" not in text  # an interrupted record is not a record

    # the paving comparison (pavedem compare's table: mean per gradation, the ratio), the per-run tables
    sec = text[text.index('id="stage-paving"') : text.index('id="about"')]
    table = sec[sec.index("<h3>SMA 11 vs AC 11</h3>") :]
    table = table[: table.index("</table>")]
    assert "<th>AC 11 D S</th><th>SMA 11 S</th><th>SMA 11 S / AC 11 D S</th><th>paper</th>" in table
    sd = np.std([812.5, 787.5], ddof=1)  # one AC run: no spread of the ratio
    assert (
        f"<td>tamper work (F.v dt)</td><td>J/m</td><td>625</td><td>{sma:.4g} ± {sd:.2g}</td><td>{ratio:.4g}</td>"
    ) in table
    assert (
        '<td>N steps/m</td><td>2e+09</td><td>2.9e+09 ± 1.4e+08</td><td>1.45</td><td class="n">1.637</td>' in table
    )  # the paper's ratio 8.87e8 / 5.42e8
    assert sec.count('<details class="card"') == 3  # more than two records: collapsed cards
    assert "Work and pre-compaction per run" in sec and sec.index("SMA 11 vs AC 11") < sec.index("per run")
    sec = text[text.index('id="stage-repose"') : text.index('id="stage-paving"')]
    assert "Angles of repose" in sec and f'<td class="n">{REPOSE_ANGLE}</td>' in sec

    # the corrupt PNG is named, not shown; version, seed, timings are there
    notes = text[text.index('id="notes"') :]
    assert "4_dem/broken.png" in notes and "not shown" in notes
    about = text[text.index('id="about"') :]
    assert "20240601" in about and "0.1.0" in about and "abc123def" in about and ">7</td>" in about  # total s
    assert not [p for p in results.rglob("*.tmp")]  # written atomically, nothing left behind


def test_headline_figures(results):
    got = headline_figures(results)
    heads = {label: (value, detail) for label, value, detail in got}
    assert heads["particles analysed"] == ("6", "median IoU vs true outline 0.987")
    assert heads["GAN pass marks"][0] == "not passed" and "classifier ratio 0.88" in heads["GAN pass marks"][1]
    assert heads["repose angle"] == (f"{REPOSE_ANGLE:.1f}°", "repose-discs")
    ratios = [(v, d) for label, v, d in got if label == "SMA / AC ratio"]
    assert ratios[0] == (f"{(812.5 + 787.5) / 2 / 625.0:.2f}", "tamper work (F.v dt): SMA 11 S / AC 11 D S")
    assert ratios[2] == ("1.45", "tamper area of force x steps (paper's measure): SMA 11 S / AC 11 D S (paper 1.64)")
    assert heads["total wall time"] == ("7 s", "")


def test_missing_stages_are_absent(results, tmp_path):
    for d in ("1_images", "3_gan", "5_repose", "6_paving"):
        shutil.rmtree(results / d)
    (results / "manifest.json").unlink()
    out = tmp_path / "elsewhere" / "page.html"
    text = build_report(results, out)[0]
    page = _parse(text)
    assert "stage-database" in page.ids and "stage-dem" in page.ids
    assert "stage-images" not in page.ids and "stage-gan" not in page.ids and "stage-paving" not in page.ids
    for s in page.imgs:
        _decode_png(s)
    # links are relative to where the page is written; headline figures come from the stage's own files
    assert 'href="../results/2_database/database_stats.csv"' in text
    assert "clump templates" in text


def test_a_single_run_record(results):
    rec = next(results.glob("6_paving/runs/paving-sma11-seed1"))
    text = write_report(rec).read_text()
    page = _parse(text)
    assert "record" in page.ids and len(page.imgs) == 2
    assert "812.5" in text[text.index('id="headlines"') : text.index("</section>")]


def test_bad_folders_fail_with_one_line(tmp_path):
    from pavedem.errors import BadInputError, NothingProcessedError

    with pytest.raises(BadInputError, match="no such folder"):
        write_report(tmp_path / "nope")
    (tmp_path / "f.txt").write_text("x")
    with pytest.raises(BadInputError, match="not a folder"):
        write_report(tmp_path / "f.txt")
    (tmp_path / "empty").mkdir()
    with pytest.raises(NothingProcessedError, match="no demo stage, run record or figure"):
        write_report(tmp_path / "empty")
    assert not (tmp_path / "empty" / REPORT_NAME).exists()


def test_command(results, tmp_path):
    from pavedem.errors import policy_typer
    from pavedem.report.cli import report_command
    from typer.testing import CliRunner

    app = policy_typer()
    app.command("report")(report_command)
    app.command("other")(lambda: None)  # a group, as in pavedem's CLI
    r = CliRunner().invoke(app, ["report", str(results), "--out", str(tmp_path / "r.html")])
    assert r.exit_code == 0, r.output
    assert "r.html" in r.output and 'id="stage-dem"' in (tmp_path / "r.html").read_text(encoding="utf-8")
    r = CliRunner().invoke(app, ["report", str(tmp_path / "missing")])
    assert r.exit_code == 2 and "no such folder" in r.output


# ------------------------------------------------------------------------------------------------ a real browser
def test_page_in_headless_chromium(results, tmp_path):
    from pavedem.report.browser import INSTALL_HINT, check_page, find_chromium

    if find_chromium() is None:
        pytest.fail(f"the report's browser test needs Chromium and found none: {INSTALL_HINT}")
    out = write_report(results)
    n_img = len(_parse(out.read_text()).imgs)
    art = Path(os.environ["PAVEDEM_ARTIFACTS"]) if os.environ.get("PAVEDEM_ARTIFACTS") else tmp_path
    shot = art / "report-screenshot.png"
    check = check_page(out.resolve().as_uri(), screenshot=shot)
    print(f"report screenshot: {shot}")
    assert check.title.endswith("report")
    assert len(check.images) == n_img == N_IMAGES
    assert not check.broken_images, check.broken_images
    assert check.errors == [], check.errors
    assert check.text_length > 2000 and check.scroll_height > 2000
    im = Image.open(shot)
    assert im.size[0] == 1280 and im.size[1] == check.scroll_height
    # the page is not blank: the header band is dark, the body light
    px = np.asarray(im.convert("L"))
    assert px[:40].mean() < 100 and px[200:].mean() > 150


def test_browser_check_sees_broken_images_and_errors(tmp_path):
    """The browser check itself can fail: a missing image and a console error are both reported."""
    from pavedem.report.browser import check_page, find_chromium

    if find_chromium() is None:
        pytest.fail("Chromium missing: apt-get update && apt-get install -y chromium")
    page = tmp_path / "bad.html"
    page.write_text(
        '<!DOCTYPE html><html><head><title>bad</title><link rel="icon" href="data:,"></head><body>'
        '<img src="missing.png"><script>console.error("boom")</script></body></html>'
    )
    check = check_page(page.as_uri())
    assert [im["src"] for im in check.broken_images] == ["missing.png"]
    assert any("boom" in e for e in check.errors) and any("missing.png" in e for e in check.errors)
