r"""Regularize the joints toward a reference posture.

Error ``e = q \ominus q_{ref}`` (``pin.difference(model, q_ref, q)``, shape ``(nv,)``),
Jacobian ``\partial e/\partial q`` (``pin.dDifference``; the identity for joints whose
configuration space is Euclidean), target ``-K e``. With a small cost this keeps the
redundant joints near the reference without disturbing the other tasks. Quaternions of the
reference are normalized when the task first meets its model.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.configuration import Configuration
from dualnav.kinematics.tasks.task import Task

FloatArray = NDArray[np.float64]


class PostureTask(Task):
    r"""Pull ``q`` toward ``q_{ref}``: cost ``w\,\|\dot q + K (q\ominus q_{ref})\|^2``.

    Args:
        reference: reference configuration ``q_{ref}``, shape ``(nq,)``.
        cost: weight per velocity coordinate, scalar or ``(nv,)`` (0 frees a joint).
        gain: proportional gain ``K`` [1/s].
    """

    def __init__(
        self, reference: FloatArray, cost: float | FloatArray = 1e-3, gain: float = 1.0
    ) -> None:
        reference = np.asarray(reference, dtype=float)
        if reference.ndim != 1 or not np.all(np.isfinite(reference)):
            raise InvalidParameter(f"posture reference {reference!r}: expected finite (nq,)")
        self.reference = reference.copy()
        self._cost_input = cost
        self._identity: bool | None = None
        self._eye: FloatArray | None = None  # the Jacobian of Euclidean models, read-only
        super().__init__(1, 0.0, gain=gain)  # dimension fixed on first use (needs nv)

    def _bind(self, configuration: Configuration) -> None:
        model = configuration.model
        if self.reference.shape != (model.nq,):
            raise InvalidParameter(
                f"posture reference has shape {self.reference.shape}: expected ({model.nq},)"
            )
        if self.dimension != model.nv:
            Task.__init__(self, model.nv, self._cost_input, gain=self.gain)
            self.reference = pin.normalize(model, self.reference)  # unit quaternions
            self._identity = all(joint.nq == joint.nv for joint in model.joints)
            self._eye = np.eye(model.nv)
            self._eye.flags.writeable = False

    def compute_error(self, configuration: Configuration) -> FloatArray:
        r"""``q \ominus q_{ref}``, shape ``(nv,)``."""
        self._bind(configuration)
        return pin.difference(configuration.model, self.reference, configuration.q)

    def compute_jacobian(self, configuration: Configuration) -> FloatArray:
        """``d(q - q_ref)/dq`` in the tangent space, shape ``(nv, nv)`` (read-only)."""
        self._bind(configuration)
        if self._identity:
            assert self._eye is not None  # set with _identity
            return self._eye
        return pin.dDifference(configuration.model, self.reference, configuration.q, pin.ARG1)
