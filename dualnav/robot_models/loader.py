r"""Loading a robot: bundled names or description files, checked against the model, cached.

:func:`load_robot` reads a robot description (schema:
:mod:`dualnav.robot_models.description_file`), loads the URDF with Pinocchio (fixed base),
adds the description's extra frames (``frame_parent``/``tip_parent``), checks every name
and the kinematic tree, computes the neutral configuration and checks that the neutral
agent states are well defined (EQUATIONS.md §D.1): the heading axis is not normal to the
work plane, and each fingertip lies inside its default sector (§B.3, §D.4).
"""

from __future__ import annotations

import functools
import os
import warnings
from pathlib import Path

from dualnav.errors import DualnavWarning, RobotDescriptionError, suggest
from dualnav.robot_models.description import (
    RobotDescription,
)
from dualnav.robot_models.description_file import read_description
from dualnav.robot_models.model_checks import (
    check_finger_mobility,
    check_hands,
    check_neutral_states,
    neutral_configuration,
)
from dualnav.robot_models.robot import Robot
from dualnav.robot_models.urdf_model import apply_srdf, build_models

_DATA = Path(__file__).parent / "data"
BUNDLED: dict[str, Path] = {
    "dualnav-bimanual": _DATA / "dualnav_bimanual" / "dualnav_bimanual.toml",
    "alex_psyonic_hands": _DATA / "alex_psyonic_hands.toml",
    "baxter": _DATA / "baxter.toml",
}
"""Bundled robot names and their description files."""


def list_robots() -> list[str]:
    """Names of the bundled robots, accepted by :func:`load_robot`."""
    return list(BUNDLED)


def resolve_robot(name_or_path: str | Path) -> Path:
    """The description file of a bundled robot name or of a path to a robot TOML.

    Raises:
        RobotDescriptionError: neither a bundled name nor an existing file.
    """
    if not isinstance(name_or_path, (str, os.PathLike)):
        raise RobotDescriptionError(
            f"robot = {name_or_path!r}: expected a bundled robot name ({', '.join(BUNDLED)}) "
            "or the path of a robot description file"
        )
    if isinstance(name_or_path, str) and name_or_path in BUNDLED:
        return BUNDLED[name_or_path].resolve()
    path = Path(name_or_path).expanduser()
    if not path.is_file():
        raise RobotDescriptionError(
            f"robot {str(name_or_path)!r}{suggest(str(name_or_path), list(BUNDLED))}: not a "
            f"bundled robot ({', '.join(BUNDLED)}) and not a robot description file"
            + ("" if path.is_absolute() else f" (no file at {path.resolve()})")
        )
    return path.resolve()


def load_robot(name_or_path: str | Path) -> Robot:
    """Load a bundled robot (:func:`list_robots`) or a robot description TOML file.

    Each file is loaded once and cached (keyed on its resolved path); repeated calls return
    the same :class:`Robot`.

    Raises:
        RobotDescriptionError: bad description, URDF, SRDF, limits, tree or neutral.
        FrameNotFound: a frame or joint named by the description does not exist.
    """
    return _load_cached(resolve_robot(name_or_path))


@functools.cache
def _load_cached(path: Path) -> Robot:
    return build_robot(read_description(path), str(path))


def build_robot(description: RobotDescription, source: str = "") -> Robot:
    """Load ``description``'s URDF and check the description against it (no caching).

    Args:
        description: the robot description.
        source: name used in error messages (default: the description's name).
    """
    source = source or description.name
    model, collision_model, visual_model, joints = build_models(
        description.urdf, description.package_dirs, source
    )
    if joints.mimics and not description.independent_mimic_joints:
        pairs = ", ".join(f"{joint} (mimics {of})" for joint, of in joints.mimics)
        warnings.warn(
            f"{source}: the URDF's mimic joints {pairs} are independent joints for dualnav "
            "(as for Pinocchio): the QP moves each within its own limits and keeps no "
            "relation between them; set independent_mimic_joints = true in the description "
            "to say that this is meant",
            DualnavWarning,
            stacklevel=2,
        )
    if description.srdf is not None:
        apply_srdf(model, collision_model, description.srdf, source)
    check_hands(model, description, source)
    q = neutral_configuration(model, description, source)
    check_neutral_states(model, description, q, source)
    check_finger_mobility(model, description, q, source)
    return Robot(model, collision_model, visual_model, description, q)
