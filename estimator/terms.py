"""Catalog of extra regressor columns: candidate physics beyond the merged model.

The merged model of :mod:`estimator.regressor` (inertia, Coulomb / sqrt / viscous
friction, one periodic disturbance) leaves effects out that a real machine has. A
:class:`Term` is one such effect written, like the model itself, linear in an
unknown coefficient:

    f = Y(q, dq, ddq) theta + sum_terms phi_term(q, dq, ddq) theta_term

so that identification (:mod:`estimator.identify`) can add its column to Y and refit.
A term is a name, the unit of its coefficient, a description, and a pure, batched
column function ``column(q, dq, ddq) -> phi`` taking the position [m or rad],
velocity [m/s or rad/s] and acceleration [m/s^2 or rad/s^2], each of shape
(..., n_dof), and returning phi of shape (..., n_dof): the column's entry on each
axis. A per-axis term (``shared=False``, the default) gets one coefficient per axis,
labelled ``<name>_<axis>``, whose column is phi on its own axis and zero on the
others; ``axes`` restricts it to some axes. A shared term (``shared=True``, e.g. a
coupling between axes) gets one coefficient, labelled ``<name>``, whose column is
phi on every axis.

Units are written for a prismatic axis ([N], [N s/m], [kg]); on a revolute axis
read N m for N, rad for m and kg m^2 for kg (:func:`revolute_unit`).

The catalog so far:

* ``offset``: a constant force per axis, phi = 1 [N] (an amplifier or sensor
  offset, gravity on an inclined linear axis, a cable's pull). The EMPS reference
  model has it (-3.16 N).

New terms (Stribeck, other spatial frequencies, coupling, ...) are added by
defining a module-level column function (module-level so that results can travel to
worker processes by pickle) and a ``Term``, and listing it in ``CATALOG``; a term
that needs a constant of its own (a Stribeck velocity, a spatial frequency) is made
by a small factory function returning a ``Term``.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from types import MappingProxyType

import numpy as np

from ._types import FloatArray

ColumnFunction = Callable[[FloatArray, FloatArray, FloatArray], FloatArray]

_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
_UNIT_TOKEN = re.compile(r"\b(kg|N|m)\b")
_REVOLUTE = {"kg": "kg m^2", "N": "N m", "m": "rad"}


def revolute_unit(unit: str) -> str:
    """The unit `unit` (written for a prismatic axis) on a revolute axis.

    Examples
    --------
    >>> revolute_unit("N s/m"), revolute_unit("kg"), revolute_unit("N (s/m)^0.5")
    ('N m s/rad', 'kg m^2', 'N m (s/rad)^0.5')
    """
    return _UNIT_TOKEN.sub(lambda m: _REVOLUTE[m.group(1)], unit)


@dataclass(frozen=True, slots=True, kw_only=True)
class Term:
    """One candidate column of the regressor.

    Parameters
    ----------
    name : str
        Parameter name (lower case, digits and ``_``), e.g. ``"offset"``.
    unit : str
        Unit of the coefficient on a prismatic axis, e.g. ``"N"``.
    description : str
        What physical effect the term stands for.
    column : callable
        ``column(q, dq, ddq) -> phi``, inputs (..., n_dof), output (..., n_dof);
        pure and batched.
    axes : tuple of str, optional
        Axes the term acts on (per-axis terms only); None: every axis.
    shared : bool
        One coefficient for all axes instead of one per axis.

    Examples
    --------
    >>> import numpy as np
    >>> OFFSET.labels(("x", "y"))
    ('offset_x', 'offset_y')
    >>> OFFSET.on("y").columns(np.zeros((3, 2)), np.zeros((3, 2)), np.zeros((3, 2)),
    ...                        ("x", "y"))[0]
    array([[0.],
           [1.]])
    """

    name: str
    unit: str
    description: str
    column: ColumnFunction
    axes: tuple[str, ...] | None = None
    shared: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _NAME.match(self.name):
            msg = f"name must be lower case letters, digits and '_', got {self.name!r}"
            raise ValueError(msg)
        if not isinstance(self.unit, str):
            msg = f"unit must be a string, got {type(self.unit).__name__}"
            raise TypeError(msg)
        if not callable(self.column):
            msg = f"column of term {self.name!r} must be callable, got {type(self.column).__name__}"
            raise TypeError(msg)
        if self.axes is not None:
            axes = tuple(self.axes)
            if not axes or any(not isinstance(a, str) or not a for a in axes):
                msg = f"axes of term {self.name!r} must be non-empty strings, got {self.axes!r}"
                raise ValueError(msg)
            if len(set(axes)) != len(axes):
                msg = f"axes of term {self.name!r} must be unique, got {self.axes!r}"
                raise ValueError(msg)
            if self.shared:
                msg = f"a shared term ({self.name!r}) acts on every axis; do not give axes"
                raise ValueError(msg)
            object.__setattr__(self, "axes", axes)

    def on(self, *axes: str) -> Term:
        """The same term restricted to `axes`."""
        return replace(self, axes=tuple(axes))

    def term_axes(self, axis_names: Sequence[str]) -> tuple[str, ...]:
        """The axes of `axis_names` the term has a coefficient for (per-axis terms)."""
        names = tuple(axis_names)
        if self.axes is None:
            return names
        unknown = [a for a in self.axes if a not in names]
        if unknown:
            msg = f"term {self.name!r} is set on axes {unknown} that the model lacks: {names}"
            raise ValueError(msg)
        return tuple(a for a in names if a in self.axes)

    def labels(self, axis_names: Sequence[str]) -> tuple[str, ...]:
        """Parameter labels of the term for a model with `axis_names`."""
        if self.shared:
            return (self.name,)
        return tuple(f"{self.name}_{a}" for a in self.term_axes(axis_names))

    def units(self, axis_names: Sequence[str], axis_units: Sequence[str]) -> tuple[str, ...]:
        """Unit of each coefficient (in `labels` order), given each axis's unit."""
        if self.shared:
            kinds = set(axis_units)
            return (self.unit if kinds == {"m"} else revolute_unit(self.unit),)
        unit_of = dict(zip(axis_names, axis_units, strict=True))
        return tuple(
            self.unit if unit_of[a] == "m" else revolute_unit(self.unit)
            for a in self.term_axes(axis_names)
        )

    def columns(
        self, q: FloatArray, dq: FloatArray, ddq: FloatArray, axis_names: Sequence[str]
    ) -> FloatArray:
        """Regressor columns of the term, shape (..., n_dof, n_labels)."""
        names = tuple(axis_names)
        phi = np.asarray(self.column(q, dq, ddq), dtype=np.float64)
        if phi.shape != q.shape:
            msg = (
                f"column function of term {self.name!r} must return shape {q.shape} "
                f"(..., n_dof), got {phi.shape}"
            )
            raise ValueError(msg)
        if self.shared:
            return phi[..., None]
        axes = self.term_axes(names)
        out = np.zeros((*q.shape, len(axes)))
        for j, a in enumerate(axes):  # loop over the term's axes, not samples
            i = names.index(a)
            out[..., i, j] = phi[..., i]
        return out


def _constant(q: FloatArray, dq: FloatArray, ddq: FloatArray) -> FloatArray:
    """phi = 1 on every axis."""
    return np.ones_like(q)


OFFSET = Term(
    name="offset",
    unit="N",
    description="constant force offset per axis (amplifier or sensor offset, gravity "
    "on an inclined axis, a cable's pull)",
    column=_constant,
)

CATALOG = MappingProxyType({t.name: t for t in (OFFSET,)})
"""The known candidate terms by name (read-only)."""


def term(name: str) -> Term:
    """The catalog's term called `name`.

    Examples
    --------
    >>> term("offset").unit
    'N'
    >>> term("stiction")
    Traceback (most recent call last):
    ...
    ValueError: unknown term 'stiction'; the catalog has ['offset']
    """
    try:
        return CATALOG[name]
    except KeyError:
        msg = f"unknown term {name!r}; the catalog has {sorted(CATALOG)}"
        raise ValueError(msg) from None


__all__ = ["CATALOG", "OFFSET", "ColumnFunction", "Term", "revolute_unit", "term"]
