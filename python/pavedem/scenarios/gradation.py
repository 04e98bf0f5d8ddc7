"""Gradations: sieve sizes and the mass percentage passing each, validated, with the built-in curves.

A :class:`Gradation` is a grading curve in the form of a sieve analysis: sieve openings in mm (strictly
increasing) and the mass percentage passing each (0-100, non-decreasing, 100 at the largest sieve).
Between sieves the curve is interpolated **linearly in log(sieve size)**, the way grading curves are
drawn and read on the usual semi-logarithmic chart; :meth:`Gradation.passing` evaluates it and
:meth:`Gradation.fractions` turns it into the mass fractions of the sieve intervals above a cut-off,
which is what :func:`pavedem.scenarios.generate.draw_sizes` draws particle sizes from.

Built-in curves (:data:`BUILTIN_GRADATIONS`, ``Gradation.builtin(name)``):

``"SMA 11 S"`` (status ``confirmed``)
    Mid-band of the grading limits ("Soll nach TL Asphalt") printed in an initial-test report of an
    SMA 11 S (25/55-55 A), Strassen- und Tiefbau,
    http://what-when-how.com/Tutorial/topic-1704sruc/StraBen-und-Tiefbau-425.html :
    0.063 mm 8-12 %, 2 mm 20-30 %, 5.6 mm 35-45 %, 8 mm 50-65 %, 11.2 mm 90-100 %, 16 mm 100 %, i.e. the
    mid-band 10, 25, 40, 57.5, 95, 100 %. Only these six sieves carry limits; every other size
    (0.125, 0.25, 0.71, 1.0 mm, ...) is log-interpolated. The limits were printed against TL Asphalt-StB 07;
    that TL Asphalt-StB 07/13 (Table 8, Annex A; envelopes in Annex E) kept them is likely but not
    verified.
``"AC 11 D S"`` (status ``placeholder``)
    **A placeholder, not a source value**: a typical-looking asphalt-concrete envelope mid-band
    (0.063 mm 7.5 %, 0.125 mm 10, 0.25 mm 14, 0.71 mm 24, 2 mm 38, 5.6 mm 55, 8 mm 72, 11.2 mm 95, 16 mm
    100 %). Only 11.2 mm 90-100 % and 16 mm 100 % follow from the EN 13108-1 rule for the upper sieve D and
    1.4 D; the rest must be checked against TL Asphalt-StB 07/13 Table 5 / Annex E before use.
``"5/8"``, ``"8/11"`` (status ``definition``)
    Single-size fractions of the paper's repose-angle tests (5-8 and 8-11 mm): 0 % passing the lower
    sieve, 100 % the upper. The sieves are those of the EN 933-2 / EN 13043 set the designations stand for
    (5.6 and 8 mm; 8 and 11.2 mm), which are also the size classes of the sample database.
"""

from __future__ import annotations

import csv
import itertools
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

__all__ = ["BUILTIN_GRADATIONS", "Gradation", "GradationError", "resolve_gradation"]


class GradationError(ValueError):
    """A gradation that cannot be read or is not a valid grading curve (one-line message)."""


def _fmt(values: Any) -> str:
    return "[" + ", ".join(f"{float(v):g}" for v in values) + "]"


class Gradation(BaseModel):
    """A grading curve: sieve openings (mm) and mass percentage passing.

    Parameters
    ----------
    name : str
        Name shown in records (e.g. ``"SMA 11 S"``).
    sieves_mm : list of float
        Sieve openings (mm), strictly increasing, all > 0, at least two.
    passing_pct : list of float
        Mass percentage passing each sieve: within 0-100, non-decreasing, 100 at the largest sieve.
    source : str
        Where the numbers come from (a publication, a standard, a file).
    status : {"confirmed", "placeholder", "definition", "user"}
        ``confirmed``: taken from the cited source; ``placeholder``: not verified, do not use for
        conclusions; ``definition``: a defined test fraction (single-size); ``user``: given by the user.
    note : str
        Anything the user should know (which values are interpolated, caveats).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field("user gradation", min_length=1)
    sieves_mm: list[float]
    passing_pct: list[float]
    source: str = ""
    status: str = Field("user", pattern="^(confirmed|placeholder|definition|user)$")
    note: str = ""

    @field_validator("sieves_mm")
    @classmethod
    def _check_sieves(cls, v: list[float]) -> list[float]:
        if len(v) < 2:
            raise ValueError(f"sieves_mm = {_fmt(v)}: expected at least two sieves")
        bad = [x for x in v if not (math.isfinite(x) and x > 0)]
        if bad:
            raise ValueError(f"sieves_mm = {_fmt(v)}: {bad[0]:g} is not a finite size > 0 mm")
        for a, b in itertools.pairwise(v):
            if not b > a:
                raise ValueError(f"sieves_mm = {_fmt(v)}: expected strictly increasing sizes, but {b:g} follows {a:g}")
        return v

    @field_validator("passing_pct")
    @classmethod
    def _check_passing(cls, v: list[float]) -> list[float]:
        bad = [x for x in v if not (math.isfinite(x) and 0.0 <= x <= 100.0)]
        if bad:
            raise ValueError(f"passing_pct = {_fmt(v)}: {bad[0]:g} is outside 0-100 %")
        for a, b in itertools.pairwise(v):
            if b < a:
                raise ValueError(f"passing_pct = {_fmt(v)}: expected non-decreasing values, but {b:g} follows {a:g}")
        if v and v[-1] != 100.0:
            raise ValueError(f"passing_pct = {_fmt(v)}: the largest sieve must pass 100 %, got {v[-1]:g}")
        return v

    @model_validator(mode="after")
    def _check_lengths(self) -> Gradation:
        if len(self.sieves_mm) != len(self.passing_pct):
            raise ValueError(
                f"sieves_mm has {len(self.sieves_mm)} values but passing_pct has {len(self.passing_pct)}: "
                "expected one percentage per sieve"
            )
        return self

    # ------------------------------------------------------------------ constructors
    @classmethod
    def builtin(cls, name: str) -> Gradation:
        """A built-in gradation by name (see :data:`BUILTIN_GRADATIONS`)."""
        try:
            return BUILTIN_GRADATIONS[name]
        except KeyError:
            raise GradationError(
                f"gradation {name!r} is not built in: expected one of {sorted(BUILTIN_GRADATIONS)}, "
                "a CSV file (columns sieve_mm, passing_pct) or an inline table"
            ) from None

    @classmethod
    def from_table(cls, table: Mapping[str, Any], name: str = "inline") -> Gradation:
        """A gradation from a mapping of its fields (an inline table in a scenario file).

        ``{"sieves_mm": [...], "passing_pct": [...]}`` plus optional ``name``, ``source``, ``status``,
        ``note``. Raises :class:`GradationError` with a one-line message.
        """
        if not isinstance(table, Mapping):
            raise GradationError(f"an inline gradation must be a table with sieves_mm and passing_pct; got {table!r}")
        data = {"name": name, "source": "inline table", **dict(table)}
        try:
            return cls(**data)
        except ValidationError as exc:
            raise GradationError(f"gradation {data.get('name')!r}: {_validation_text(exc)}") from None

    @classmethod
    def from_csv(cls, path: str | Path, name: str | None = None) -> Gradation:
        """Read a CSV with columns ``sieve_mm`` and ``passing_pct`` (one row per sieve, any order of rows).

        Rows are sorted by sieve size; blank lines and lines starting with ``#`` are ignored. Raises
        :class:`GradationError` with a one-line message naming the file.
        """
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise GradationError(f"gradation file {path}: {exc.strerror or exc}; give an existing CSV file") from None
        lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
        reader = csv.DictReader(lines)
        cols = [c.strip() for c in (reader.fieldnames or [])]
        if "sieve_mm" not in cols or "passing_pct" not in cols:
            raise GradationError(f"gradation file {path}: columns {cols}: expected sieve_mm and passing_pct")
        rows = []
        for k, row in enumerate(reader, start=2):
            row = {(key or "").strip(): (val or "").strip() for key, val in row.items()}
            try:
                rows.append((float(row["sieve_mm"]), float(row["passing_pct"])))
            except ValueError:
                raise GradationError(
                    f"gradation file {path}: data row {k - 1} = {row['sieve_mm']!r}, {row['passing_pct']!r}: "
                    "expected two numbers"
                ) from None
        rows.sort(key=lambda r: r[0])
        try:
            return cls(
                name=name or path.stem,
                sieves_mm=[r[0] for r in rows],
                passing_pct=[r[1] for r in rows],
                source=str(path),
                status="user",
            )
        except ValidationError as exc:
            raise GradationError(f"gradation file {path}: {_validation_text(exc)}") from None

    # ------------------------------------------------------------------ evaluation
    def passing(self, size_mm: float | np.ndarray) -> np.ndarray:
        """Percentage passing at any size (mm), log-linear between sieves.

        Below the smallest sieve the value at that sieve is returned (nothing is known about the finer
        grading); above the largest sieve, 100.
        """
        d = np.asarray(size_mm, dtype=np.float64)
        return np.interp(np.log(np.clip(d, 1e-300, None)), np.log(self.sieves_mm), self.passing_pct)

    def fractions(self, cutoff_mm: float = 0.0) -> tuple[np.ndarray, np.ndarray, float]:
        """Mass fractions of the sieve intervals above a cut-off.

        Parameters
        ----------
        cutoff_mm : float
            Sizes below it (fines, mortar) are left out. The interval holding the cut-off is cut there
            (the passing percentage at the cut-off is log-interpolated). Material finer than the
            smallest sieve is always left out (the curve gives no lower size for it).

        Returns
        -------
        edges_mm : ndarray, shape (K, 2)
            ``(lower, upper)`` size of each interval with mass, smallest first.
        mass_fraction : ndarray, shape (K,)
            Share of the retained mass in each interval (sums to 1).
        dropped_fraction : float
            Share of the gradation's total mass left out (below the cut-off and the smallest sieve).
        """
        c = float(cutoff_mm)
        if not (math.isfinite(c) and c >= 0.0):
            raise GradationError(f"cutoff_mm = {cutoff_mm!r}: expected a size >= 0 mm")
        s = np.asarray(self.sieves_mm, dtype=np.float64)
        p = np.asarray(self.passing_pct, dtype=np.float64)
        if c >= s[-1]:
            raise GradationError(
                f"cutoff_mm = {c:g}: expected a size below the largest sieve of {self.name!r} ({s[-1]:g} mm), "
                "or nothing is left"
            )
        lo = max(c, float(s[0]))
        p_lo = float(self.passing(lo))
        keep = s > lo
        sizes = np.concatenate([[lo], s[keep]])
        pct = np.concatenate([[p_lo], p[keep]])
        mass = np.diff(pct)
        edges = np.column_stack([sizes[:-1], sizes[1:]])
        nz = mass > 0
        retained = 100.0 - p_lo
        if not np.any(nz) or retained <= 0:
            raise GradationError(f"cutoff_mm = {c:g}: no mass of {self.name!r} lies above it")
        return edges[nz], mass[nz] / retained, p_lo / 100.0

    def summary(self) -> dict[str, Any]:
        """JSON-ready description (for manifests)."""
        return self.model_dump()


def _validation_text(exc: ValidationError) -> str:
    """One line from a pydantic error: the first problem, with its field when it has one."""
    parts = []
    for e in exc.errors():
        msg = str(e.get("msg", "")).removeprefix("Value error, ")
        loc = ".".join(str(x) for x in e.get("loc", ()))
        if e.get("type") == "extra_forbidden":
            parts.append(f"unknown key {loc!r}: expected name, sieves_mm, passing_pct, source, status, note")
        elif e.get("type") == "missing":
            parts.append(f"{loc} is missing")
        elif msg.startswith(loc) or not loc:
            parts.append(msg)
        else:
            parts.append(f"{loc} = {e.get('input')!r}: {msg}")
    return "; ".join(p.replace("\n", " ") for p in parts)


_SMA_SOURCE = (
    "Mid-band of the limits 'Soll nach TL Asphalt' (TL Asphalt-StB 07) printed in an initial-test report "
    "(Erstpruefung SMA 11 S, 25/55-55 A), Strassen- und Tiefbau, "
    "http://what-when-how.com/Tutorial/topic-1704sruc/StraBen-und-Tiefbau-425.html ; "
    "requirements in TL Asphalt-StB 07/13 Table 8 and Annex A, envelopes in Annex E"
)

#: The built-in gradations by name.
BUILTIN_GRADATIONS: dict[str, Gradation] = {
    "SMA 11 S": Gradation(
        name="SMA 11 S",
        sieves_mm=[0.063, 2.0, 5.6, 8.0, 11.2, 16.0],
        passing_pct=[10.0, 25.0, 40.0, 57.5, 95.0, 100.0],
        source=_SMA_SOURCE,
        status="confirmed",
        note=(
            "mid-band of the limits 0.063 mm 8-12, 2 mm 20-30, 5.6 mm 35-45, 8 mm 50-65, 11.2 mm 90-100, 16 mm 100 %; "
            "only these sieves carry limits, all other sizes (0.125, 0.25, 0.71, 1.0 mm, ...) are log-interpolated; "
            "the limits were printed against TL Asphalt-StB 07, that 07/13 kept them is not verified"
        ),
    ),
    "AC 11 D S": Gradation(
        name="AC 11 D S",
        sieves_mm=[0.063, 0.125, 0.25, 0.71, 2.0, 5.6, 8.0, 11.2, 16.0],
        passing_pct=[7.5, 10.0, 14.0, 24.0, 38.0, 55.0, 72.0, 95.0, 100.0],
        source=(
            "PLACEHOLDER, not a source value; to be checked against TL Asphalt-StB 07/13 Table 5 / Annex E; "
            "11.2 mm 90-100 % and 16 mm 100 % follow from the EN 13108-1 rule for D and 1.4 D"
        ),
        status="placeholder",
        note="placeholder mid-band: every value except 11.2 mm and 16 mm is unverified; "
        "do not draw conclusions from it",
    ),
    "5/8": Gradation(
        name="5/8",
        sieves_mm=[5.6, 8.0],
        passing_pct=[0.0, 100.0],
        source="single-size fraction 5/8 of the paper's repose-angle tests; sieves 5.6 and 8 mm (EN 933-2, EN 13043)",
        status="definition",
        note="0 % passing 5.6 mm, 100 % passing 8 mm",
    ),
    "8/11": Gradation(
        name="8/11",
        sieves_mm=[8.0, 11.2],
        passing_pct=[0.0, 100.0],
        source="single-size fraction 8/11 of the paper's repose-angle tests; sieves 8 and 11.2 mm (EN 933-2, EN 13043)",
        status="definition",
        note="0 % passing 8 mm, 100 % passing 11.2 mm",
    ),
}


def resolve_gradation(value: str | Mapping[str, Any] | Gradation, base_dir: str | Path = ".") -> Gradation:
    """A gradation from a scenario value: a built-in name, a CSV path or an inline table.

    Parameters
    ----------
    value : str, mapping or Gradation
        A name in :data:`BUILTIN_GRADATIONS`; a path to a CSV (columns ``sieve_mm, passing_pct``),
        relative to ``base_dir``; or a table with ``sieves_mm`` and ``passing_pct`` (and optional
        ``name``, ``source``, ``status``, ``note``).
    base_dir : str or Path
        Folder relative paths are resolved against (the scenario file's folder).

    Raises
    ------
    GradationError
        One line naming the value and what was expected.
    """
    if isinstance(value, Gradation):
        return value
    if isinstance(value, Mapping):
        return Gradation.from_table(value)
    if isinstance(value, (str, Path)):
        text = str(value)
        if text in BUILTIN_GRADATIONS:
            return BUILTIN_GRADATIONS[text]
        path = Path(text)
        if not path.is_absolute():
            path = Path(base_dir) / path
        if text.lower().endswith(".csv") or path.is_file():
            return Gradation.from_csv(path)
        return Gradation.builtin(text)  # raises with the list of names
    raise GradationError(
        f"gradation = {value!r}: expected a built-in name {sorted(BUILTIN_GRADATIONS)}, a CSV path or a table"
    )
