"""Which coefficients the monitor watches, read from the estimator's parameter labels.

Parameter labels are ``<name>_<axis>`` (``coulomb_x``, ``periodic_sin_neg_j2``), with
the names of the estimator's merged model (seed sections 3.2-3.3): ``inertia``,
``coulomb``, ``sqrt``, ``viscous``, ``periodic_sin``, ``periodic_cos``, each with a
``_pos`` / ``_neg`` suffix when the model is direction dependent. Labels without an
axis (``link_coupling``) are mechanism parameters and are not monitored.

A monitored *channel* is one scalar per axis:

* a direct coefficient: ``coulomb``, ``viscous``, ``sqrt``, ``inertia`` (or their
  ``_pos`` / ``_neg`` variants), read from one label;
* the periodic amplitude ``periodic`` = sqrt(periodic_sin^2 + periodic_cos^2) (seed
  section 3.2), per direction ``periodic_pos`` / ``periodic_neg``, read from two labels.

Units follow the estimator: on a prismatic axis coulomb and periodic [N], viscous
[N s/m], sqrt [N (s/m)^0.5], inertia [kg]; on a revolute axis N m and rad for N and m.
The channel key is ``<parameter>_<axis>`` (``periodic_x``, ``coulomb_pos_y``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ._types import FloatArray

#: Parameters a user may ask the monitor to watch (``periodic`` is the amplitude).
MONITORABLE: tuple[str, ...] = ("coulomb", "viscous", "periodic", "sqrt", "inertia")
#: Watched by default (seed section 2.2: friction and the periodic disturbance).
DEFAULT_PARAMETERS: tuple[str, ...] = ("coulomb", "viscous", "periodic")

_DIRECT = ("inertia", "coulomb", "sqrt", "viscous")
_SUFFIXES = ("", "_pos", "_neg")
# Every per-axis name the estimator may emit; longest first so that
# "coulomb_pos_x" parses as (coulomb_pos, x) rather than (coulomb, pos_x).
_KNOWN_NAMES: tuple[str, ...] = tuple(
    sorted(
        {f"{n}{s}" for n in (*_DIRECT, "periodic_sin", "periodic_cos") for s in _SUFFIXES},
        key=len,
        reverse=True,
    )
)


@dataclass(frozen=True, slots=True, kw_only=True)
class Channel:
    """One monitored scalar: a coefficient, or the periodic amplitude, of one axis.

    Parameters
    ----------
    axis : str
        Axis name as in the labels (``"x"``, ``"j1"``).
    parameter : str
        ``coulomb``, ``viscous``, ``sqrt``, ``inertia`` or ``periodic`` (amplitude),
        with ``_pos`` / ``_neg`` when direction dependent.
    sources : tuple of int
        Index of the label (direct) or of the (sin, cos) labels (amplitude) in the
        estimate vector.

    Examples
    --------
    >>> c = Channel(axis="x", parameter="periodic", sources=(4, 5))
    >>> c.key, c.is_amplitude, c.base, c.side
    ('periodic_x', True, 'periodic', '')
    """

    axis: str
    parameter: str
    sources: tuple[int, ...]

    def __post_init__(self) -> None:
        if len(self.sources) not in (1, 2):
            msg = f"sources must hold 1 or 2 label indices, got {self.sources!r}"
            raise ValueError(msg)

    @property
    def key(self) -> str:
        """``<parameter>_<axis>``, the name of the channel in states and files."""
        return f"{self.parameter}_{self.axis}"

    @property
    def is_amplitude(self) -> bool:
        """True for the periodic amplitude sqrt(sin^2 + cos^2)."""
        return len(self.sources) == 2

    @property
    def base(self) -> str:
        """Parameter name without the direction suffix (``coulomb`` for ``coulomb_pos``)."""
        for suffix in ("_pos", "_neg"):
            if self.parameter.endswith(suffix):
                return self.parameter[: -len(suffix)]
        return self.parameter

    @property
    def side(self) -> str:
        """``"pos"``, ``"neg"`` or ``""`` (not direction dependent)."""
        return self.parameter[len(self.base) + 1 :] if self.parameter != self.base else ""


def split_label(label: str, axes: Sequence[str] | None = None) -> tuple[str, str] | None:
    """(name, axis) of a per-axis parameter label, None for a mechanism label.

    With `axes` given, the axis must be one of them (this settles axis names that
    look like suffixes, such as an axis called ``pos_x``); otherwise the longest known
    parameter name that prefixes the label wins.

    Examples
    --------
    >>> split_label("coulomb_pos_y"), split_label("periodic_sin_j1")
    (('coulomb_pos', 'y'), ('periodic_sin', 'j1'))
    >>> split_label("link_coupling") is None
    True
    >>> split_label("coulomb_pos_x", axes=["pos_x"])
    ('coulomb', 'pos_x')
    """
    for name in sorted(_KNOWN_NAMES, key=len) if axes is not None else _KNOWN_NAMES:
        prefix = name + "_"
        if label.startswith(prefix) and len(label) > len(prefix):
            axis = label[len(prefix) :]
            if axes is None or axis in axes:
                return name, axis
    return None


def monitored_channels(
    labels: Sequence[str],
    parameters: Sequence[str] = DEFAULT_PARAMETERS,
    *,
    axes: Sequence[str] | None = None,
) -> tuple[Channel, ...]:
    """The channels to watch for an estimate vector with these labels.

    Parameters
    ----------
    labels : sequence of str
        Labels of the estimate vector, in its order.
    parameters : sequence of str
        Subset of :data:`MONITORABLE`; default coulomb, viscous and periodic.
    axes : sequence of str, optional
        Axis names, to disambiguate labels (see :func:`split_label`).

    Returns
    -------
    tuple of Channel
        Ordered by axis (first appearance in `labels`), then by `parameters`, then
        ``_pos`` before ``_neg``.

    Raises
    ------
    ValueError
        On duplicated labels or an unknown parameter.

    Examples
    --------
    >>> labels = ["inertia_x", "coulomb_x", "sqrt_x", "viscous_x",
    ...           "periodic_sin_x", "periodic_cos_x", "link_coupling"]
    >>> [c.key for c in monitored_channels(labels)]
    ['coulomb_x', 'viscous_x', 'periodic_x']
    >>> labels = ["coulomb_pos_y", "coulomb_neg_y"]
    >>> [(c.key, c.sources) for c in monitored_channels(labels, ["coulomb"])]
    [('coulomb_pos_y', (0,)), ('coulomb_neg_y', (1,))]
    """
    labels = [str(label) for label in labels]
    if len(set(labels)) != len(labels):
        dup = sorted({label for label in labels if labels.count(label) > 1})
        msg = f"labels must be unique, got duplicates {dup}"
        raise ValueError(msg)
    unknown = [p for p in parameters if p not in MONITORABLE]
    if unknown:
        msg = f"parameters must be among {MONITORABLE}, got {unknown}"
        raise ValueError(msg)
    index: dict[tuple[str, str], int] = {}
    axis_order: list[str] = []
    for i, label in enumerate(labels):
        parsed = split_label(label, axes)
        if parsed is None:
            continue
        index[parsed] = i
        if parsed[1] not in axis_order:
            axis_order.append(parsed[1])
    channels: list[Channel] = []
    for axis in axis_order:
        for parameter in parameters:
            for suffix in _SUFFIXES:
                if parameter == "periodic":
                    s = index.get((f"periodic_sin{suffix}", axis))
                    c = index.get((f"periodic_cos{suffix}", axis))
                    if s is not None and c is not None:
                        channels.append(
                            Channel(axis=axis, parameter=f"periodic{suffix}", sources=(s, c))
                        )
                else:
                    i = index.get((f"{parameter}{suffix}", axis))
                    if i is not None:
                        channels.append(
                            Channel(axis=axis, parameter=f"{parameter}{suffix}", sources=(i,))
                        )
    return tuple(channels)


def channel_sources(channels: Sequence[Channel]) -> tuple[FloatArray, FloatArray]:
    """Index arrays (first, second) of shape (n_channels,) into the estimate vector.

    A direct channel repeats its one index, so that vectorized code can treat every
    channel as a pair.

    Examples
    --------
    >>> chans = (Channel(axis="x", parameter="coulomb", sources=(1,)),
    ...          Channel(axis="x", parameter="periodic", sources=(4, 5)))
    >>> channel_sources(chans)
    (array([1, 4]), array([1, 5]))
    """
    first = np.array([c.sources[0] for c in channels], dtype=np.intp)
    second = np.array([c.sources[-1] for c in channels], dtype=np.intp)
    return first, second


def channel_values(channels: Sequence[Channel], theta: FloatArray) -> FloatArray:
    """Channel values, shape (..., n_channels), from estimates theta (..., n_params).

    Examples
    --------
    >>> import numpy as np
    >>> chans = (Channel(axis="x", parameter="coulomb", sources=(0,)),
    ...          Channel(axis="x", parameter="periodic", sources=(1, 2)))
    >>> channel_values(chans, np.array([5.0, 3.0, 4.0]))
    array([5., 5.])
    """
    theta = np.asarray(theta, dtype=np.float64)
    first, second = channel_sources(channels)
    amplitude = np.array([c.is_amplitude for c in channels])
    a = theta[..., first]
    b = theta[..., second]
    return np.where(amplitude, np.sqrt(a * a + b * b), a)
