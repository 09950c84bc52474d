"""Strict reading of TOML tables: every error names the key, the value and what was expected.

Scenario files are written by hand, so a typo must not pass silently: unknown keys are
errors, numbers must be finite, and each message gives the dotted path of the key
(``agents[1].start``) so that the user can find it in the file.
"""

from __future__ import annotations

import math
import numbers
import sys
import warnings
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from dualnav.errors import (
    MAX_MAGNITUDE,
    DualnavWarning,
    InvalidParameter,
    ScenarioError,
    suggest,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

_MISSING = object()
#: Largest scenario file read [bytes]: the built-ins are about 2 kB.
MAX_FILE_BYTES = 16 * 2**20


def read_text_file(path: Path | str) -> str:
    """The UTF-8 text of a scenario file, or a one-line :class:`ScenarioError` saying why not.

    Only regular files up to :data:`MAX_FILE_BYTES` are read (``/dev/zero`` or a FIFO
    would never end).
    """
    path = Path(path)
    try:
        if not path.exists():
            raise ScenarioError(f"{path}: no such file")
        if not path.is_file():
            raise ScenarioError(f"{path}: not a regular file: expected a TOML scenario file")
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ScenarioError(
                f"{path}: {size} bytes: expected a scenario file of at most {MAX_FILE_BYTES} bytes"
            )
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: cannot read the file ({exc})") from exc


def parse_toml(text: str, source: str = "<string>") -> dict[str, Any]:
    """Parse TOML text; a syntax error becomes a one-line :class:`ScenarioError`."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: TOML syntax error: {exc}") from exc


def describe(value: Any, toml: bool = True) -> str:
    """A short rendering of ``value`` for messages.

    ``toml``: a value read from a scenario file, booleans spelled as TOML writes them
    (``true``); ``False`` for a value a Python caller passed (``True``).
    """
    if toml and isinstance(value, bool):
        text = "true" if value else "false"
    else:
        text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


class Table:
    """A TOML table being read, remembering its dotted path and which keys were used."""

    def __init__(self, data: Any, path: str) -> None:
        if not isinstance(data, Mapping):
            raise ScenarioError(f"{path or 'file'} = {describe(data)}: expected a table")
        self.data = data
        self.path = path
        self.used: set[str] = set()

    def key_path(self, key: str) -> str:
        """The dotted path of ``key`` in this table."""
        return f"{self.path}.{key}" if self.path else key

    def has(self, key: str) -> bool:
        """Whether ``key`` is present."""
        return key in self.data

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        """The value of ``key`` as parsed, or ``default``; missing and no default is an error."""
        self.used.add(key)
        if key in self.data:
            return self.data[key]
        if default is _MISSING:
            raise ScenarioError(f"{self.key_path(key)} is missing: it is required")
        return default

    def number(
        self,
        key: str,
        default: Any = _MISSING,
        *,
        minimum: float | None = None,
        maximum: float | None = None,
        exclusive_minimum: float | None = None,
        exclusive_maximum: float | None = None,
        unit: str = "",
    ) -> float:
        """A finite number within the given bounds."""
        value = self.raw(key, default)
        return check_number(
            value,
            self.key_path(key),
            minimum=minimum,
            maximum=maximum,
            exclusive_minimum=exclusive_minimum,
            exclusive_maximum=exclusive_maximum,
            unit=unit,
        )

    def string(
        self, key: str, default: Any = _MISSING, choices: Iterable[str] | None = None
    ) -> str:
        """A string, optionally one of ``choices``."""
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise ScenarioError(f"{self.key_path(key)} = {describe(value)}: expected a string")
        if choices is not None:
            choices = list(choices)
            if value not in choices:
                raise ScenarioError(
                    f"{self.key_path(key)} = {describe(value)}: expected one of "
                    + ", ".join(repr(c) for c in choices)
                )
        return value

    def vector(self, key: str, length: int, default: Any = _MISSING, unit: str = "") -> list[float]:
        """A list of ``length`` finite numbers."""
        value = self.raw(key, default)
        return check_vector(value, self.key_path(key), length, unit)

    def table(self, key: str, default: Any = _MISSING) -> Table:
        """A sub-table."""
        value = self.raw(key, default)
        return Table(value, self.key_path(key))

    def array_of_tables(self, key: str) -> list[Table]:
        """An array of tables (``[[agents]]``); missing means empty."""
        value = self.raw(key, [])
        if not isinstance(value, list):
            raise ScenarioError(
                f"{self.key_path(key)} = {describe(value)}: expected an array of tables"
            )
        return [Table(item, f"{self.key_path(key)}[{i}]") for i, item in enumerate(value)]

    def finish(self, allowed: Iterable[str] | None = None) -> None:
        """Reject keys that were not read (typos), listing the keys that are allowed."""
        allowed_set = set(allowed) if allowed is not None else self.used
        unknown = [k for k in self.data if k not in allowed_set]
        if unknown:
            key = unknown[0]
            raise ScenarioError(
                f"{self.key_path(key)} = {describe(self.data[key])}: unknown key"
                f"{suggest(key, sorted(allowed_set))}; expected one of "
                + ", ".join(sorted(allowed_set))
            )


def sample_count(duration: float, dt: float) -> int:
    """The number of steps of ``dt`` in a run of ``duration``: rows at ``0, dt, ..., n dt``.

    When ``duration`` is not a multiple of ``dt`` the run ends at the last multiple below
    it (a rounding of ``1e-9`` steps is forgiven: ``0.3 / 0.1`` is 3 steps).
    """
    return int(math.floor(duration / dt + 1e-9))


def warn_uneven_duration(duration: float, dt: float, stacklevel: int = 3) -> None:
    """Warn when the run cannot end at ``duration``: it is not a multiple of ``dt``."""
    end = sample_count(duration, dt) * dt
    if duration - end > 1e-6 * dt:  # a millionth of a step: float32 inputs are not warned
        warnings.warn(
            f"duration = {duration!r} s is not a multiple of dt = {dt!r} s: the run ends "
            f"at t = {end:.12g} s, the last multiple of dt before it (its final errors are "
            "taken there); use a duration that is a whole number of steps",
            DualnavWarning,
            stacklevel=stacklevel,
        )


def check_number(
    value: Any,
    where: str,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
    exclusive_minimum: float | None = None,
    exclusive_maximum: float | None = None,
    unit: str = "",
) -> float:
    """``value`` as a finite float within bounds, or a :class:`ScenarioError` naming ``where``."""
    suffix = f" [{unit}]" if unit else ""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{where} = {describe(value)}: expected a number{suffix}")
    number = float(value)
    if not math.isfinite(number):
        raise ScenarioError(f"{where} = {describe(value)}: expected a finite number{suffix}")
    if abs(number) > MAX_MAGNITUDE:
        raise ScenarioError(
            f"{where} = {describe(value)}: expected a number of magnitude <= "
            f"{MAX_MAGNITUDE:g}{suffix}"
        )
    if minimum is not None and number < minimum:
        raise ScenarioError(
            f"{where} = {describe(value)}: expected a number >= {minimum:g}{suffix}"
        )
    if exclusive_minimum is not None and number <= exclusive_minimum:
        raise ScenarioError(
            f"{where} = {describe(value)}: expected a number > {exclusive_minimum:g}{suffix}"
        )
    if maximum is not None and number > maximum:
        raise ScenarioError(
            f"{where} = {describe(value)}: expected a number <= {maximum:g}{suffix}"
        )
    if exclusive_maximum is not None and number >= exclusive_maximum:
        raise ScenarioError(
            f"{where} = {describe(value)}: expected a number < {exclusive_maximum:g}{suffix}"
        )
    return number


def check_vector(value: Any, where: str, length: int, unit: str = "") -> list[float]:
    """``value`` as a list of ``length`` finite floats."""
    if not isinstance(value, list):
        raise ScenarioError(f"{where} = {describe(value)}: expected a list of {length} numbers")
    if len(value) != length:
        raise ScenarioError(
            f"{where} = {describe(value)}: expected {length} numbers, got {len(value)}"
        )
    return [check_number(v, f"{where}[{i}]", unit=unit) for i, v in enumerate(value)]


def check_run_arguments(
    call: str,
    duration: Any,
    scenario_duration: float,
    dt: float,
    max_steps: float,
    steps: str,
    **callbacks: Any,
) -> float:
    """The duration [s] of a run (``duration`` if given, else the scenario's), checked.

    Args:
        call: the function's name, for the messages.
        duration: the caller's override, or ``None``.
        scenario_duration: the scenario's duration [s].
        dt: the scenario's output interval or control period [s].
        max_steps: most ``duration / dt`` allowed.
        steps: what a ``dt`` is, for the message (``"output rows"``, ``"ticks"``).
        **callbacks: each must be ``None`` or callable.

    Raises:
        InvalidParameter: ``duration`` is not a finite number > 0 of at most
            :data:`~dualnav.errors.MAX_MAGNITUDE` [s], gives more than ``max_steps``, or a
            callback is not callable.
    """
    for name, callback in callbacks.items():
        if callback is not None and not callable(callback):
            raise InvalidParameter(f"{call}: {name} = {callback!r}: expected None or a function")
    if duration is None:
        length = scenario_duration
    elif (
        isinstance(duration, (bool, np.bool_))
        or not isinstance(duration, numbers.Real)  # int, float and numpy's real scalars
        or not (math.isfinite(float(duration)) and 0.0 < float(duration) <= MAX_MAGNITUDE)
    ):
        raise InvalidParameter(
            f"{call}: duration = {describe(duration, toml=False)}: expected None (the "
            "scenario's) or a finite number > 0 [s]"
        )
    else:
        length = float(duration)
    if length / dt > max_steps:
        raise InvalidParameter(
            f"{call}: duration = {length:g} s at dt = {dt:g} s is {length / dt:.3g} {steps}: "
            f"expected at most {max_steps:g}"
        )
    warn_uneven_duration(length, dt, stacklevel=4)  # check_run_arguments <- simulate_* <- user
    return length
