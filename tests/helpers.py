"""Shared test helpers: one finite-difference checker for every gradient and Jacobian."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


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
