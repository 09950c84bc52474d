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
from dualnav.kinematics.term_plan import (
    POSTURE,
    BoundParameters,
    CompiledTerm,
    bind_parameters,
    inherits,
    parameter_size,
)

FloatArray = NDArray[np.float64]


class PostureTask(BoundParameters, Task):
    r"""Pull ``q`` toward ``q_{ref}``: cost ``w\,\|\dot q + K (q\ominus q_{ref})\|^2``.

    Args:
        reference: reference configuration ``q_{ref}``, shape ``(nq,)``.
        cost: weight per velocity coordinate, scalar or ``(nv,)`` (0 frees a joint).
        gain: proportional gain ``K`` [1/s].

    Its dimension is the model's ``nv``, known when the task first meets a configuration
    (its first evaluation or solve): the arrays ``reference`` and ``cost`` return are its
    own from then on; arrays taken from them before are replaced then (take them after).
    """

    def __init__(
        self, reference: FloatArray, cost: float | FloatArray = 1e-3, gain: float = 1.0
    ) -> None:
        reference = np.asarray(reference, dtype=float)
        if reference.ndim != 1 or not np.all(np.isfinite(reference)):
            raise InvalidParameter(f"posture reference {reference!r}: expected finite (nq,)")
        self._reference = reference.copy()
        self._cost_input = cost
        self._identity: bool | None = None
        self._eye: FloatArray | None = None  # the Jacobian of Euclidean models, read-only
        super().__init__(1, 0.0, gain=gain)  # dimension fixed on first use (needs nv)
        self.compiled_parameters = np.zeros(0)  # made with the dimension (see _bind)

    @property
    def reference(self) -> FloatArray:
        """The reference configuration ``q_{ref}``, ``(nq,)``; set it in place."""
        return self._reference

    @reference.setter
    def reference(self, reference: FloatArray) -> None:
        reference = np.asarray(reference, dtype=float)
        if reference.shape != self._reference.shape or not np.all(np.isfinite(reference)):
            raise InvalidParameter(
                f"posture reference {reference!r}: expected {self._reference.shape[0]} finite "
                "numbers"
            )
        self._reference[...] = reference

    def _bind(self, configuration: Configuration) -> None:
        model = configuration.model
        if self.reference.shape != (model.nq,):
            raise InvalidParameter(
                f"posture reference has shape {self.reference.shape}: expected ({model.nq},)"
            )
        if self.dimension != model.nv:
            Task.__init__(self, model.nv, self._cost_input, gain=self.gain)
            self._reference = pin.normalize(model, self._reference)  # unit quaternions
            self._identity = all(joint.nq == joint.nv for joint in model.joints)
            self._eye = np.eye(model.nv)
            self._eye.flags.writeable = False
            # one array the compiled term reads (term_plan.bind_parameters; POSTURE's order)
            fields = [("_cost", model.nv), ("_feedforward", model.nv), ("_gain", 1)]
            fields.append(("_reference", model.nq))
            self.compiled_parameters = bind_parameters(self, fields)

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

    def compiled_term(self, configuration: Configuration) -> CompiledTerm | None:
        r"""The posture term of :mod:`~dualnav.kinematics.term_kernel`.

        For this class's arithmetic, on models whose joints all have one coordinate
        (``q \ominus q_{ref} = q - q_{ref}``).
        """
        self._bind(configuration)
        model = configuration.model
        arithmetic = (
            "compute_rows",
            "compute_error",
            "compute_jacobian",
            "compute_target_velocity",
        )
        if not inherits(self, PostureTask, arithmetic) or not all(
            joint.nq == 1 and joint.nv == 1 for joint in list(model.joints)[1:]
        ):
            return None
        return CompiledTerm(POSTURE, parameter_size(self))
