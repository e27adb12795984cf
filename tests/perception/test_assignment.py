"""The tracker's assignment solver gives scipy's least total cost on every shape."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from vlaskills.perception.assignment import min_cost_assignment


@pytest.mark.parametrize("seed", range(4))
def test_least_total_cost_as_scipy_finds_it(seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(300):
        n, m = rng.integers(0, 9, 2)
        cost = rng.random((n, m)) * 10
        if rng.random() < 0.4:
            cost = np.round(cost)  # ties: several optimal answers, any one will do
        if rng.random() < 0.3:
            cost[rng.random((n, m)) < 0.3] = 1e6  # the tracker's inadmissible pairs
        rows, cols = min_cost_assignment(cost)
        want_rows, want_cols = linear_sum_assignment(cost)
        assert len(rows) == len(want_rows) == min(n, m)
        assert list(rows) == sorted(set(rows)) and len(set(cols)) == len(cols)
        assert cost[rows, cols].sum() == pytest.approx(cost[want_rows, want_cols].sum())


def test_the_greedy_choice_is_not_taken():
    # row 0's cheapest column is 0, but giving it to row 1 saves more
    cost = np.array([[1.0, 2.0], [1.0, 10.0]])
    rows, cols = min_cost_assignment(cost)
    assert (rows.tolist(), cols.tolist()) == ([0, 1], [1, 0])


def test_tall_and_empty_matrices():
    rows, cols = min_cost_assignment(np.array([[5.0], [1.0], [3.0]]))
    assert (rows.tolist(), cols.tolist()) == ([1], [0])
    for shape in ((0, 3), (3, 0), (0, 0)):
        rows, cols = min_cost_assignment(np.zeros(shape))
        assert rows.size == cols.size == 0


@pytest.mark.parametrize("bad", [np.zeros(3), np.array([[np.nan, 1.0]])])
def test_bad_matrices_are_refused(bad: np.ndarray):
    with pytest.raises(ValueError, match="cost"):
        min_cost_assignment(bad)
