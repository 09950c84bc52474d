"""Kinematics: configuration, agent states, tasks, limits and the QP (EQUATIONS.md §D)."""

from dualnav.kinematics.agent_states import (
    PlaneAxes,
    hand_state,
    hand_state_jacobian,
    out_of_plane_jacobian,
    out_of_plane_state,
    plane_axes,
    plane_normal_in_hand,
)
from dualnav.kinematics.configuration import Configuration
from dualnav.kinematics.fingertip_states import (
    FingertipSet,
    finger_plane_jacobian,
    finger_plane_position,
    fingertip_jacobian,
    fingertip_position,
)
from dualnav.kinematics.ik_result import IKInfo, IKResult
from dualnav.kinematics.limits import (
    BarrierLimit,
    FingerConstraint,
    FingertipCone,
    FingertipSector,
    FingertipSpacing,
    HandSeparation,
    JointLimits,
    Limit,
    cone_sector_constraints,
    planar_sector_constraints,
    safety_offsets,
)
from dualnav.kinematics.qp import (
    CheckedSolution,
    PreparedIK,
    build_ik,
    prepare_ik,
    prepared_ik,
    solve_ik,
)
from dualnav.kinematics.qp_problem import IKProblem
from dualnav.kinematics.safety import safe_step
from dualnav.kinematics.tasks import (
    FingertipTask,
    FingertipTask3D,
    FingertipTasks,
    PlanarTwistTask,
    PlaneHoldTask,
    PostureTask,
    Task,
)

__all__ = [
    "BarrierLimit",
    "CheckedSolution",
    "Configuration",
    "FingerConstraint",
    "FingertipCone",
    "FingertipSector",
    "FingertipSet",
    "FingertipSpacing",
    "FingertipTask",
    "FingertipTask3D",
    "FingertipTasks",
    "HandSeparation",
    "IKInfo",
    "IKProblem",
    "IKResult",
    "JointLimits",
    "Limit",
    "PlanarTwistTask",
    "PlaneAxes",
    "PlaneHoldTask",
    "PostureTask",
    "PreparedIK",
    "Task",
    "build_ik",
    "cone_sector_constraints",
    "finger_plane_jacobian",
    "finger_plane_position",
    "fingertip_jacobian",
    "fingertip_position",
    "hand_state",
    "hand_state_jacobian",
    "out_of_plane_jacobian",
    "out_of_plane_state",
    "planar_sector_constraints",
    "plane_axes",
    "plane_normal_in_hand",
    "prepare_ik",
    "prepared_ik",
    "safe_step",
    "safety_offsets",
    "solve_ik",
]
