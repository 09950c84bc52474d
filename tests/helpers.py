"""Shared test helpers: one finite-difference checker for every gradient and Jacobian."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest


def central_difference(
    func: Callable[[np.ndarray], np.ndarray | float], x: np.ndarray, step: float = 1e-6
) -> np.ndarray:
    """Central-difference derivative of ``func`` at ``x``: shape ``(m, n)`` or ``(n,)``."""
    x = np.asarray(x, dtype=float)
    columns = []
    for i in range(x.size):
        dx = np.zeros_like(x)
        dx.flat[i] = step
        columns.append((np.asarray(func(x + dx)) - np.asarray(func(x - dx))) / (2 * step))
    return np.stack(columns, axis=-1)


def richardson(func: Callable[[np.ndarray], Any], x: np.ndarray, step: float) -> np.ndarray:
    """Central difference extrapolated to O(h^4), so that the step can stay well inside."""
    return (4.0 * central_difference(func, x, step / 2) - central_difference(func, x, step)) / 3.0


def ln_phi(nav: Any, i: int, positions: np.ndarray) -> float:
    r"""ln phi = -(1/k) ln(1 + B / gamma^k) of finger ``i`` (planar or 3-D finger law).

    Near a boundary with k = 2, 1 - phi is ~1e-8: phi itself then carries only 8 digits of its
    variation, and no difference quotient of phi can be checked to 1e-6. The gradient of phi is
    checked through ln phi instead (grad phi = phi grad ln phi), after checking that phi is
    exactly exp(ln phi).
    """
    value = nav.evaluate(i, positions)
    gamma = float(np.sum((positions[i] - nav.goals[i]) ** 2))
    k = nav.params.k
    result = -float(np.logaddexp(0.0, value.log_b - k * math.log(gamma))) / k
    assert value.phi == pytest.approx(math.exp(result), rel=1e-13)
    return result


def assert_gradient_matches(
    analytic: np.ndarray,
    numeric: np.ndarray,
    rtol: float = 1e-6,
    atol: float = 1e-12,
    context: str = "",
) -> None:
    """Assert no NaN and ``|analytic - numeric| <= atol + rtol * max|numeric|`` (max-norm)."""
    analytic = np.asarray(analytic, dtype=float)
    numeric = np.asarray(numeric, dtype=float)
    assert np.all(np.isfinite(analytic)), f"NaN/inf in analytic gradient {context}"
    assert np.all(np.isfinite(numeric)), f"NaN/inf in numeric gradient {context}"
    scale = max(float(np.max(np.abs(numeric))), float(np.max(np.abs(analytic))))
    err = float(np.max(np.abs(analytic - numeric)))
    assert err <= atol + rtol * scale, (
        f"gradient mismatch {context}: max error {err:.3g}, scale {scale:.3g}\n"
        f"analytic={analytic}\nnumeric={numeric}"
    )


def assert_jacobian_matches_pin(
    model,
    q: np.ndarray,
    quantity: Callable[[np.ndarray], np.ndarray],
    jacobian: np.ndarray,
    step: float = 1e-6,
    tol: float = 1e-5,
    context: str = "",
) -> None:
    """Check ``jacobian`` (m, nv) against finite differences of ``quantity`` via pin.integrate."""
    import pinocchio as pin

    jacobian = np.asarray(jacobian, dtype=float)
    assert np.all(np.isfinite(jacobian)), f"NaN in Jacobian {context}"
    numeric = np.zeros_like(jacobian)
    for j in range(model.nv):
        dv = np.zeros(model.nv)
        dv[j] = step
        plus = np.asarray(quantity(pin.integrate(model, q, dv)))
        minus = np.asarray(quantity(pin.integrate(model, q, -dv)))
        numeric[:, j] = (plus - minus) / (2 * step)
    err = float(np.max(np.abs(jacobian - numeric))) if jacobian.size else 0.0
    assert err <= tol, f"Jacobian mismatch {context}: max error {err:.3g}"
