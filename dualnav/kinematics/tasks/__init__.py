"""Tasks of the differential-IK QP (EQUATIONS.md §D.2, §D.3)."""

from dualnav.kinematics.tasks.fingertip_task import FingertipTask, FingertipTask3D
from dualnav.kinematics.tasks.fingertip_tasks import FingertipTaskGroup, FingertipTasks
from dualnav.kinematics.tasks.hand_frame_task import HandFrameTask, HandFrameTaskGroup
from dualnav.kinematics.tasks.planar_twist_task import PlanarTwistTask
from dualnav.kinematics.tasks.plane_hold_task import PlaneHoldTask
from dualnav.kinematics.tasks.posture_task import PostureTask
from dualnav.kinematics.tasks.task import Task, TaskGroup

__all__ = [
    "FingertipTask",
    "FingertipTask3D",
    "FingertipTaskGroup",
    "FingertipTasks",
    "HandFrameTask",
    "HandFrameTaskGroup",
    "PlanarTwistTask",
    "PlaneHoldTask",
    "PostureTask",
    "Task",
    "TaskGroup",
]
