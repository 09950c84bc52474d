r"""The parameters, outputs and helpers of the dynamic law (EQUATIONS.md §C, §E).

:class:`DynamicParams` (the gains of law (6), the reading R0/R1, the obstacle function),
:class:`DynamicControl` (law (6) at one state, with what it was built from),
:func:`cooperation` (``f(G)`` of §C.2) and :class:`ThetaNhRate` (the backward difference
of :math:`\theta_{nh}`, §C.3); the law itself is :class:`~dualnav.navigation.DynamicNavigation`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.navigation.core import frozen_from_fields, wrap_angle

__all__ = ["DynamicControl", "DynamicParams", "ThetaNhRate", "cooperation", "make_control"]

FloatArray = NDArray[np.float64]
_TOML_KEYS = {"lambda": "lam"}  # λ is a Python keyword (SCENARIOS.md §1)


def cooperation(big_g: float, x: float, y: float) -> tuple[float, float]:
    r"""The cooperation function :math:`f(G)` and :math:`f'(G)` (EQUATIONS.md §C.2).

    :math:`f=Y+a_2G^2+a_3G^3` with :math:`a_2=-3Y/X^2`, :math:`a_3=2Y/X^3` for
    :math:`G\le X`, else 0; :math:`f'(G)=\frac{6YG}{X^2}(\frac GX-1)`. It is :math:`C^1`:
    :math:`f(0)=Y`, :math:`f(X)=0`, :math:`f'(0)=f'(X)=0`.
    """
    if big_g > x:
        return 0.0, 0.0
    t = big_g / x
    return y * (1.0 + t * t * (2.0 * t - 3.0)), 6.0 * y * t * (t - 1.0) / x


@dataclass(frozen=True)
class DynamicParams:
    r"""Parameters of §C (defaults: [S1]'s values, §C.4, and §E where it gives none).

    Attributes:
        k: exponent of :math:`\phi`, > 1.
        X: cooperation threshold :math:`X` of :math:`f`, > 0.
        Y: cooperation value :math:`Y=f(0)`, > 0.
        eps_nh: :math:`\varepsilon_{nh}` of the pseudo-obstacle [m²], > 0.
        lam: RVF :math:`\lambda`, >= 0 (TOML key ``lambda``).
        h: RVF exponent :math:`h`, > 0.
        M: cross-term bound :math:`M_i` [1/s], >= 0.
        g: velocity damping :math:`g_i` [1/s], >= 0.
        Kv: drive gain :math:`K_{vi}`, >= 0.
        Ktheta: heading gain :math:`K_{\theta i}` [1/s], >= 0.
        workspace_radius: :math:`R_w` [m], > 0.
        reading: ``"R1"`` (sgn(S), default) or ``"R0"`` (sgn(v), the text), §C.3.
        obstacle_function: ``"rvf"`` (§C.2, default) or ``"product"`` (:math:`\prod\beta_{ij}`).
    """

    k: float = 90.0
    X: float = 1e-4
    Y: float = 1e-3
    eps_nh: float = 1e-5
    lam: float = 1.0
    h: float = 5.0
    M: float = 100.0
    g: float = 100.0
    Kv: float = 100.0
    Ktheta: float = 1.0
    workspace_radius: float = 1.0
    reading: str = "R1"
    obstacle_function: str = "rvf"

    def __post_init__(self) -> None:
        strict = {"k": 1.0, "X": 0.0, "Y": 0.0, "eps_nh": 0.0, "h": 0.0, "workspace_radius": 0.0}
        choices = {"reading": ("R1", "R0"), "obstacle_function": ("rvf", "product")}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in choices:
                if value not in choices[f.name]:
                    raise InvalidParameter(
                        f"DynamicParams.{f.name} = {value!r}: expected one of "
                        f"{', '.join(repr(c) for c in choices[f.name])}"
                    )
                continue
            lower = strict.get(f.name)
            ok = (
                isinstance(value, (int, float, np.integer, np.floating))
                and not isinstance(value, bool)
                and math.isfinite(value)
                and (value > lower if lower is not None else value >= 0.0)
            )
            if not ok:
                text = f"> {lower:g}" if lower is not None else ">= 0"
                raise InvalidParameter(
                    f"DynamicParams.{f.name} = {value!r}: expected a finite number {text}"
                )
            object.__setattr__(self, f.name, float(value))

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> DynamicParams:
        """Build from a scenario's ``[params]`` table (SCENARIOS.md §1; λ spelled ``lambda``)."""
        known = {f.name for f in fields(cls)} - {"lam"}
        kwargs = {}
        for key, value in mapping.items():
            if key not in known and key not in _TOML_KEYS:
                allowed = ", ".join(sorted(known | set(_TOML_KEYS)))
                raise InvalidParameter(
                    f"dynamic parameter {key!r} = {value!r}: unknown; expected one of {allowed}"
                )
            kwargs[_TOML_KEYS.get(key, key)] = value
        return cls(**kwargs)


@dataclass(frozen=True)
class DynamicControl:
    r"""Law (6) at one state, with the quantities it was built from (EQUATIONS.md §C.3).

    ``u = -damping * v + drive``: over a control period with ``damping`` and ``drive`` held,
    :math:`\dot v=-a v+d` integrates exactly,
    :math:`v(t)=d/a+(v_0-d/a)e^{-at}`. For R0, sgn(v) is set-valued at v = 0
    (:math:`K[u]=[-K_vK_z,K_vK_z]`, §C.3): a speed that reaches 0 stays there, with the
    equivalent control 0, although ``u`` and ``drive`` here use sgn(0) = +1 (§0).

    Attributes:
        u: acceleration :math:`u_i` at the given state [m/s²].
        omega: turn rate :math:`\omega_i` [rad/s].
        phi: :math:`\phi_i`.
        gradient: :math:`\nabla_{q_i}\phi_i` [1/m], shape ``(2,)``.
        S: :math:`S_i=\nabla\phi_i\cdot\eta_i` [1/m].
        theta_nh: absolute :math:`\theta_{nh,i}` [rad].
        damping: :math:`a=|S_i|+M_i+g_i\ge0` [1/s].
        drive: :math:`-K_vK_{zi}\operatorname{sgn}(S_i)` (R1) or
            :math:`-K_vK_{zi}\operatorname{sgn}(v_i)` (R0) [m/s²].
        Kz: :math:`K_{zi}=\|\nabla\phi_i\|^2+\|q_i-q_{di}\|^2`.
    """

    u: float
    omega: float
    phi: float
    gradient: FloatArray
    S: float
    theta_nh: float
    damping: float
    drive: float
    Kz: float


def make_control(
    u: float,
    omega: float,
    phi: float,
    gradient: FloatArray,
    s_val: float,
    theta_nh: float,
    damping: float,
    drive: float,
    kz: float,
) -> DynamicControl:
    r"""``DynamicControl(u, omega, phi, gradient, S, theta_nh, damping, drive, Kz)``, faster.

    Built by :func:`~dualnav.navigation.core.frozen_from_fields` (the same object as the
    constructor's; a test compares the two): the dictionary must follow the fields above.

    Args:
        u: :math:`u_i` [m/s²].
        omega: :math:`\omega_i` [rad/s].
        phi: :math:`\phi_i`.
        gradient: :math:`\nabla_{q_i}\phi_i`, shape ``(2,)``.
        s_val: :math:`S_i`.
        theta_nh: :math:`\theta_{nh,i}` [rad].
        damping: :math:`a_i=|S_i|+M_i+g_i`.
        drive: :math:`-K_vK_{zi}\operatorname{sgn}(\cdot)`.
        kz: :math:`K_{zi}`.
    """
    return frozen_from_fields(
        DynamicControl,
        {
            "u": u,
            "omega": omega,
            "phi": phi,
            "gradient": gradient,
            "S": s_val,
            "theta_nh": theta_nh,
            "damping": damping,
            "drive": drive,
            "Kz": kz,
        },
    )


class ThetaNhRate:
    r"""Backward difference of the wrapped :math:`\theta_{nh}`, skipping jumps (§C.3, §E).

    :math:`\dot\theta_{nh}\approx\langle\theta_{nh}(t)-\theta_{nh}(t-\Delta t)\rangle/\Delta t`;
    a step larger than ``max_jump`` (a flip of :math:`s_i`, or arg near
    :math:`\nabla\phi=0`) gives 0. One instance per agent.

    Args:
        max_jump: largest accepted step [rad], > 0 (default 0.5).
    """

    def __init__(self, max_jump: float = 0.5) -> None:
        if not (math.isfinite(max_jump) and max_jump > 0.0):
            raise InvalidParameter(f"max_jump = {max_jump!r}: expected a finite number > 0 [rad]")
        self.max_jump = float(max_jump)
        self._previous: float | None = None

    def update(self, theta_nh: float, dt: float) -> float:
        """Record ``theta_nh`` [rad] after ``dt`` [s] > 0; return the rate [rad/s]."""
        if not dt > 0.0:
            raise InvalidParameter(f"dt = {dt!r}: expected a time step > 0 [s]")
        previous, self._previous = self._previous, float(theta_nh)
        if previous is None:
            return 0.0
        step = wrap_angle(theta_nh - previous)
        return 0.0 if abs(step) > self.max_jump else step / dt

    def reset(self) -> None:
        """Forget the previous sample: the next :meth:`update` returns 0."""
        self._previous = None
