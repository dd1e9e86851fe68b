"""TOML input shared by the commands: reading a file and taking a table, with errors
that name the file, the table and the key."""

from __future__ import annotations

import os
import tomllib
from collections.abc import Mapping
from pathlib import Path


def load_toml(path: str | os.PathLike[str], *, what: str = "file") -> dict[str, object]:
    """Parse a TOML file; `what` names it in errors ("machine-config file", ...)."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        msg = f"{path}: no such {what}"
        raise ValueError(msg) from None
    except IsADirectoryError:
        msg = f"{path}: is a folder, expected a TOML {what}"
        raise ValueError(msg) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        msg = f"{path}: not valid TOML: {exc}"
        raise ValueError(msg) from None


def table(data: Mapping[str, object], key: str, where: str) -> dict[str, object]:
    """A copy of table `key` of `data` ({} if absent); refuses a non-table value.

    Examples
    --------
    >>> table({"plant": {"preset": "xy_table"}}, "plant", "f.toml")
    {'preset': 'xy_table'}
    >>> table({"plant": 3}, "plant", "f.toml")
    Traceback (most recent call last):
    ...
    ValueError: f.toml: [plant] must be a table
    """
    value = data.get(key, {})
    if not isinstance(value, dict):
        msg = f"{where}: [{key}] must be a table"
        raise ValueError(msg)
    return dict(value)
