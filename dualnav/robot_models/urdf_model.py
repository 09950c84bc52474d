r"""Reading a URDF into Pinocchio models, with errors that name the joint at fault.

The QP of EQUATIONS.md §D.3 bounds every joint velocity by
``max(-v_max, (q_min - q)/dt) <= v <= min(v_max, (q_max - q)/dt)``, so every movable joint
must be a one-degree-of-freedom joint with a velocity limit ``v_max > 0``: revolute or
prismatic with finite position limits ``lower < upper``, or continuous. A continuous joint
is loaded as a revolute joint without position limits (``lower = -inf``, ``upper = +inf``
as far as the bounds go): its angle is one coordinate that is not wrapped, and only its
velocity limit bounds it (Pinocchio's own continuous joint has two coordinates,
``cos`` and ``sin``). This is checked on the URDF text before Pinocchio parses it
(Pinocchio refuses some of these cases with a message that names no joint), and again on
the parsed model.
"""

from __future__ import annotations

import math
import os
import tempfile
import xml.etree.ElementTree as ElementTree
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

import numpy as np
import pinocchio as pin

from dualnav.errors import MAX_MAGNITUDE, RobotDescriptionError

T = TypeVar("T")

_UNBOUNDED = 1e10  # |limit| beyond this is Pinocchio's "no limit"
#: The position limits written for a continuous joint (the largest double: "no limit").
_NO_LIMIT = 1.7976931348623157e308


@dataclass(frozen=True)
class UrdfJoints:
    """What :func:`check_urdf_joints` found beyond the checks.

    Attributes:
        mimics: ``(joint, the joint it mimics)``: Pinocchio loads mimic joints as
            independent joints, and so does dualnav.
        continuous: the continuous joints, loaded as revolute joints without position limits.
    """

    mimics: tuple[tuple[str, str], ...] = ()
    continuous: tuple[str, ...] = ()


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _float_attribute(element: ElementTree.Element, key: str) -> float | None:
    text = element.get(key)
    if text is None:
        return None
    try:
        return float(text)
    except ValueError:
        return float("nan")


def _xacro_tag(tag: str) -> str | None:
    """``"xacro:name"`` for an element in a xacro namespace (any of its URI spellings)."""
    if tag.startswith("{"):
        uri, _, name = tag[1:].partition("}")
        if "xacro" in uri.lower():
            return f"xacro:{name}"
    return None


def _check_not_xacro(root: ElementTree.Element, urdf: Path, source: str) -> None:
    """Refuse a xacro file: its macros and ``${...}`` would reach Pinocchio unexpanded.

    A xacro element (``<xacro:include>``, ``<xacro:macro>``, in whatever namespace URI
    spelling) or a ``${...}`` / ``$(...)`` substitution in an attribute gives it away.
    """
    for element in root.iter():
        if not isinstance(element.tag, str):  # comments, processing instructions
            continue
        what = _xacro_tag(element.tag)
        if what is not None:
            what = f"<{what}>"
        else:
            what = next((v for v in element.attrib.values() if "${" in v or "$(" in v), None)
        if what is not None:
            raise RobotDescriptionError(
                f"{source}: URDF {urdf}: {what!r} is xacro, not URDF: expected a plain URDF; "
                f"expand it first (xacro {urdf.name} > {urdf.stem}_expanded.urdf)"
            )


def _parse(urdf: Path, source: str) -> ElementTree.Element:
    try:
        root = ElementTree.parse(urdf).getroot()
    except ElementTree.ParseError as error:
        raise RobotDescriptionError(f"{source}: malformed URDF {urdf}: {error}") from error
    if root.tag != "robot":
        raise RobotDescriptionError(
            f"{source}: malformed URDF {urdf}: root element <{root.tag}>, expected <robot>"
        )
    return root


def _check_origins(root: ElementTree.Element, urdf: Path, source: str) -> None:
    """Every ``<origin xyz rpy>`` is three finite numbers of sane magnitude."""
    for parent in root.iter():
        for origin in parent.findall("origin"):
            for key in ("xyz", "rpy"):
                text = origin.get(key)
                if text is None:
                    continue
                try:
                    values = [float(v) for v in text.split()]
                except ValueError:
                    values = []
                if len(values) != 3 or not all(
                    math.isfinite(v) and abs(v) <= MAX_MAGNITUDE for v in values
                ):
                    owner = f"{parent.tag} {parent.get('name', '?')!r}"
                    raise RobotDescriptionError(
                        f"{source}: URDF {urdf.name}: {owner}: origin {key} = {text!r}: "
                        f"expected three finite numbers of magnitude <= {MAX_MAGNITUDE:g}"
                    )


def check_urdf_joints(
    urdf: Path, source: str, root: ElementTree.Element | None = None
) -> UrdfJoints:
    """Check that ``urdf`` is well-formed XML and every movable joint has usable limits.

    ``root``: the URDF already parsed (by :func:`build_models`), else it is read here.

    Raises:
        RobotDescriptionError: malformed XML, a xacro file, a floating or planar joint, a
            revolute/prismatic joint without finite limits ``lower < upper``, or a movable
            joint without a velocity limit ``> 0``; the message names the joint.
    """
    if root is None:
        root = _parse(urdf, source)
    _check_not_xacro(root, urdf, source)
    _check_origins(root, urdf, source)
    mimics, continuous = [], []
    for joint in root.findall("joint"):  # <robot>'s own joints, not <transmission>'s
        name, kind = joint.get("name", "?"), joint.get("type", "?")
        where = f"{source}: URDF {urdf.name}: joint {name!r}"
        if kind == "fixed":
            continue
        mimic = joint.find("mimic")
        if mimic is not None:
            mimics.append((name, mimic.get("joint", "?")))
        if kind not in ("revolute", "prismatic", "continuous"):
            raise RobotDescriptionError(
                f"{where} has type {kind!r}: expected a revolute, prismatic or continuous "
                "joint (or fixed); dualnav loads a fixed base"
            )
        limit = joint.find("limit")
        if limit is None:
            expected = "velocity" if kind == "continuous" else "lower, upper, velocity"
            raise RobotDescriptionError(f"{where} has no <limit>: expected {expected}")
        if kind == "continuous":
            continuous.append(name)
        else:
            lower, upper = _float_attribute(limit, "lower"), _float_attribute(limit, "upper")
            if lower is None or upper is None or not (np.isfinite(lower) and np.isfinite(upper)):
                raise RobotDescriptionError(
                    f"{where}: position limits lower = {limit.get('lower')!r}, upper = "
                    f"{limit.get('upper')!r}: expected two finite numbers"
                )
            if not lower < upper:
                raise RobotDescriptionError(
                    f"{where}: position limits lower = {lower:g}, upper = {upper:g}: expected "
                    "lower < upper"
                )
        velocity = _float_attribute(limit, "velocity")
        if velocity is None or not np.isfinite(velocity) or not 0.0 < velocity <= MAX_MAGNITUDE:
            raise RobotDescriptionError(
                f"{where}: velocity limit = {limit.get('velocity')!r}: expected a number > 0 "
                f"and <= {MAX_MAGNITUDE:g}"
            )
    return UrdfJoints(tuple(mimics), tuple(continuous))


def _unbounded_revolute_text(
    urdf: Path, root: ElementTree.Element, continuous: tuple[str, ...], source: str
) -> str:
    """The URDF with its continuous joints made revolute without position limits.

    ``root`` is the parsed URDF, changed in place. Relative mesh file names are made
    absolute (relative to the URDF's folder), since the text is parsed without a file.
    """
    for joint in root.findall("joint"):
        if joint.get("name") in continuous:
            joint.set("type", "revolute")
            limit = joint.find("limit")
            assert limit is not None  # checked by check_urdf_joints
            limit.set("lower", repr(-_NO_LIMIT))
            limit.set("upper", repr(_NO_LIMIT))
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        if name and "://" not in name and not os.path.isabs(name):
            path = (urdf.parent / name).resolve()
            if not path.is_file():  # Pinocchio would name only its mesh loader's source
                raise RobotDescriptionError(
                    f"{source}: URDF {urdf}: mesh {name!r}: no file at {path}"
                )
            mesh.set("filename", str(path))
    return ElementTree.tostring(root, encoding="unicode")


def check_model_limits(model: pin.Model, source: str, continuous: tuple[str, ...] = ()) -> None:
    """Check every joint of a parsed model as :func:`check_urdf_joints` does the URDF.

    The joints named in ``continuous`` have no position limits.
    """
    for j in range(1, model.njoints):
        joint, name = model.joints[j], model.names[j]
        if joint.nq != 1 or joint.nv != 1:
            raise RobotDescriptionError(
                f"{source}: joint {name!r} is a {joint.shortname()} (nq = {joint.nq}): "
                "expected a revolute, prismatic or continuous joint"
            )
        lo, up = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
        vmax = model.velocityLimit[joint.idx_v]
        if name not in continuous and not (
            abs(lo) < _UNBOUNDED and abs(up) < _UNBOUNDED and lo < up
        ):
            raise RobotDescriptionError(
                f"{source}: joint {name!r} has position limits [{lo:g}, {up:g}]: expected "
                "finite limits with lower < upper"
            )
        if not (np.isfinite(vmax) and vmax > 0.0):
            raise RobotDescriptionError(
                f"{source}: joint {name!r} has velocity limit {vmax:g}: expected > 0"
            )


def _capture_stderr(call: Callable[[], T]) -> tuple[T | None, str, Exception | None]:
    """Run ``call`` with file descriptor 2 redirected (urdfdom prints its reasons there)."""
    with tempfile.TemporaryFile(mode="w+b") as sink:
        saved = os.dup(2)
        try:
            os.dup2(sink.fileno(), 2)
            try:
                result, failure = call(), None
            except Exception as error:  # noqa: BLE001 - re-raised by the caller
                result, failure = None, error
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        sink.seek(0)
        return result, sink.read().decode("utf-8", "replace"), failure


def build_models(
    urdf: Path, package_dirs: tuple[Path, ...], source: str
) -> tuple[pin.Model, pin.GeometryModel, pin.GeometryModel, UrdfJoints]:
    """Parse ``urdf`` (fixed base) into kinematic, collision and visual models.

    The fourth element is what :func:`check_urdf_joints` found (mimic and continuous joints).

    Raises:
        RobotDescriptionError: the URDF cannot be loaded; the message says why (urdfdom's
            reason, a missing mesh, a joint without limits ...).
    """
    root = _parse(urdf, source)  # once, for the checks and a rewrite
    joints = check_urdf_joints(urdf, source, root)
    dirs = [str(d) for d in package_dirs] or [str(urdf.parent)]
    if joints.continuous:
        text = _unbounded_revolute_text(urdf, root, joints.continuous, source)

        def build() -> tuple[pin.Model, pin.GeometryModel, pin.GeometryModel]:
            model = pin.buildModelFromXML(text)
            kinds = (pin.GeometryType.COLLISION, pin.GeometryType.VISUAL)
            collision, visual = (
                pin.buildGeomFromUrdfString(model, text, kind, package_dirs=dirs) for kind in kinds
            )
            return model, collision, visual

    else:

        def build() -> tuple[pin.Model, pin.GeometryModel, pin.GeometryModel]:
            return pin.buildModelsFromUrdf(str(urdf), package_dirs=dirs)

    result, log, failure = _capture_stderr(build)
    if failure is not None or result is None:
        reasons = [
            line.split("Error:", 1)[1].strip() for line in log.splitlines() if "Error:" in line
        ]
        detail = "; ".join(reasons) or _one_line(str(failure))
        raise RobotDescriptionError(
            f"{source}: malformed URDF {urdf}: Pinocchio cannot load it: {detail}"
        ) from failure
    model, collision_model, visual_model = result
    check_model_limits(model, source, joints.continuous)
    return model, collision_model, visual_model, joints


def apply_srdf(
    model: pin.Model, collision_model: pin.GeometryModel, srdf: Path, source: str
) -> None:
    """Load the SRDF's reference postures into ``model`` and its collision pairs."""
    try:
        pin.loadReferenceConfigurations(model, str(srdf), False)
        collision_model.addAllCollisionPairs()
        pin.removeCollisionPairs(model, collision_model, str(srdf), False)
    except Exception as error:  # Pinocchio raises RuntimeError/ValueError variously
        raise RobotDescriptionError(
            f"{source}: srdf {srdf} cannot be loaded: {_one_line(str(error))}"
        ) from error
