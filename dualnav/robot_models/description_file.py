r"""Robot description files: a TOML file beside the URDF, and its reader.

A robot description tells dualnav what it needs beyond the URDF: which frames are the hands
(the nonholonomic agents of EQUATIONS.md §A/§C, measured as in §D.1), which frames are the
fingertips (the holonomic agents of §B), their default allowed sectors (§B.3, §D.4), a
neutral configuration and the default work plane (§D.1). Units: metres, radians (keys
ending in ``_deg`` are degrees). Vectors are lists of three numbers.

.. code-block:: toml

    name = "my-robot"                   # free text, used in messages and titles
    urdf = "urdf/my_robot.urdf"         # relative to this file, absolute, or package://...
    package_dirs = ["."]                # optional: where package:// URIs are looked up,
                                        #   relative to this file; "@example-robot-data" is
                                        #   the share/ directory of example-robot-data
    srdf = "srdf/my_robot.srdf"         # optional: collision pairs and reference postures
    reference_posture = "default"       # optional (needs srdf): start from this posture
    independent_mimic_joints = false    # optional: true says that the URDF's mimic joints
                                        #   may move independently (they do: Pinocchio and
                                        #   dualnav keep no mimic relation); false warns

    [[hands]]
    name = "left"                       # unique
    frame = "left_hand"                 # the hand frame (palm centre)
    # frame_parent = "left_wrist"       # optional: add `frame` as a new frame on this one,
    # frame_offset = [0.0, 0.0, 0.05]   #   at this offset [m], with the parent's axes
    arm_joints = ["left_j1", "left_j2"] # base to hand
    heading_axis = [1.0, 0.0, 0.0]      # a_i in the hand frame (§D.1)
    finger_plane_x = [1.0, 0.0, 0.0]    # f_x in the hand frame
    finger_plane_y = [0.0, 1.0, 0.0]    # f_y in the hand frame, orthogonal to f_x
    finger_model = "planar"             # "planar" (§B) or "3d" (§D.4)

    [[hands.fingers]]
    name = "index"                      # unique within the hand
    tip_frame = "left_index_tip"        # the fingertip frame; or, for a URDF without one:
    # tip_parent = "left_index_link2"   #   attach a new frame (named tip_frame, default
    # tip_offset = [0.03, 0.0, 0.0]     #   "<hand>_<finger>_tip") at this offset [m]
    joints = ["left_index_joint1", "left_index_joint2"]   # base to tip
    sector = { center_deg = 0.0, half_angle_deg = 15.0, d_min = 0.05, d_max = 0.08 }
    # direction = [1.0, 0.0, 0.0]       # n_j in the hand frame; required for "3d"

    [neutral]                           # optional: joint = value [rad or m]; others start
    left_j2 = -1.2                      #   at 0 (or the SRDF posture), clipped into limits

    [work_plane]                        # optional, in the world frame
    origin = [0.6, 0.0, 1.0]            # omitted: the hands' mean start height
    x_axis = [0.0, 1.0, 0.0]
    y_axis = [-1.0, 0.0, 0.0]           # orthogonal to x_axis

For planar fingers ``center_deg`` is the sector centre in the finger plane, measured from
``finger_plane_x`` towards ``finger_plane_y``; for 3-D fingers the sector is a cone of
half angle ``half_angle_deg`` about ``direction`` and ``center_deg`` may be left out.
Any unknown key, missing key or value of the wrong type is refused with a one-line
:class:`~dualnav.errors.RobotDescriptionError` naming the file, the key, the value and
what was expected.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from dualnav.errors import MAX_MAGNITUDE, MAX_START_JOINT, RobotDescriptionError
from dualnav.robot_models.description import (
    FingerDescription,
    HandDescription,
    RobotDescription,
    SectorDescription,
    WorkPlane,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

EXAMPLE_ROBOT_DATA = "@example-robot-data"
"""The ``package_dirs`` entry that stands for example-robot-data's ``share/`` directory."""

_TOP = (
    {"name", "urdf", "hands"},
    {
        "package_dirs",
        "srdf",
        "reference_posture",
        "neutral",
        "work_plane",
        "independent_mimic_joints",
    },
)
_HAND = (
    {"name", "frame", "arm_joints", "heading_axis", "finger_plane_x", "finger_plane_y"},
    {"finger_model", "fingers", "frame_parent", "frame_offset"},
)
_FINGER = ({"name", "joints", "sector"}, {"tip_frame", "tip_parent", "tip_offset", "direction"})
_SECTOR = ({"half_angle_deg", "d_min", "d_max"}, {"center_deg"})
_PLANE: tuple[set[str], set[str]] = (set(), {"origin", "x_axis", "y_axis"})


class _Reader:
    """Typed access to a parsed TOML document; every error names the file and the key."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, where: str, value: Any, expected: str) -> RobotDescriptionError:
        return RobotDescriptionError(f"{self.source}: {where} = {value!r}: expected {expected}")

    def table(self, value: Any, where: str, keys: tuple[set[str], set[str]]) -> dict[str, Any]:
        required, optional = keys
        if not isinstance(value, Mapping):
            raise self.fail(where, value, "a table")
        label = where or "the top level"
        unknown = sorted(set(value) - required - optional)
        if unknown:
            raise RobotDescriptionError(
                f"{self.source}: unknown key {unknown[0]!r} in {label}; expected one of: "
                + ", ".join(sorted(required | optional))
            )
        missing = sorted(required - set(value))
        if missing:
            raise RobotDescriptionError(f"{self.source}: missing key {missing[0]!r} in {label}")
        return dict(value)

    def string(self, value: Any, where: str) -> str:
        if not isinstance(value, str) or not value:
            raise self.fail(where, value, "a non-empty string")
        return value

    def strings(self, value: Any, where: str, nonempty: bool = False) -> tuple[str, ...]:
        if (
            not isinstance(value, list)
            or not all(isinstance(v, str) and v for v in value)
            or (nonempty and not value)
        ):
            many = "a non-empty list" if nonempty else "a list"
            raise self.fail(where, value, f"{many} of non-empty strings")
        return tuple(value)

    def number(self, value: Any, where: str) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(where, value, "a number")
        if not (math.isfinite(value) and abs(value) <= MAX_MAGNITUDE):
            raise self.fail(where, value, f"a finite number of magnitude <= {MAX_MAGNITUDE:g}")
        return float(value)

    def vector(self, value: Any, where: str) -> tuple[float, float, float]:
        if (
            not isinstance(value, list)
            or len(value) != 3
            or any(isinstance(v, bool) or not isinstance(v, int | float) for v in value)
        ):
            raise self.fail(where, value, "a list of 3 numbers")
        if not all(math.isfinite(v) and abs(v) <= MAX_MAGNITUDE for v in value):
            raise self.fail(
                where, value, f"a list of 3 finite numbers of magnitude <= {MAX_MAGNITUDE:g}"
            )
        return (float(value[0]), float(value[1]), float(value[2]))

    def build(self, where: str, factory: Any, **kwargs: Any) -> Any:
        """Call a value-object constructor, prefixing its error with the file and key."""
        try:
            return factory(**kwargs)
        except RobotDescriptionError as error:
            raise RobotDescriptionError(f"{self.source}: {where}: {error}") from error


def example_robot_data_share_dir() -> Path:
    """The ``share/`` directory that holds ``example-robot-data/robots`` (installed package)."""
    for entry in sys.path:
        candidate = Path(entry, "..", "..", "..", "share").resolve()
        if (candidate / "example-robot-data" / "robots").is_dir():
            return candidate
    raise RobotDescriptionError(
        f"package_dirs entry {EXAMPLE_ROBOT_DATA!r}: example-robot-data is not installed "
        "(expected share/example-robot-data/robots next to a sys.path entry)"
    )


def _resolve_file(
    reader: _Reader, text: str, where: str, base: Path, package_dirs: tuple[Path, ...]
) -> Path:
    if text.startswith("package://"):
        relative = text[len("package://") :]
        for directory in package_dirs:
            if (directory / relative).is_file():
                return (directory / relative).resolve()
        raise reader.fail(
            where,
            text,
            "a file below one of the package_dirs ("
            + ", ".join(str(d) for d in package_dirs)
            + ")",
        )
    path = Path(text).expanduser()
    path = path if path.is_absolute() else base / path
    if not path.is_file():
        raise reader.fail(where, text, f"an existing file (no file at {path})")
    return path.resolve()


def _sector(reader: _Reader, value: Any, where: str, planar: bool) -> SectorDescription:
    data = reader.table(value, where, _SECTOR)
    if planar and "center_deg" not in data:
        raise RobotDescriptionError(
            f"{reader.source}: missing key 'center_deg' in {where} (needed by planar fingers)"
        )
    numbers = {k: reader.number(v, f"{where}.{k}") for k, v in data.items()}
    numbers.setdefault("center_deg", 0.0)
    return reader.build(where, SectorDescription, **numbers)


def _finger(reader: _Reader, value: Any, where: str, hand: str, model: str) -> FingerDescription:
    data = reader.table(value, where, _FINGER)
    name = reader.string(data["name"], f"{where}.name")
    parent = data.get("tip_parent")
    if parent is None and "tip_frame" not in data:
        raise RobotDescriptionError(
            f"{reader.source}: {where}: expected tip_frame, or tip_parent and tip_offset"
        )
    if model == "3d" and "direction" not in data:
        raise RobotDescriptionError(
            f"{reader.source}: missing key 'direction' in {where} (needed by finger_model '3d')"
        )
    return reader.build(
        where,
        FingerDescription,
        name=name,
        tip_frame=reader.string(data.get("tip_frame", f"{hand}_{name}_tip"), f"{where}.tip_frame"),
        joints=reader.strings(data["joints"], f"{where}.joints", nonempty=True),
        sector=_sector(reader, data["sector"], f"{where}.sector", model == "planar"),
        direction=(
            None
            if "direction" not in data
            else reader.vector(data["direction"], f"{where}.direction")
        ),
        tip_parent=None if parent is None else reader.string(parent, f"{where}.tip_parent"),
        tip_offset=(
            None
            if "tip_offset" not in data
            else reader.vector(data["tip_offset"], f"{where}.tip_offset")
        ),
    )


def _hand(reader: _Reader, value: Any, where: str) -> HandDescription:
    data = reader.table(value, where, _HAND)
    name = reader.string(data["name"], f"{where}.name")
    model = reader.string(data.get("finger_model", "planar"), f"{where}.finger_model")
    if model not in ("planar", "3d"):
        raise reader.fail(f"{where}.finger_model", model, "'planar' or '3d'")
    fingers = data.get("fingers", [])
    if not isinstance(fingers, list):
        raise reader.fail(f"{where}.fingers", fingers, "an array of tables ([[hands.fingers]])")
    parent = data.get("frame_parent")
    return reader.build(
        where,
        HandDescription,
        name=name,
        frame=reader.string(data["frame"], f"{where}.frame"),
        arm_joints=reader.strings(data["arm_joints"], f"{where}.arm_joints", nonempty=True),
        **{
            k: reader.vector(data[k], f"{where}.{k}")
            for k in ("heading_axis", "finger_plane_x", "finger_plane_y")
        },
        fingers=tuple(
            _finger(reader, f, f"{where}.fingers[{i}]", name, model) for i, f in enumerate(fingers)
        ),
        finger_model=model,
        frame_parent=None if parent is None else reader.string(parent, f"{where}.frame_parent"),
        frame_offset=(
            None
            if "frame_offset" not in data
            else reader.vector(data["frame_offset"], f"{where}.frame_offset")
        ),
    )


def parse_description(data: Mapping[str, Any], base: Path, source: str) -> RobotDescription:
    """Build a :class:`RobotDescription` from a parsed TOML document.

    Args:
        data: the document (``tomllib.loads`` output).
        base: directory that relative paths are resolved against.
        source: name of the document in error messages (the file path).

    Raises:
        RobotDescriptionError: unknown or missing key, wrong type, bad value, missing file.
    """
    reader = _Reader(source)
    top = reader.table(data, "", _TOP)
    dirs: list[Path] = []
    for i, entry in enumerate(reader.strings(top.get("package_dirs", []), "package_dirs")):
        path = example_robot_data_share_dir() if entry == EXAMPLE_ROBOT_DATA else base / entry
        if not path.is_dir():
            raise reader.fail(f"package_dirs[{i}]", entry, f"an existing directory ({path})")
        dirs.append(path.resolve())
    package_dirs = tuple(dirs)
    urdf = _resolve_file(reader, reader.string(top["urdf"], "urdf"), "urdf", base, package_dirs)
    srdf = None
    if "srdf" in top:
        srdf = _resolve_file(reader, reader.string(top["srdf"], "srdf"), "srdf", base, package_dirs)
    posture = top.get("reference_posture")
    if posture is not None:
        posture = reader.string(posture, "reference_posture")
        if srdf is None:
            raise reader.fail("reference_posture", posture, "an srdf key beside it")
    hands = top["hands"]
    if not isinstance(hands, list) or not hands:
        raise reader.fail("hands", hands, "a non-empty array of tables ([[hands]])")
    hand_list = tuple(_hand(reader, h, f"hands[{i}]") for i, h in enumerate(hands))
    names = [h.name for h in hand_list]
    if len(set(names)) != len(names):
        raise reader.fail("hands", names, "unique hand names")
    neutral = top.get("neutral", {})
    if not isinstance(neutral, Mapping):
        raise reader.fail("neutral", neutral, "a table of joint = value")
    plane = reader.table(top.get("work_plane", {}), "work_plane", _PLANE)
    independent_mimic = top.get("independent_mimic_joints", False)
    if not isinstance(independent_mimic, bool):
        raise reader.fail("independent_mimic_joints", independent_mimic, "true or false")
    return RobotDescription(
        name=reader.string(top["name"], "name"),
        urdf=urdf,
        package_dirs=package_dirs,
        hands=hand_list,
        neutral={k: _joint_value(reader, v, f"neutral.{k}") for k, v in neutral.items()},
        work_plane=reader.build(
            "work_plane",
            WorkPlane,
            **{k: reader.vector(v, f"work_plane.{k}") for k, v in plane.items()},
        ),
        srdf=srdf,
        reference_posture=posture,
        independent_mimic_joints=independent_mimic,
    )


def _joint_value(reader: _Reader, value: Any, where: str) -> float:
    number = reader.number(value, where)
    if abs(number) > MAX_START_JOINT:
        raise reader.fail(where, value, f"a joint value of magnitude <= {MAX_START_JOINT:g}")
    return number


def read_description(path: str | Path) -> RobotDescription:
    """Read and check a robot description TOML file (schema: this module's docstring).

    Raises:
        RobotDescriptionError: missing file, malformed TOML, or any schema error.
    """
    path = Path(path).expanduser()
    if not path.is_file():
        raise RobotDescriptionError(f"{path}: no such robot description file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise RobotDescriptionError(f"{path}: malformed TOML: {error}") from error
    return parse_description(data, path.parent.resolve(), str(path))
