"""The surface profile the bed, repose and paving analyses share: its bins and their edges."""

from __future__ import annotations

import numpy as np
import pytest
from pavedem.scenarios.measure import surface_profile


def test_the_highest_top_of_each_bin_and_its_x():
    x = np.array([0.001, 0.004, 0.006, 0.011, 0.025])
    top = np.array([0.01, 0.03, 0.02, 0.05, 0.04])
    p = surface_profile(x, top, 0.0, 0.02, 0.005)
    assert np.array_equal(p.edges, np.linspace(0.0, 0.02, 5)) and np.allclose(
        p.centres, [0.0025, 0.0075, 0.0125, 0.0175]
    )
    np.testing.assert_array_equal(p.top, [0.03, 0.02, 0.05, np.nan])  # 0.025 lies outside; the last bin is empty
    np.testing.assert_array_equal(p.x_top, [0.004, 0.006, 0.011, np.nan])
    assert p.empty.tolist() == [False, False, False, True]


def test_bin_edges_an_element_on_an_edge_counts_once_in_the_bin_to_its_right_and_the_range_is_closed():
    edges = np.linspace(0.0, 0.03, 4)  # 0, 0.01, 0.02, 0.03
    x = np.array([0.0, edges[1], edges[2], 0.03, -1e-12, 0.03 + 1e-12])
    top = np.array([1.0, 2.0, 3.0, 4.0, 9.0, 9.0])
    p = surface_profile(x, top, 0.0, 0.03, 0.01)
    assert np.array_equal(p.edges, edges)
    # x_lo and each inner edge open the bin to their right; x_hi closes the last bin; just outside counts nowhere
    assert p.top.tolist() == [1.0, 2.0, 4.0] and p.x_top.tolist() == [0.0, edges[1], 0.03]


@pytest.mark.parametrize(
    "span,width,bins", [(0.1, 0.03, 3), (0.1, 0.04, 2), (0.1, 0.035, 3), (0.1, 0.06, 2), (0.1, 0.5, 1)]
)
def test_the_bins_tile_the_range_exactly_as_close_to_the_width_as_they_can(span, width, bins):
    p = surface_profile(np.array([0.0, span]), np.array([2.0, 1.0]), 0.0, span, width)
    assert len(p.top) == bins and p.edges[0] == 0.0 and p.edges[-1] == span
    np.testing.assert_allclose(np.diff(p.edges), span / bins)
    assert p.top[0] == 2.0 and p.top[-1] == (1.0 if bins > 1 else 2.0)  # both ends of the range are measured


def test_a_bin_count_given_as_its_width_is_that_count():
    rng = np.random.default_rng(3)
    for _ in range(200):
        x0, span, bins = rng.uniform(-1, 1), rng.uniform(1e-4, 10), int(rng.integers(2, 60))
        assert len(surface_profile([], [], x0, x0 + span, span / bins).top) == bins


def test_a_point_range_is_one_bin_and_bad_arguments_are_refused():
    p = surface_profile([0.5, 0.5, 0.6], [1.0, 3.0, 9.0], 0.5, 0.5, 0.1)
    assert p.top.tolist() == [3.0] and p.x_top.tolist() == [0.5]
    with pytest.raises(ValueError, match="bin_width"):
        surface_profile([0.0], [1.0], 0.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="x_lo"):
        surface_profile([0.0], [1.0], 1.0, 0.0, 0.1)
