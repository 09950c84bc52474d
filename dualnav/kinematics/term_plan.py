r"""Tasks and limits as compiled terms: a kind code and its numbers (EQUATIONS.md §D.3).

A built-in task or limit describes itself for the QP with
:meth:`~dualnav.kinematics.tasks.Task.compiled_term` (and the same method of
:class:`~dualnav.kinematics.limits.limit.Limit`): a :class:`CompiledTerm` holding its kind
(one of the codes below), the integers and the joint masks fixed once its model is known
(frame indices, the joints moving each frame) and the size of its *parameters*: the numbers
that may change between ticks (weights, targets, gains, axes), which the task or limit keeps
in one array, ``compiled_parameters``, in the order its kind's compiled code reads them
(:func:`bind_parameters`: its attributes are views of that array, so every change made
through them is read at the next tick, and nothing is gathered per task).
:class:`TermPlan` lays the terms of one problem out back to back for
:func:`~dualnav.kinematics.term_kernel.assemble_terms`, which evaluates them all in one
call. A task or limit without a compiled term (``None``: every custom one,
and a built-in one whose subclass may have changed its arithmetic) is evaluated through its
Python methods, into the same arrays.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Kind codes of the compiled terms (:mod:`~dualnav.kinematics.term_kernel`).
HAND_TWIST, PLANE_HOLD, FINGERTIPS, POSTURE, JOINT_BOUNDS, FINGER_ROWS = range(1, 7)
#: Statuses of a compiled evaluation.
OK, HEADING_UNDEFINED = 0, 1


@dataclass(frozen=True, eq=False)
class CompiledTerm:
    """A task's or limit's description for the compiled assembly.

    Attributes:
        kind: its kind code.
        live_size: the size of its owner's ``compiled_parameters``.
        ints: its integers (frame indices, joint indices).
        consts: its constants.
        masks: its joint masks, ``(k, nv)``.
        rows: a limit's number of rows of ``G``.
        store_values: a limit's function receiving its constraint values ``(rows,)`` after
            each assembly (its cache of margins), or ``None``.
    """

    kind: int
    live_size: int
    ints: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    consts: FloatArray = field(default_factory=lambda: np.zeros(0))
    masks: FloatArray | None = None
    rows: int = 0
    store_values: Callable[[Any, FloatArray], None] | None = None


#: The columns of :attr:`TermPlan.layout` (and of ``term_kernel.assemble_terms``' table).
KIND, INTS, CONSTS, LIVE, MASKS, ROW, ROWS, VALUES = range(8)


class TermPlan:
    """The compiled terms of one problem's tasks and limits, laid out for one model.

    Args:
        owners: the tasks and limits with a compiled term, in their QP order (tasks first).
        terms: their terms.
        nv: the model's number of velocity coordinates.
        row_starts: each term's first row in ``G`` (0 for tasks).

    Attributes:
        own_live: the owners' parameters back to back, ``(live_size,)``, as :meth:`live`
            last copied them.
    """

    def __init__(
        self,
        owners: Sequence[Any],
        terms: Sequence[CompiledTerm],
        nv: int,
        row_starts: Sequence[int],
    ) -> None:
        self.owners = tuple(owners)
        self.terms = tuple(terms)
        count = len(self.terms)
        # one row per term with the starts of its slices, and a last one with the ends
        self.layout = np.zeros((count + 1, 8), dtype=np.int64)
        ints, consts, masks, sizes = [], [], [], []
        starts = np.zeros(6, dtype=np.int64)  # ints, consts, live, masks, (rows), values
        for t, term in enumerate(self.terms):
            term_masks = np.zeros((0, nv)) if term.masks is None else term.masks
            self.layout[t] = (
                term.kind,
                starts[0],
                starts[1],
                starts[2],
                starts[3],
                row_starts[t],
                term.rows,
                starts[5],
            )
            starts += (
                term.ints.size,
                term.consts.size,
                term.live_size,
                term_masks.shape[0],
                0,
                term.rows if term.store_values is not None else 0,
            )
            ints.append(np.asarray(term.ints, dtype=np.int64))
            consts.append(np.asarray(term.consts, dtype=float))
            masks.append(np.asarray(term_masks, dtype=float).reshape(-1, nv))
            sizes.append(term.live_size)
        self.layout[count] = (0, starts[0], starts[1], starts[2], starts[3], 0, 0, starts[5])
        self.ints = np.ascontiguousarray(np.concatenate(ints or [np.zeros(0, np.int64)]))
        self.consts = np.ascontiguousarray(np.concatenate(consts or [np.zeros(0)]))
        self.masks = np.ascontiguousarray(np.concatenate(masks or [np.zeros((0, nv))]))
        self.values = np.zeros(int(starts[5]))
        self.live_size = int(starts[2])
        self._sizes = sizes
        self._stores = [
            (term.store_values, int(self.layout[t, 7]), term.rows)
            for t, term in enumerate(self.terms)
            if term.store_values is not None
        ]
        self.own_live = np.zeros(self.live_size)  # live()'s array, filled every tick

    def live(self) -> FloatArray | None:
        """Every owner's ``compiled_parameters``, back to back, ``(live_size,)``.

        Copied into the plan's own array, :attr:`own_live`, which is returned (the owners
        keep their arrays: one a caller holds stays theirs). ``None`` when they are not of
        the terms' sizes (:meth:`size_error` names the first one that is not).
        """
        if self.owners:
            try:
                np.concatenate(
                    [owner.compiled_parameters for owner in self.owners], out=self.own_live
                )
            except ValueError:  # not live_size numbers in all
                return None
        return self.own_live

    def parameters(self) -> tuple[FloatArray, ...] | None:
        """Every owner's ``compiled_parameters`` array, in order, for compiled code to copy.

        What :meth:`live` copies, as the arrays themselves, when each is a writeable 1-D
        C-contiguous float64 array of its term's size (all of the same compiled type:
        ``term_kernel.gather_parameters`` copies them into :attr:`own_live`); else ``None``.
        """
        parameters = tuple(owner.compiled_parameters for owner in self.owners)
        for array, size in zip(parameters, self._sizes, strict=True):
            if not (
                type(array) is np.ndarray
                and array.dtype == np.float64
                and array.shape == (size,)
                and array.flags.c_contiguous
                and array.flags.writeable
            ):
                return None
        return parameters

    def size_error(self) -> InvalidParameter:
        """The error naming the first owner whose parameters are not of its term's size."""
        for owner, size in zip(self.owners, self._sizes, strict=True):
            got = np.shape(owner.compiled_parameters)
            if got != (size,):
                return InvalidParameter(
                    f"{type(owner).__name__}: its compiled parameters have shape {got}: "
                    f"expected ({size},) (the numbers of its compiled term)"
                )
        return InvalidParameter(f"compiled parameters: expected {self.live_size} numbers in all")

    def store(self, configuration: Any) -> None:
        """Hand each limit that keeps them its constraint values from the last assembly."""
        for store, start, rows in self._stores:
            store(configuration, self.values[start : start + rows].copy())


def number(value: object) -> float:
    """``value`` as a float if it is one real number, else NaN (setters then refuse it).

    A Python or numpy scalar, or a one-element array.
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return float("nan")
    return float(array.reshape(-1)[0]) if array.size == 1 else float("nan")


def bind_parameters(owner: Any, fields: Sequence[tuple[str, int]]) -> FloatArray:
    """One array of an owner's numbers; each named attribute becomes a view of it.

    Args:
        owner: a task or limit.
        fields: ``(attribute, size)`` in the order of its kind's parameters; each attribute
            holds an array (or number) of that size, copied in.

    Returns:
        The array, to keep as ``owner.compiled_parameters``. The owner must then change
        these attributes in place only (their properties' setters do).
    """
    parameters = np.empty(sum(size for _, size in fields))
    start = 0
    for name, size in fields:
        view = parameters[start : start + size]
        view[...] = np.asarray(getattr(owner, name), dtype=float).reshape(size)
        setattr(owner, name, view)
        start += size
    owner._parameter_fields = tuple(fields)
    return parameters


def parameter_size(owner: Any) -> int:
    """The number of parameters :func:`bind_parameters` gave ``owner`` (its term's size)."""
    return sum(size for _, size in owner.__dict__.get("_parameter_fields", ()))


class BoundParameters:
    """Copies and pickles of an owner of :func:`bind_parameters` keep their views linked.

    ``copy.copy``, ``copy.deepcopy`` and unpickling give the new object its own
    ``compiled_parameters`` and make its attributes views of it again (the default copies
    would share the array, or hold views of the old one: the new object's setters would
    then change the original, or not reach its compiled term).
    """

    compiled_parameters: FloatArray

    def _rebind_parameters(self, own_copy: bool) -> None:
        fields = self.__dict__.get("_parameter_fields", ())
        if own_copy:
            self.compiled_parameters = np.array(self.compiled_parameters, dtype=np.float64)
        parameters = self.compiled_parameters
        start = 0
        for name, size in fields:
            view = parameters[start : start + size]
            view[...] = np.asarray(self.__dict__[name], dtype=float).reshape(size)
            self.__dict__[name] = view
            start += size
        rebind = getattr(self, "_after_rebind", None)
        if rebind is not None:
            rebind()

    def __copy__(self) -> Any:
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new._rebind_parameters(own_copy=True)
        return new

    def __deepcopy__(self, memo: dict) -> Any:
        import copy

        new = object.__new__(type(self))
        memo[id(self)] = new
        for name, value in self.__dict__.items():
            new.__dict__[name] = copy.deepcopy(value, memo)
        new._rebind_parameters(own_copy=True)
        return new

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._rebind_parameters(own_copy=True)


def inherits(owner: Any, base: type, names: Sequence[str]) -> bool:
    """Whether ``owner`` evaluates ``names`` as ``base`` does.

    Not overridden by its class (a subclass adding only constructors keeps the compiled
    term) nor on the instance.
    """
    if not isinstance(owner, base):
        return False
    cls, own = type(owner), owner.__dict__
    for name in names:  # a loop, not all() of a generator: called every tick
        if getattr(cls, name) is not getattr(base, name) or name in own:
            return False
    return True
