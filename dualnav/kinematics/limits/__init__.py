"""Limits and constraints of the differential-IK QP (EQUATIONS.md §D.3, §D.4)."""

from dualnav.kinematics.limits.finger_constraint import FingerConstraint
from dualnav.kinematics.limits.fingertip_sets import (
    FingertipCone,
    FingertipSector,
    safety_offsets,
)
from dualnav.kinematics.limits.fingertip_spacing import FingertipSpacing
from dualnav.kinematics.limits.hand_separation import HandSeparation
from dualnav.kinematics.limits.joint_limits import JointLimits
from dualnav.kinematics.limits.limit import BarrierLimit, Limit
from dualnav.kinematics.limits.sector_functions import (
    cone_sector_constraints,
    planar_sector_constraints,
)

__all__ = [
    "BarrierLimit",
    "FingerConstraint",
    "FingertipCone",
    "FingertipSector",
    "FingertipSpacing",
    "HandSeparation",
    "JointLimits",
    "Limit",
    "cone_sector_constraints",
    "planar_sector_constraints",
    "safety_offsets",
]
