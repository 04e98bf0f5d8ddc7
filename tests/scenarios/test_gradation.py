"""Gradations: validation with one-line messages, the built-in curves, log interpolation, fractions, CSV."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pavedem.scenarios.gradation import BUILTIN_GRADATIONS, Gradation, GradationError, resolve_gradation


def test_builtins_and_their_status():
    assert set(BUILTIN_GRADATIONS) == {"SMA 11 S", "AC 11 D S", "5/8", "8/11"}
    sma = Gradation.builtin("SMA 11 S")
    assert sma.status == "confirmed" and "what-when-how" in sma.source
    # mid-band of the limits 8-12, 20-30, 35-45, 50-65, 90-100, 100
    assert sma.sieves_mm == [0.063, 2.0, 5.6, 8.0, 11.2, 16.0]
    assert sma.passing_pct == [10.0, 25.0, 40.0, 57.5, 95.0, 100.0]
    assert "interpolated" in sma.note
    ac = Gradation.builtin("AC 11 D S")
    assert ac.status == "placeholder" and "PLACEHOLDER" in ac.source
    for name, lo, hi in (("5/8", 5.6, 8.0), ("8/11", 8.0, 11.2)):
        g = Gradation.builtin(name)
        assert g.sieves_mm == [lo, hi] and g.passing_pct == [0.0, 100.0]
    with pytest.raises(GradationError, match="'SMA 16' is not built in.*SMA 11 S"):
        Gradation.builtin("SMA 16")


def test_passing_is_log_linear_between_sieves():
    g = Gradation.builtin("SMA 11 S")
    assert g.passing(math.sqrt(2.0 * 5.6)) == pytest.approx(32.5)  # geometric middle of 2 and 5.6 mm
    assert g.passing(8.0) == pytest.approx(57.5)
    assert g.passing(0.01) == pytest.approx(10.0)  # below the smallest sieve: its value
    assert g.passing(20.0) == pytest.approx(100.0)
    # 0.125 and 1.0 mm are not in the source's limits: they are interpolated, not taken from the real mix
    assert g.passing(1.0) == pytest.approx(10 + 15 * math.log(1 / 0.063) / math.log(2 / 0.063))


def test_fractions_above_cutoff_and_dropped_share():
    g = Gradation.builtin("SMA 11 S")
    edges, frac, dropped = g.fractions(2.0)
    np.testing.assert_allclose(edges, [[2, 5.6], [5.6, 8], [8, 11.2], [11.2, 16]])
    np.testing.assert_allclose(frac, np.array([15, 17.5, 37.5, 5]) / 75)
    assert dropped == pytest.approx(0.25)
    # a cut-off inside an interval splits it where the log-interpolated curve says
    edges, frac, dropped = g.fractions(4.0)
    assert edges[0, 0] == 4.0 and dropped == pytest.approx(g.passing(4.0) / 100)
    assert frac.sum() == pytest.approx(1.0)
    assert frac[0] == pytest.approx((40 - g.passing(4.0)) / (100 - g.passing(4.0)))
    # no cut-off: what is finer than the smallest sieve is still left out
    _, frac, dropped = g.fractions(0.0)
    assert dropped == pytest.approx(0.10) and frac.sum() == pytest.approx(1.0)
    # single size: nothing dropped, one interval
    edges, frac, dropped = Gradation.builtin("5/8").fractions(2.0)
    assert edges.tolist() == [[5.6, 8.0]] and frac.tolist() == [1.0] and dropped == 0.0
    with pytest.raises(GradationError, match="cutoff_mm = 16: expected a size below the largest sieve"):
        g.fractions(16.0)
    with pytest.raises(GradationError, match="cutoff_mm = -1"):
        g.fractions(-1)


@pytest.mark.parametrize(
    "table, message",
    [
        (
            {"sieves_mm": [2, 1, 4], "passing_pct": [0, 50, 100]},
            r"sieves_mm = \[2, 1, 4\]: expected strictly increasing sizes, but 1 follows 2",
        ),
        ({"sieves_mm": [2, 2, 4], "passing_pct": [0, 50, 100]}, r"strictly increasing sizes, but 2 follows 2"),
        (
            {"sieves_mm": [0, 2, 4], "passing_pct": [0, 50, 100]},
            r"sieves_mm = \[0, 2, 4\]: 0 is not a finite size > 0 mm",
        ),
        ({"sieves_mm": [4], "passing_pct": [100]}, r"sieves_mm = \[4\]: expected at least two sieves"),
        (
            {"sieves_mm": [1, 2, 4], "passing_pct": [0, 120, 100]},
            r"passing_pct = \[0, 120, 100\]: 120 is outside 0-100 %",
        ),
        ({"sieves_mm": [1, 2, 4], "passing_pct": [0, 60, 50]}, r"expected non-decreasing values, but 50 follows 60"),
        ({"sieves_mm": [1, 2, 4], "passing_pct": [0, 60, 90]}, r"the largest sieve must pass 100 %, got 90"),
        ({"sieves_mm": [1, 2, 4], "passing_pct": [0, 100]}, r"sieves_mm has 3 values but passing_pct has 2"),
        ({"sieves_mm": [1, 2], "passing_pct": [0, 100], "colour": "red"}, r"unknown key 'colour'"),
        ({"passing_pct": [0, 100]}, r"sieves_mm is missing"),
    ],
)
def test_bad_gradations_give_one_line_errors(table, message):
    with pytest.raises(GradationError, match=message) as exc:
        Gradation.from_table({"name": "mine", **table})
    text = str(exc.value)
    assert "\n" not in text and text.startswith("gradation 'mine': ")


def test_direct_construction_validates_too():
    with pytest.raises(ValueError, match="non-decreasing"):
        Gradation(sieves_mm=[1, 2, 4], passing_pct=[0, 60, 50])


def test_csv_and_resolve(tmp_path):
    csv = tmp_path / "mix.csv"
    csv.write_text("# my mix\nsieve_mm,passing_pct\n8,60\n2, 20\n\n16,100\n", encoding="utf-8")
    g = Gradation.from_csv(csv)
    assert g.name == "mix" and g.sieves_mm == [2, 8, 16] and g.passing_pct == [20, 60, 100] and g.status == "user"
    assert resolve_gradation("mix.csv", tmp_path) == g
    assert resolve_gradation("SMA 11 S", tmp_path) is BUILTIN_GRADATIONS["SMA 11 S"]
    inline = resolve_gradation({"sieves_mm": [5.6, 8], "passing_pct": [0, 100]})
    assert inline.name == "inline" and inline.fractions(0)[2] == 0.0
    with pytest.raises(GradationError, match="'SMA 8' is not built in"):
        resolve_gradation("SMA 8", tmp_path)
    with pytest.raises(GradationError, match="missing.csv: No such file"):
        resolve_gradation("missing.csv", tmp_path)
    bad = tmp_path / "bad.csv"
    bad.write_text("size,pct\n1,2\n", encoding="utf-8")
    with pytest.raises(GradationError, match=r"columns \['size', 'pct'\]: expected sieve_mm and passing_pct"):
        Gradation.from_csv(bad)
    bad.write_text("sieve_mm,passing_pct\n1,x\n2,100\n", encoding="utf-8")
    with pytest.raises(GradationError, match="data row 1 = '1', 'x': expected two numbers"):
        Gradation.from_csv(bad)
    bad.write_text("sieve_mm,passing_pct\n1,50\n2,40\n4,100\n", encoding="utf-8")
    with pytest.raises(GradationError, match=r"bad.csv: passing_pct = \[50, 40, 100\]: expected non-decreasing"):
        Gradation.from_csv(bad)
    with pytest.raises(GradationError, match="expected a built-in name"):
        resolve_gradation(42, tmp_path)
