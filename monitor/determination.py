"""Determination (seed section 2.2): which part and which likely causes a change points to.

A documented, extendable table maps a parameter and the direction of its change to
the physical part and a list of likely causes. The parameter is the base name
(``coulomb``, ``sqrt``, ``viscous``, ``periodic`` for the periodic amplitude,
``inertia``); the change is ``up`` or ``down``. An ``asymmetric`` entry per parameter
lists the direction-dependent causes added when only one direction of travel changed
(``coulomb_pos`` alarmed but ``coulomb_neg`` did not).

A user extends the table with a JSON or TOML file of the same shape::

    [coulomb.up]
    part = "linear guide"
    causes = ["damaged carriage", "chips under the wiper"]

Entries in the file replace the default entry with the same (parameter, change); new
entries are added (:func:`load_cause_table`, :meth:`CauseTable.extended`).
"""

from __future__ import annotations

import json
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType

CHANGES: tuple[str, ...] = ("up", "down", "asymmetric")

_DEFAULT: dict[str, dict[str, dict[str, object]]] = {
    "coulomb": {
        "up": {
            "part": "bearing or guide (dry friction)",
            "causes": [
                "damaged bearing or guide (rolling elements, raceway)",
                "dragging brake",
                "lost lubrication: dry instead of viscous friction",
                "misaligned or over-preloaded guide",
                "contamination (chips, dirt) in the guide or seals",
            ],
        },
        "down": {
            "part": "bearing preload or seals",
            "causes": [
                "lost preload (loose bearing, guide or belt tensioner)",
                "worn or missing seal or wiper",
                "brake that no longer closes fully released after repair",
                "lighter normal load (payload removed)",
            ],
        },
        "asymmetric": {
            "part": "direction-dependent contact",
            "causes": [
                "a load or preload acting on one side",
                "a brake or wiper dragging in one direction of travel",
                "backlash in the transmission",
                "gravity on an inclined axis",
            ],
        },
    },
    "sqrt": {
        "up": {
            "part": "lubrication regime (mixed lubrication)",
            "causes": [
                "lubricant film breaking down at low speed",
                "worn guide or screw surface",
                "contaminated lubricant",
            ],
        },
        "down": {
            "part": "lubrication regime (mixed lubrication)",
            "causes": ["fresh or thinner lubricant", "run-in of the contact surfaces"],
        },
        "asymmetric": {
            "part": "direction-dependent contact",
            "causes": ["uneven lubricant distribution along one direction of travel"],
        },
    },
    "viscous": {
        "up": {
            "part": "lubricant",
            "causes": [
                "degraded or aged lubricant",
                "cold lubricant (low temperature)",
                "contaminated lubricant",
                "overfilled grease or wrong lubricant grade",
            ],
        },
        "down": {
            "part": "lubricant",
            "causes": [
                "warm lubricant (high temperature)",
                "lubricant loss or leak",
                "lubricant thinned by coolant",
            ],
        },
        "asymmetric": {
            "part": "direction-dependent damping",
            "causes": ["a seal or bellows dragging in one direction of travel"],
        },
    },
    "periodic": {
        "up": {
            "part": "rotating transmission element (bearing, screw, pulley)",
            "causes": [
                "bearing race or ball defect",
                "misalignment of screw, shaft or coupling",
                "spindle or pulley eccentricity",
                "damaged belt tooth or gear",
                "uneven lubricant distribution",
            ],
        },
        "down": {
            "part": "rotating transmission element (bearing, screw, pulley)",
            "causes": ["defect run in, repaired or relubricated", "changed spatial frequency"],
        },
        "asymmetric": {
            "part": "direction-dependent periodic disturbance",
            "causes": ["backlash-type phenomena in the transmission (seed section 3.2)"],
        },
    },
    "inertia": {
        "up": {
            "part": "payload or moving mass",
            "causes": [
                "payload change (heavier tool or workpiece)",
                "added mass (loose part, accumulated material)",
                "coupling to another body (collision, jammed cable chain)",
            ],
        },
        "down": {
            "part": "payload or moving mass",
            "causes": ["payload lost or lighter", "a part fell off"],
        },
        "asymmetric": {
            "part": "direction-dependent load",
            "causes": ["a load acting in one direction only (spring, counterweight)"],
        },
    },
}


@dataclass(frozen=True, slots=True, kw_only=True)
class Determination:
    """The physical part and likely causes of a change.

    Examples
    --------
    >>> d = Determination(part="lubricant", causes=("cold lubricant",))
    >>> d.to_dict()
    {'part': 'lubricant', 'causes': ['cold lubricant']}
    """

    part: str
    causes: tuple[str, ...]

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict."""
        return {"part": self.part, "causes": list(self.causes)}


@dataclass(frozen=True, slots=True, eq=False)
class CauseTable:
    """Read-only table (parameter, change) -> :class:`Determination`.

    Examples
    --------
    >>> table = CauseTable.default()
    >>> table.lookup("coulomb", "up").part
    'bearing or guide (dry friction)'
    >>> mine = table.extended({"coulomb": {"up": {"part": "linear guide",
    ...                                           "causes": ["damaged carriage"]}}})
    >>> mine.lookup("coulomb", "up").causes, table.lookup("viscous", "up").part
    (('damaged carriage',), 'lubricant')
    """

    entries: Mapping[tuple[str, str], Determination]

    def __post_init__(self) -> None:
        object.__setattr__(self, "entries", MappingProxyType(dict(self.entries)))

    @classmethod
    def default(cls) -> CauseTable:
        """The documented default table of this module."""
        return cls.from_dict(_DEFAULT)

    def __reduce__(self) -> tuple[object, tuple[object, ...]]:
        # Pickle through the JSON form: the read-only mappings (MappingProxyType) held by
        # this class cannot be pickled, and worker processes need to receive it.
        return (type(self).from_dict, (self.to_dict(),))

    @classmethod
    def from_dict(cls, d: Mapping[str, Mapping[str, Mapping[str, object]]]) -> CauseTable:
        """Table from {parameter: {change: {"part": str, "causes": [str, ...]}}}."""
        return cls({}).extended(d)

    def extended(self, d: Mapping[str, Mapping[str, Mapping[str, object]]]) -> CauseTable:
        """A new table with the entries of `d` replacing or adding to these."""
        entries = dict(self.entries)
        if not isinstance(d, Mapping):
            msg = f"cause table must be a mapping of parameters, got {type(d).__name__}"
            raise TypeError(msg)
        for parameter, by_change in d.items():
            if not isinstance(by_change, Mapping):
                msg = f"cause table entry {parameter!r} must map changes {CHANGES}"
                raise ValueError(msg)
            for change, entry in by_change.items():
                if change not in CHANGES:
                    msg = f"cause table change must be one of {CHANGES}, got {change!r}"
                    raise ValueError(msg)
                if not isinstance(entry, Mapping) or "part" not in entry:
                    msg = f"cause table entry {parameter}.{change} must have a 'part'"
                    raise ValueError(msg)
                causes = entry.get("causes", [])
                if isinstance(causes, str) or not all(isinstance(c, str) for c in causes):
                    msg = f"cause table entry {parameter}.{change}.causes must be a list of str"
                    raise ValueError(msg)
                entries[(str(parameter), change)] = Determination(
                    part=str(entry["part"]), causes=tuple(causes)
                )
        return CauseTable(entries)

    def lookup(self, parameter: str, change: str) -> Determination | None:
        """Entry for a base parameter name and a change, or None."""
        return self.entries.get((parameter, change))

    def to_dict(self) -> dict[str, dict[str, dict[str, object]]]:
        """JSON-ready nested dict, the format :meth:`from_dict` reads."""
        out: dict[str, dict[str, dict[str, object]]] = {}
        for (parameter, change), det in self.entries.items():
            out.setdefault(parameter, {})[change] = det.to_dict()
        return out


def load_cause_table(path: str | Path, *, base: CauseTable | None = None) -> CauseTable:
    """Read a JSON (``.json``) or TOML (other suffixes) cause table over `base`.

    Parameters
    ----------
    path : str or Path
        File in the format of the module docstring.
    base : CauseTable, optional
        Table to extend; default :meth:`CauseTable.default`.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "causes.toml"
    >>> _ = p.write_text('[viscous.up]\\npart = "gearbox oil"\\ncauses = ["oil too cold"]\\n')
    >>> load_cause_table(p).lookup("viscous", "up")
    Determination(part='gearbox oil', causes=('oil too cold',))
    """
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    try:
        data = json.loads(text) if path.suffix.lower() == ".json" else tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        msg = f"cause table {path} does not parse: {exc}"
        raise ValueError(msg) from exc
    return (CauseTable.default() if base is None else base).extended(data)


def determine(
    table: CauseTable, parameter: str, change: str, *, asymmetric: bool = False
) -> Determination:
    """Part and causes for a change of `parameter` (``coulomb_pos`` reads ``coulomb``).

    Parameters
    ----------
    table : CauseTable
    parameter : str
        Alarm parameter, with or without ``_pos`` / ``_neg``.
    change : str
        ``"up"`` or ``"down"``.
    asymmetric : bool
        Only one direction of travel changed: add the ``asymmetric`` causes.

    Examples
    --------
    >>> d = determine(CauseTable.default(), "coulomb_pos", "up", asymmetric=True)
    >>> d.part, d.causes[-1]
    ('bearing or guide (dry friction), direction dependent', 'gravity on an inclined axis')
    """
    if change not in ("up", "down"):
        msg = f"change must be 'up' or 'down', got {change!r}"
        raise ValueError(msg)
    base = parameter
    for suffix in ("_pos", "_neg"):
        if base.endswith(suffix):
            base = base[: -len(suffix)]
    entry = table.lookup(base, change)
    if entry is None:
        entry = Determination(part=f"{base} (no entry in the cause table)", causes=())
    if not asymmetric:
        return entry
    extra = table.lookup(base, "asymmetric")
    causes = entry.causes + (extra.causes if extra is not None else ())
    return Determination(part=f"{entry.part}, direction dependent", causes=causes)
