"""The scenarios shipped with dualnav (SCENARIOS.md §1 and §2 built-in names)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

from dualnav.control.schema import read_text_file
from dualnav.errors import ScenarioError

_KINDS = ("planar", "robot")


def _folder(kind: str) -> Any:
    return resources.files("dualnav").joinpath("scenarios").joinpath(kind)


def builtin_names(kind: str) -> list[str]:
    """Names of the built-in scenarios of ``kind`` (``"planar"`` or ``"robot"``), sorted."""
    folder = _folder(kind)
    if not folder.is_dir():
        return []
    return sorted(p.name[: -len(".toml")] for p in folder.iterdir() if p.name.endswith(".toml"))


def builtin_text(kind: str, name: str) -> str:
    """The TOML text of a built-in scenario; an unknown name lists the known ones."""
    names = builtin_names(kind)
    if name not in names:
        raise ScenarioError(
            f"{name!r} is neither a file nor a built-in {kind} scenario; built-in: "
            + ", ".join(names)
        )
    return _folder(kind).joinpath(name + ".toml").read_text(encoding="utf-8")


def resolve(kind: str, name_or_path: str) -> tuple[str, str]:
    """``(source label, TOML text)`` for a path to a file or a built-in name."""
    path = Path(name_or_path)
    # a folder that happens to carry a built-in's name (say an earlier `--out grasp`) is
    # not a scenario file
    if path.suffix == ".toml" or path.is_file() or "/" in name_or_path:
        return str(path), read_text_file(path)
    return f"built-in {name_or_path}", builtin_text(kind, name_or_path)
