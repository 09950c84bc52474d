"""Reading a URDF into Pinocchio models, with errors that name the joint at fault.

The QP of EQUATIONS.md §D.3 bounds every joint velocity by
``max(-v_max, (q_min - q)/dt) <= v <= min(v_max, (q_max - q)/dt)``, so every movable joint
must be a one-degree-of-freedom joint (revolute or prismatic) with finite position limits
``lower < upper`` and a velocity limit ``v_max > 0``. This is checked on the URDF text
before Pinocchio parses it (Pinocchio refuses some of these cases with a message that names
no joint), and again on the parsed model.
"""

from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ElementTree
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import numpy as np
import pinocchio as pin

from dualnav.errors import RobotDescriptionError

T = TypeVar("T")

_UNBOUNDED = 1e10  # |limit| beyond this is Pinocchio's "no limit"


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


_XACRO_NAMESPACE = "{http://www.ros.org/wiki/xacro}"


def _check_not_xacro(root: ElementTree.Element, urdf: Path, source: str) -> None:
    """Refuse a xacro file: its macros and ``${...}`` would reach Pinocchio unexpanded."""
    for element in root.iter():
        values = [element.text or "", *element.attrib.values()]
        if element.tag.startswith(_XACRO_NAMESPACE) or any("${" in v for v in values):
            what = (
                f"<xacro:{element.tag.removeprefix(_XACRO_NAMESPACE)}>"
                if element.tag.startswith(_XACRO_NAMESPACE)
                else next(v for v in values if "${" in v)
            )
            raise RobotDescriptionError(
                f"{source}: URDF {urdf}: {what!r} is xacro, not URDF: expected a plain URDF; "
                f"expand it first (xacro {urdf.name} > {urdf.stem}_expanded.urdf)"
            )


def check_urdf_joints(urdf: Path, source: str) -> list[tuple[str, str]]:
    """Check that ``urdf`` is well-formed XML and every movable joint has usable limits.

    Returns:
        The mimic joints, ``(joint, the joint it mimics)``: Pinocchio loads them as
        independent joints, and so does dualnav.

    Raises:
        RobotDescriptionError: malformed XML, a xacro file, a floating/planar/continuous
            joint, or a revolute/prismatic joint without finite limits ``lower < upper`` or
            with a velocity limit ``<= 0``; the message names the joint.
    """
    try:
        root = ElementTree.parse(urdf).getroot()
    except ElementTree.ParseError as error:
        raise RobotDescriptionError(f"{source}: malformed URDF {urdf}: {error}") from error
    if root.tag != "robot":
        raise RobotDescriptionError(
            f"{source}: malformed URDF {urdf}: root element <{root.tag}>, expected <robot>"
        )
    _check_not_xacro(root, urdf, source)
    mimics = []
    for joint in root.findall("joint"):  # <robot>'s own joints, not <transmission>'s
        name, kind = joint.get("name", "?"), joint.get("type", "?")
        where = f"{source}: URDF {urdf.name}: joint {name!r}"
        if kind == "fixed":
            continue
        mimic = joint.find("mimic")
        if mimic is not None:
            mimics.append((name, mimic.get("joint", "?")))
        if kind not in ("revolute", "prismatic"):
            raise RobotDescriptionError(
                f"{where} has type {kind!r} without position limits: expected a revolute or "
                "prismatic joint with limits (or fixed)"
            )
        limit = joint.find("limit")
        if limit is None:
            raise RobotDescriptionError(f"{where} has no <limit>: expected lower, upper, velocity")
        lower, upper = _float_attribute(limit, "lower"), _float_attribute(limit, "upper")
        velocity = _float_attribute(limit, "velocity")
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
        if velocity is None or not np.isfinite(velocity) or velocity <= 0.0:
            raise RobotDescriptionError(
                f"{where}: velocity limit = {limit.get('velocity')!r}: expected a number > 0"
            )
    return mimics


def check_model_limits(model: pin.Model, source: str) -> None:
    """Check every joint of a parsed model as :func:`check_urdf_joints` does the URDF."""
    for j in range(1, model.njoints):
        joint, name = model.joints[j], model.names[j]
        if joint.nq != 1 or joint.nv != 1:
            raise RobotDescriptionError(
                f"{source}: joint {name!r} is a {joint.shortname()} (nq = {joint.nq}): "
                "expected a revolute or prismatic joint with limits"
            )
        lo, up = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
        vmax = model.velocityLimit[joint.idx_v]
        if not (abs(lo) < _UNBOUNDED and abs(up) < _UNBOUNDED and lo < up):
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
) -> tuple[pin.Model, pin.GeometryModel, pin.GeometryModel, list[tuple[str, str]]]:
    """Parse ``urdf`` (fixed base) into kinematic, collision and visual models.

    The fourth element lists the mimic joints (:func:`check_urdf_joints`).

    Raises:
        RobotDescriptionError: the URDF cannot be loaded; the message says why (urdfdom's
            reason, a missing mesh, a joint without limits ...).
    """
    mimics = check_urdf_joints(urdf, source)
    dirs = [str(d) for d in package_dirs] or [str(urdf.parent)]
    result, log, failure = _capture_stderr(
        lambda: pin.buildModelsFromUrdf(str(urdf), package_dirs=dirs)
    )
    if failure is not None or result is None:
        reasons = [
            line.split("Error:", 1)[1].strip() for line in log.splitlines() if "Error:" in line
        ]
        detail = "; ".join(reasons) or _one_line(str(failure))
        raise RobotDescriptionError(
            f"{source}: malformed URDF {urdf}: Pinocchio cannot load it: {detail}"
        ) from failure
    model, collision_model, visual_model = result
    check_model_limits(model, source)
    return model, collision_model, visual_model, mimics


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
