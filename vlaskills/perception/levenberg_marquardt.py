"""Levenberg-Marquardt for the small nonlinear least squares of the shape fits.

:func:`levenberg_marquardt` minimises ``sum(loss(r_i))`` over a few parameters,
with ``r`` and its Jacobian given as functions: the cylinder fit's 5 parameters
over at most 800 points. Two losses: plain squares, and soft-L1
(``2 s² (sqrt(1 + (r/s)²) - 1)``, quadratic within the scale ``s``, linear
beyond it, so outliers pull less), solved by iteratively reweighted least
squares (each step weights a residual by ``sqrt(rho'((r/s)²))``, the Jacobian alike).

Why not ``scipy.optimize.least_squares``: importing ``scipy.optimize`` costs a
serving process ~46 MB of resident memory and ~0.4 s on the first cylinder,
for a solver of a 5 x 5 system.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["levenberg_marquardt"]

Residuals = Callable[[np.ndarray], np.ndarray]

_TOLERANCE = 1e-8  # relative change of cost or parameters that counts as converged
_FIRST_DAMPING = 1e-3  # of the normal matrix' diagonal
_MIN_DAMPING = 1e-12


def _cost(residuals: np.ndarray, scale: float | None) -> float:
    if scale is None:
        return float(residuals @ residuals)
    z = (residuals / scale) ** 2
    return float(2 * scale**2 * np.sum(np.sqrt(1 + z) - 1))


def levenberg_marquardt(
    residuals: Residuals,
    jacobian: Residuals,
    start: np.ndarray,
    *,
    max_evals: int,
    scale: float | None = None,
) -> np.ndarray:
    """The parameters that minimise the loss, from ``start``, within ``max_evals``
    residual evaluations. ``scale``: None for squares, else the soft-L1 scale."""
    x = np.asarray(start, dtype=np.float64).copy()
    r = residuals(x)
    cost = _cost(r, scale)
    damping, evals = _FIRST_DAMPING, 1
    while evals < max_evals:
        jac = jacobian(x)
        if scale is not None:  # IRLS: a residual's weight is sqrt(rho'(z)), z = (r/s)^2
            weight = (1 + (r / scale) ** 2) ** -0.25
            jac, weighted = jac * weight[:, None], r * weight
        else:
            weighted = r
        normal, gradient = jac.T @ jac, jac.T @ weighted
        if not np.isfinite(normal).all() or np.abs(gradient).max() <= _TOLERANCE * 1e-2:
            break
        diagonal = np.maximum(np.diag(normal), _MIN_DAMPING)
        while evals < max_evals:
            try:
                step = np.linalg.solve(normal + damping * np.diag(diagonal), -gradient)
            except np.linalg.LinAlgError:
                damping *= 10
                continue
            trial = x + step
            trial_r = residuals(trial)
            evals += 1
            trial_cost = _cost(trial_r, scale)
            if np.isfinite(trial_cost) and trial_cost <= cost:
                converged = (cost - trial_cost) <= _TOLERANCE * cost or np.linalg.norm(
                    step
                ) <= _TOLERANCE * (np.linalg.norm(x) + _TOLERANCE)
                x, r, cost = trial, trial_r, trial_cost
                damping = max(damping / 3, _MIN_DAMPING)
                if converged:
                    return x
                break
            damping *= 4  # worse: a shorter, more gradient-like step
        else:
            break
    return x
