"""The shape fits' solver finds the least squares and the soft-L1 minimum."""

from __future__ import annotations

import numpy as np
import pytest

from vlaskills.perception.levenberg_marquardt import levenberg_marquardt


def _exponential(t: np.ndarray, y: np.ndarray):
    def residuals(x: np.ndarray) -> np.ndarray:
        return x[0] * np.exp(x[1] * t) - y

    def jacobian(x: np.ndarray) -> np.ndarray:
        return np.column_stack([np.exp(x[1] * t), x[0] * t * np.exp(x[1] * t)])

    return residuals, jacobian


def test_a_nonlinear_curve_is_recovered_from_a_poor_start():
    t = np.linspace(0, 2, 40)
    residuals, jacobian = _exponential(t, 2.5 * np.exp(-1.3 * t))
    x = levenberg_marquardt(residuals, jacobian, np.array([1.0, 0.5]), max_evals=100)
    np.testing.assert_allclose(x, [2.5, -1.3], atol=1e-6)


def test_soft_l1_resists_outliers_that_squares_follow():
    rng = np.random.default_rng(3)
    t = np.linspace(0, 2, 200)
    y = 2.5 * np.exp(-1.3 * t) + rng.normal(0, 0.01, t.size)
    y[::10] += 3.0  # one point in ten far off the curve
    residuals, jacobian = _exponential(t, y)
    start = np.array([1.0, -0.5])
    squares = levenberg_marquardt(residuals, jacobian, start, max_evals=100)
    robust = levenberg_marquardt(residuals, jacobian, start, max_evals=100, scale=0.02)
    assert np.abs(robust - [2.5, -1.3]).max() < 0.05
    assert np.abs(squares - [2.5, -1.3]).max() > 0.2


def test_the_evaluation_budget_is_kept():
    calls = []
    t = np.linspace(0, 2, 40)
    residuals, jacobian = _exponential(t, 2.5 * np.exp(-1.3 * t))

    def counted(x: np.ndarray) -> np.ndarray:
        calls.append(1)
        return residuals(x)

    levenberg_marquardt(counted, jacobian, np.array([1.0, 0.5]), max_evals=5)
    assert len(calls) <= 5


def test_scipy_agrees_on_the_cylinder_fit():
    least_squares = pytest.importorskip("scipy.optimize").least_squares
    from vlaskills.perception.solids import _CylinderModel

    rng = np.random.default_rng(7)
    theta, z = rng.uniform(-1.2, 1.2, 400), rng.uniform(0, 0.15, 400)
    points = np.column_stack([0.04 * np.sin(theta), z, 0.8 - 0.04 * np.cos(theta)])
    points += rng.normal(0, 0.001, points.shape)
    model = _CylinderModel(points, np.array([0.0, 1.0, 0.0]))
    ours = levenberg_marquardt(
        model.residuals, model.jacobian, model.start(), max_evals=30, scale=0.003
    )
    theirs = least_squares(
        model.residuals, model.start(), jac=model.jacobian, loss="soft_l1", f_scale=0.003
    ).x
    np.testing.assert_allclose(ours, theirs, atol=1e-5)
    assert ours[4] == pytest.approx(0.04, abs=1e-3)
