"""Property-based fuzzing (Hypothesis) of the readers: image bytes, particles.csv rows, snapshot bytes, scenarios.

Each reader either returns a valid result or raises its documented error type (``ImageReadError``,
``DatabaseError``, ``SnapshotError``, ``ScenarioError``); anything else -- another exception, a crash, a hang --
fails. The example counts are small so the suite stays fast; ``derandomize`` keeps runs reproducible.
"""

from __future__ import annotations

import csv
import io
import json
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from reliability_helpers import disc_image, png_bytes, png_with_header

FUZZ = settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])


def _tiff_bytes(arr: np.ndarray) -> bytes:
    import tifffile

    buf = io.BytesIO()
    tifffile.imwrite(buf, arr)
    return buf.getvalue()


def _jpeg_bytes(arr: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(arr).save(buf, format="JPEG")
    return buf.getvalue()


SEEDS = {".png": png_bytes(disc_image(48)), ".tif": _tiff_bytes(disc_image(48)), ".jpg": _jpeg_bytes(disc_image(48)),
         ".png ": png_with_header(5000, 5000)}  # fmt: skip


@st.composite
def mutated(draw, seeds=SEEDS):
    """A valid file of some format with a few bytes changed, cut or inserted -- or plain random bytes."""
    key = draw(st.sampled_from(sorted(seeds)))
    data = bytearray(seeds[key])
    kind = draw(st.sampled_from(["flip", "cut", "insert", "random", "header"]))
    if kind == "random":
        return key.strip(), draw(st.binary(min_size=0, max_size=300))
    if kind == "cut":
        return key.strip(), bytes(data[: draw(st.integers(0, len(data)))])
    if kind == "insert":
        at = draw(st.integers(0, len(data)))
        return key.strip(), bytes(data[:at] + draw(st.binary(min_size=1, max_size=32)) + data[at:])
    lo, hi = (8, 40) if kind == "header" else (0, len(data) - 1)  # header: the IHDR / IFD sizes
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(lo, min(hi, len(data) - 1)))
        data[i] = draw(st.integers(0, 255))
    return key.strip(), bytes(data)


@FUZZ
@given(mutated())
def test_image_bytes_read_or_refuse(case):
    from pavedem.imaging.io import ImageReadError, decode_raw, set_max_image_pixels, to_grey

    suffix, data = case
    set_max_image_pixels(4_000_000)
    try:
        arr = decode_raw(data, Path("fuzz" + suffix))
        grey = to_grey(arr, "fuzz")
    except ImageReadError:
        return
    finally:
        set_max_image_pixels(None)
    assert grey.dtype == np.float32 and grey.ndim == 2 and np.all(np.isfinite(grey))
    assert grey.size <= 4_000_000


CELLS = st.one_of(
    st.text(max_size=8),
    st.sampled_from(["nan", "inf", "-inf", "1e309", "0x10", "1,5", " 3 ", "", "None", "-0", "1e-320"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
)


@pytest.fixture(scope="module")
def csv_base(inputs):
    with open(inputs.analysis / "particles.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    return inputs.analysis, rows


@FUZZ
@given(data=st.data())
def test_csv_rows_import_or_refuse(csv_base, data):
    from pavedem.database import DatabaseError, import_analysis, query

    src, rows = csv_base
    rows = [list(r) for r in rows]
    for _ in range(data.draw(st.integers(1, 3))):
        r = data.draw(st.integers(1, len(rows) - 1))
        c = data.draw(st.integers(0, len(rows[0]) - 1))
        rows[r][c] = data.draw(CELLS)
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "a"
        shutil.copytree(src, d)
        (d / "particles.parquet").unlink()
        with open(d / "particles.csv", "w", newline="", encoding="utf-8") as fh:
            csv.writer(fh, lineterminator="\n").writerows(rows)
        db = Path(tmp) / "x.sqlite"
        try:
            import_analysis(db, d, templates=None, progress=False)
        except DatabaseError as exc:
            assert "\n" not in str(exc).split(":", 1)[0]
            assert not db.exists()  # a failed import leaves no database behind
            return
        stored = query(db)
        assert len(stored) == len(rows) - 1
        text_columns = ("image", "contour_key", "source", "mineral", "size_class", "abrasion", "image_sha256",
                        "particle_id", "mm_per_px")  # fmt: skip
        numeric = [h for h in rows[0] if h not in text_columns]
        for name in numeric:  # a numeric column is never silently dropped: it is an index of every particle
            col = [r[rows[0].index(name)].strip() for r in rows[1:]]
            if any(_is_number(v) for v in col):
                assert all(name in p["indices"] for p in stored), name


def _is_number(v: str) -> bool:
    try:
        float(v)
        return True
    except ValueError:
        return False


@pytest.fixture(scope="module")
def snapshot_bytes():
    from pavedem.dem import ContactModel, World

    w = World(dt=1e-6)
    w.set_contact("aggregate", "aggregate", ContactModel.paper_table1("aggregate-aggregate"))
    w.set_contact("aggregate", "wall", ContactModel.paper_table1("aggregate-wall"))
    w.add_discs(np.array([0.0, 0.01, 0.02]), np.zeros(3), np.full(3, 0.004), density=2650.0)
    w.add_wall([[-0.1, -0.01], [0.1, -0.01]])
    w.configure(dt=0.2 * w.critical_dt())
    w.run(steps=5)
    return w.snapshot()


def _sealed(body: bytes) -> bytes:
    """``body`` with its snapshot checksum (FNV-1a 64 of the body, little-endian) appended."""
    h = 0xCBF29CE484222325
    for byte in body:
        h = ((h ^ byte) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return body + h.to_bytes(8, "little")


@FUZZ
@given(data=st.data())
def test_snapshot_bytes_load_or_raise_snapshot_error(snapshot_bytes, data):
    """Damaged bytes (random, or flipped behind the checksum) are refused; the structural edits get a recomputed
    checksum so that the parser behind it sees them: they load as a world that snapshots back to itself, or the
    parser refuses them."""
    from pavedem.dem import World
    from pavedem.dem.world import SnapshotError

    assert _sealed(snapshot_bytes[:-8]) == snapshot_bytes
    b = bytearray(snapshot_bytes)
    kind = data.draw(st.sampled_from(["damage", "random", "flip", "cut", "insert", "header"]))
    if kind == "random":
        b = bytearray(data.draw(st.binary(max_size=400)))
    elif kind == "damage":
        for _ in range(data.draw(st.integers(1, 3))):
            b[data.draw(st.integers(0, len(b) - 1))] ^= data.draw(st.integers(1, 255))
    else:
        b = b[:-8]
        if kind == "cut":
            b = b[: data.draw(st.integers(0, len(b) - 1))]
        elif kind == "insert":
            at = data.draw(st.integers(0, len(b)))
            b = b[:at] + data.draw(st.binary(min_size=1, max_size=16)) + b[at:]
        else:
            hi = 32 if kind == "header" else len(b) - 1
            for _ in range(data.draw(st.integers(1, 3))):
                b[data.draw(st.integers(0, hi))] ^= data.draw(st.integers(1, 255))
        b = bytearray(_sealed(bytes(b)))
    if bytes(b) == snapshot_bytes:
        return
    if kind in ("damage", "random"):
        with pytest.raises(SnapshotError):
            World.from_snapshot(bytes(b))
        return
    try:
        w = World.from_snapshot(bytes(b))
    except SnapshotError as exc:
        assert "checksum" not in str(exc)  # the checksum holds: the parser refused it
        return
    again = w.snapshot()
    assert World.from_snapshot(again).snapshot() == again


# --------------------------------------------------------------------------------------------------
# scenario files: random TOML text and mutations of the shipped files
# --------------------------------------------------------------------------------------------------
def _shipped_scenarios() -> dict[str, str]:
    from pavedem.scenarios import LIBRARY

    return {p.name: p.read_text(encoding="utf-8") for p in sorted(LIBRARY.glob("*.toml"))}


SHIPPED = _shipped_scenarios()

#: Values as TOML writes them: numbers (NaN, infinities, huge, negative), strings, booleans, arrays, tables.
TOML_VALUES = st.one_of(
    st.integers(-(10**20), 10**20).map(str),
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.sampled_from(
        [
            "nan",
            "inf",
            "-inf",
            "0",
            "-1",
            "1e308",
            "1e-320",
            "true",
            "false",
            '""',
            "[]",
            "{}",
            '"sample"',
            '"discs"',
            '"clumps"',
            '"box"',
            '"fill"',
            '"5/8"',
            '"SMA 11 S"',
            "[0.0, 0.2, 0.0, 0.0]",
            '["aggregate", "wall"]',
            "1979-05-27",
            '"../../x.sqlite"',
            "'\\\\'",
        ]
    ),  # fmt: skip
    st.text(alphabet=st.characters(blacklist_categories=("Cs",), blacklist_characters='"\\\n\r'), max_size=12).map(
        lambda t: f'"{t}"'
    ),
)
SHIPPED_LINES = [ln for text in SHIPPED.values() for ln in text.splitlines()]
KEYS = st.sampled_from(
    sorted(
        {ln.split("=", 1)[0].strip() for ln in SHIPPED_LINES if "=" in ln and not ln.lstrip().startswith(("#", "["))}
        | {"kind", "x", "name"}
    )
)
HEADERS = st.sampled_from(sorted({ln.split("#", 1)[0].strip() for ln in SHIPPED_LINES if ln.startswith("[")}))


def _load_or_refuse(text: str | bytes, tmp: Path):
    """``load_scenario`` of a file holding ``text``: a Scenario, or a ScenarioError of one-line problems; the
    test fails on any other outcome."""
    from pavedem.scenarios import Scenario, ScenarioError, load_scenario

    p = tmp / "fuzz.toml"
    p.write_bytes(text.encode("utf-8", "surrogatepass") if isinstance(text, str) else text)
    try:
        scenario = load_scenario(p)
    except ScenarioError as exc:
        assert exc.problems and all(isinstance(m, str) and m.strip() and "\n" not in m for m in exc.problems)
        assert "\n" not in str(exc)  # the message is one line (the error policy)
        return None
    assert isinstance(scenario, Scenario)
    json.dumps(scenario.resolved())  # a loaded scenario can be recorded
    assert len(scenario.hash()) == 64
    return scenario


@FUZZ
@given(st.one_of(st.text(max_size=300), st.binary(max_size=200)))
def test_random_text_is_a_scenario_or_a_scenario_error(text):
    with tempfile.TemporaryDirectory() as tmp:
        _load_or_refuse(text, Path(tmp))


@FUZZ
@given(st.lists(st.one_of(HEADERS, st.tuples(KEYS, TOML_VALUES).map(lambda kv: f"{kv[0]} = {kv[1]}")), max_size=30))
def test_random_toml_documents_are_a_scenario_or_a_scenario_error(lines):
    with tempfile.TemporaryDirectory() as tmp:
        _load_or_refuse("\n".join(lines) + "\n", Path(tmp))


@st.composite
def mutated_scenario(draw):
    """A shipped scenario file with one to four lines deleted, duplicated, swapped, given another value or key,
    or the text cut or changed at a random place."""
    name = draw(st.sampled_from(sorted(SHIPPED)))
    lines = SHIPPED[name].splitlines()
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["delete", "duplicate", "swap", "value", "key", "cut", "char"]))
        lines = lines or [""]
        i = draw(st.integers(0, len(lines) - 1))
        if kind == "delete":
            del lines[i]
        elif kind == "duplicate":
            lines.insert(i, lines[i])
        elif kind == "swap":
            j = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
        elif kind in ("value", "key"):
            assigned = [k for k, ln in enumerate(lines) if "=" in ln and not ln.lstrip().startswith(("#", "["))]
            if not assigned:
                continue
            k = draw(st.sampled_from(assigned))
            key, value = lines[k].split("=", 1)
            lines[k] = f"{key}= {draw(TOML_VALUES)}" if kind == "value" else f"{draw(KEYS)} ={value}"
        elif kind == "cut":
            text = "\n".join(lines)
            lines = text[: draw(st.integers(0, len(text)))].splitlines() or [""]
        else:
            text = "\n".join(lines)
            at = draw(st.integers(0, len(text)))
            lines = (text[:at] + draw(st.characters(blacklist_categories=("Cs",))) + text[at + 1 :]).splitlines()
            lines = lines or [""]
    return name, "\n".join(lines) + "\n"


@FUZZ
@given(mutated_scenario())
def test_mutated_shipped_scenarios_are_a_scenario_or_a_scenario_error(case):
    _, text = case
    with tempfile.TemporaryDirectory() as tmp:
        _load_or_refuse(text, Path(tmp))


@FUZZ
@given(st.sampled_from(sorted(SHIPPED)), st.data())
def test_overrides_of_shipped_scenarios_are_applied_or_refused(name, data):
    """``--set KEY=VALUE`` of a key the file has (or a near one) and a random value: applied, or refused."""
    import tomllib

    from pavedem.scenarios import Scenario, ScenarioError, load_scenario, shipped

    def paths(value, prefix=""):
        if isinstance(value, dict):
            for k, v in value.items():
                yield from paths(v, f"{prefix}.{k}" if prefix else k)
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            for i, v in enumerate(value):
                yield from paths(v, f"{prefix}[{i}]")
        else:
            yield prefix

    keys = sorted(paths(tomllib.loads(SHIPPED[name])))
    key = data.draw(st.one_of(st.sampled_from(keys), st.sampled_from(keys).map(lambda k: k + "x"),
                              st.sampled_from(keys).map(lambda k: k.replace("[0]", "[7]"))))  # fmt: skip
    value = data.draw(st.one_of(TOML_VALUES, st.text(max_size=10)))
    try:
        scenario = load_scenario(shipped(name), overrides=[f"{key}={value}"])
    except ScenarioError as exc:
        assert exc.problems and all(m.strip() and "\n" not in m for m in exc.problems)
        return
    assert isinstance(scenario, Scenario)
