r"""The tasks and limits of a robot scenario's QP (EQUATIONS.md §D.2, §D.3).

Tasks: the hands' planar twists (built by the controller, which also measures the hands
with them), a height/tilt hold per hand, all fingertips in one task, a weak posture term.
Limits: the joint limits as bounds, and as barrier rows the fingertips' sectors, their
spacing (§B.6), the obstacles (for §A hands) and the hands' separation.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from itertools import combinations
from typing import Any

import numpy as np

from dualnav.control.robot_scenario import RobotScenario
from dualnav.errors import DualnavWarning
from dualnav.kinematics import (
    Configuration,
    FingerConstraint,
    FingertipSpacing,
    FingertipTasks,
    HandSeparation,
    JointLimits,
    PlaneHoldTask,
    PostureTask,
)
from dualnav.robot_models.description import HandDescription, WorkPlane

__all__ = ["QPTasks", "build_limits"]


class QPTasks:
    """The cost terms of the tick's QP, in the order the QP stacks them.

    Attributes:
        hold: a height/tilt hold per hand.
        fingertips: all fingertips in one task, or ``None`` without fingertips.
        posture: the posture term (in :attr:`all` only with a weight > 0).
        all: every task passed to the QP.
    """

    def __init__(
        self,
        scenario: RobotScenario,
        configuration: Configuration,
        hands: Sequence[HandDescription],
        plane: WorkPlane,
        twist_tasks: Sequence[Any],
        finger_constraint: FingerConstraint | None,
        q0: np.ndarray,
    ) -> None:
        qp = scenario.qp
        self.hold = [
            PlaneHoldTask.from_configuration(configuration, h.frame, plane, gain=qp["plane_gain"])
            for h in hands
        ]
        # All fingertips in one task (one batched evaluation, one target update per tick),
        # on the limit's own fingertips and bases (so both share one FingertipSet): planar
        # fingers track [u_j0, 0] in their finger plane (rows f_x, f_y, f_n), 3-D fingers
        # their hand-frame velocity (§D.2, §D.4).
        tips = finger_constraint.fingertips if finger_constraint is not None else ()
        weight = qp["finger_weight"]
        self.fingertips = (
            FingertipTasks(
                [tip.hand_frame for tip in tips],
                [tip.tip_frame for tip in tips],
                np.array([tip.basis for tip in tips]),
                # planar fingers: weight 1 on the normal row, which holds the finger plane
                cost=np.array(
                    [[weight, weight, weight if tip.dimension == 3 else 1.0] for tip in tips]
                ),
            )
            if tips
            else None
        )
        self.posture = PostureTask(q0, cost=max(qp["posture_weight"], 0.0))
        self.all: list[Any] = [*twist_tasks, *self.hold]
        if self.fingertips is not None:
            self.all.append(self.fingertips)
        if qp["posture_weight"] > 0:
            self.all.append(self.posture)


def build_limits(
    scenario: RobotScenario,
    model: Any,
    configuration: Configuration,
    hands: Sequence[HandDescription],
    plane: WorkPlane,
    finger_constraint: FingerConstraint | None,
    finger_groups: Sequence[Sequence[int]],
    spacing: float | None,
    hand_law: str,
) -> list[Any]:
    """The QP's limits: joint limits, then the barrier rows (module docstring).

    Args:
        scenario: its ``qp`` settings and obstacles.
        model: the robot's Pinocchio model.
        configuration: the start (the hands' start separation is checked against the row).
        hands: the hands, in the controller's order.
        plane: the work plane, with its origin.
        finger_constraint: the fingertips' sector rows, or ``None`` without fingertips.
        finger_groups: the fingertips of each hand, as indices into the constraint's.
        spacing: §B.6's fingertip spacing [m], or ``None``.
        hand_law: ``"nonholonomic"`` (obstacle rows) or ``"dynamic"``.
    """
    qp = scenario.qp
    alpha = qp["barrier_alpha"]
    limits: list[Any] = [JointLimits(model)]
    if finger_constraint is not None:
        limits.append(finger_constraint)
        # §B.6's spacing as rows too, as the sector factors are (per hand, every pair)
        pairs = [pair for group in finger_groups for pair in combinations(group, 2)]
        if spacing is not None and pairs:
            limits.append(FingertipSpacing(finger_constraint, pairs, spacing, alpha=alpha))
    if scenario.obstacles and hand_law == "nonholonomic":
        from dualnav.kinematics.limits.plane_obstacle import PlaneObstacleLimit

        assert plane.origin is not None  # the controller's plane has its origin set

        # The law keeps the agents out of the obstacles; this makes it hold for the
        # robot too, whatever the tracking error (EQUATIONS.md §D.3 style barrier rows).
        limits.append(
            PlaneObstacleLimit(
                [h.frame for h in hands],
                plane.origin,
                plane.x_axis,
                plane.y_axis,
                np.array([o.center for o in scenario.obstacles]),
                np.array([o.radius for o in scenario.obstacles]),
                alpha=alpha,
            )
        )
    if qp["hand_separation"] > 0 and len(hands) >= 2:
        a, b = (configuration.get_frame_position(h.frame) for h in hands[:2])
        start = float(np.linalg.norm(a - b))
        if start <= qp["hand_separation"]:
            warnings.warn(
                f"qp.hand_separation = {qp['hand_separation']:g} m is not below the "
                f"hands' start separation {start:.4g} m: the row cannot hold at the start, "
                "and the ticks are relaxed (slack on it) until the hands are that far apart",
                DualnavWarning,
                stacklevel=4,
            )
        limits.append(
            HandSeparation(hands[0].frame, hands[1].frame, qp["hand_separation"], alpha=alpha)
        )
    return limits
