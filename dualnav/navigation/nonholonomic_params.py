"""Parameters and per-tick outputs of the nonholonomic law (EQUATIONS.md §A.6, §A.7, §E)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.navigation.core import frozen_from_fields

FloatArray = NDArray[np.float64]

_TOML_KEYS = {"lambda": "lam"}


@dataclass(frozen=True)
class NonholonomicParams:
    r"""Parameters of §A (defaults: the seed's values, and §E where the seed gives none).

    Attributes:
        k: exponent of :math:`\phi`, > 1.
        h: pseudo-obstacle gain :math:`h`, > 0.
        lam: :math:`\lambda` of the λ-norm [m²/rad²], > 0 (TOML key ``lambda``).
        Ku: forward-speed gain :math:`K_u` of (7a), >= 0.
        Komega: turn-rate gain :math:`K_\omega` of (7b), >= 0.
        Kz: position gain :math:`K_z` of :math:`Z_i`, >= 0.
        Kc: formation weight :math:`K_c`, >= 0 (§E: 0.1).
        eps_nh: :math:`\varepsilon_{nh}` of the pseudo-obstacle, > 0 (§E: 1e-5).
        diff_c_through_q: differentiate the leader's formation terms through
            :math:`p_{df}(p_l)` (True, §A.3 default) or hold :math:`c_{lf}` frozen (False).
    """

    k: float = 80.0
    h: float = 1.0
    lam: float = 0.01
    Ku: float = 10.0
    Komega: float = 100.0
    Kz: float = 50.0
    Kc: float = 0.1
    eps_nh: float = 1e-5
    diff_c_through_q: bool = True

    def __post_init__(self) -> None:
        bounds = {"k": (1.0, "> 1"), "h": (0.0, "> 0"), "lam": (0.0, "> 0"), "eps_nh": (0.0, "> 0")}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "diff_c_through_q":
                if not isinstance(value, (bool, np.bool_)):
                    raise InvalidParameter(
                        f"NonholonomicParams.diff_c_through_q = {value!r}: expected True or False"
                    )
                object.__setattr__(self, f.name, bool(value))
                continue
            lower, text = bounds.get(f.name, (None, ">= 0"))
            ok = (
                isinstance(value, (int, float, np.integer, np.floating))
                and not isinstance(value, bool)
                and math.isfinite(value)
            )
            ok = ok and (value > lower if lower is not None else value >= 0.0)
            if not ok:
                raise InvalidParameter(
                    f"NonholonomicParams.{f.name} = {value!r}: expected a finite number {text}"
                )
            object.__setattr__(self, f.name, float(value))

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> NonholonomicParams:
        """Build from a scenario's ``[params]`` table (keys as in SCENARIOS.md, ``lambda``)."""
        known = {f.name for f in fields(cls)}
        kwargs = {}
        for key, value in mapping.items():
            name = _TOML_KEYS.get(key, key)
            if name not in known or name == "lam" and key == "lam":
                allowed = sorted((known - {"lam"}) | {"lambda"})
                raise InvalidParameter(
                    f"nonholonomic parameter {key!r} = {value!r}: unknown; expected one of "
                    f"{', '.join(allowed)}"
                )
            kwargs[name] = value
        return cls(**kwargs)


@dataclass(frozen=True)
class NonholonomicControl:
    r"""Law (7) at one state, with the quantities it was built from (EQUATIONS.md §A.7).

    Attributes:
        u: forward speed :math:`u_i=-\operatorname{sgn}(S_i)Z_i` [m/s], (7a).
        omega: turn rate [rad/s], (7b).
        phi: :math:`\phi_i`.
        gradient: :math:`\partial\phi_i/\partial(x_i, y_i, \theta_i)`, shape ``(3,)``.
        S: :math:`S_i=\phi_x\cos\theta_i+\phi_y\sin\theta_i`.
        Delta: :math:`\Delta_i=K_\omega\phi_\theta\langle\theta_{nh}-\theta_i\rangle-|S_i|Z_i`,
            the own :math:`\dot\phi_i` under the tracking branch.
        theta_nh: :math:`\theta_{nh,i}` [rad], absolute.
        branch: ``"track"`` (:math:`\Delta_i<0`) or ``"descend"``
            (:math:`\omega_i=-K_\omega\phi_\theta`).
    """

    u: float
    omega: float
    phi: float
    gradient: FloatArray
    S: float
    Delta: float
    theta_nh: float
    branch: str


def make_control(
    u: float,
    omega: float,
    phi: float,
    gradient: FloatArray,
    s_val: float,
    delta: float,
    theta_nh: float,
    branch: str,
) -> NonholonomicControl:
    r"""``NonholonomicControl(u, omega, phi, gradient, s_val, delta, theta_nh, branch)``, faster.

    Built by :func:`~dualnav.navigation.core.frozen_from_fields` (the same object as the
    constructor's; a test compares the two): the dictionary must follow the fields above.

    Args:
        u: :math:`u_i` [m/s].
        omega: :math:`\omega_i` [rad/s].
        phi: :math:`\phi_i`.
        gradient: :math:`\nabla\phi_i`, shape ``(3,)``.
        s_val: :math:`S_i`.
        delta: :math:`\Delta_i`.
        theta_nh: :math:`\theta_{nh,i}` [rad].
        branch: ``"track"`` or ``"descend"``.
    """
    return frozen_from_fields(
        NonholonomicControl,
        {
            "u": u,
            "omega": omega,
            "phi": phi,
            "gradient": gradient,
            "S": s_val,
            "Delta": delta,
            "theta_nh": theta_nh,
            "branch": branch,
        },
    )
