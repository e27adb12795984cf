"""Minimum-cost assignment of rows to columns (the tracker's track ↔ detection matching).

:func:`min_cost_assignment` answers what ``scipy.optimize.linear_sum_assignment``
answers, for the small matrices a tracker builds (tens of tracks and detections):
every row of the shorter side gets a distinct column and the summed cost is the
least possible. It is the Hungarian method in its shortest-augmenting-path form:
rows enter one at a time, and each entry is a Dijkstra search over reduced costs
(``cost - u[row] - v[col]`` ≥ 0, kept so by the dual potentials ``u``, ``v``) for
the cheapest path to a free column, O(n² m) in all. numpy runs the inner loop over
columns.

Why not scipy's: importing ``scipy.optimize`` costs a serving process ~46 MB of
resident memory and ~0.4 s, for one call per frame on a few dozen numbers.
"""

from __future__ import annotations

import numpy as np

__all__ = ["min_cost_assignment"]


def min_cost_assignment(cost: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols) of a least-cost assignment of the (N, M) finite ``cost`` matrix:
    min(N, M) pairs, ``rows`` ascending, as ``linear_sum_assignment`` returns them."""
    matrix = np.asarray(cost, dtype=np.float64)
    if matrix.ndim != 2:
        raise ValueError(f"cost: expected a 2-D matrix, got shape {matrix.shape}")
    if not np.isfinite(matrix).all():
        raise ValueError("cost: expected finite values")
    transposed = matrix.shape[0] > matrix.shape[1]
    if transposed:  # rows are the shorter side: every row is assigned
        matrix = matrix.T
    n, m = matrix.shape
    row_of_col = _augment_rows(matrix) if n else np.full(m, -1)
    cols = np.flatnonzero(row_of_col >= 0)
    rows = row_of_col[cols]
    if transposed:
        rows, cols = cols, rows
    order = np.argsort(rows, kind="stable")
    return rows[order].astype(np.intp), cols[order].astype(np.intp)


def _augment_rows(cost: np.ndarray) -> np.ndarray:
    """For (n, m) cost with n ≤ m: the row assigned to each column (-1: none)."""
    n, m = cost.shape
    u = np.zeros(n)  # row potentials
    v = np.zeros(m)  # column potentials
    row_of_col = np.full(m, -1)
    for start in range(n):
        # Dijkstra from row `start` over columns: dist[j] is the cheapest reduced-cost
        # path to column j, via[j] the column before it on that path (-1: from `start`)
        dist = np.full(m, np.inf)
        via = np.full(m, -1)
        done = np.zeros(m, dtype=bool)
        row, came_from, reached = start, -1, 0.0
        while True:
            reduced = reached + cost[row] - u[row] - v
            closer = ~done & (reduced < dist)
            dist[closer] = reduced[closer]
            via[closer] = came_from
            col = int(np.argmin(np.where(done, np.inf, dist)))
            done[col] = True
            reached = float(dist[col])
            if row_of_col[col] < 0:
                break  # a free column: augment along the path to it
            row, came_from = int(row_of_col[col]), col
        # keep every reduced cost ≥ 0 and the matched ones at 0
        settled = done & (dist < reached)
        matched_rows = row_of_col[settled]
        u[start] += reached
        u[matched_rows] += reached - dist[settled]
        v[settled] -= reached - dist[settled]
        while col >= 0:  # flip the path: each column takes the row before it
            previous = int(via[col])
            row_of_col[col] = start if previous < 0 else row_of_col[previous]
            col = previous
    return row_of_col
