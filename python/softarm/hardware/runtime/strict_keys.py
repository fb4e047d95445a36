"""Unknown keys in a configuration are errors, never silently replaced by defaults.

A misspelt ``max_presure_pa`` under ``[safety]`` used to fall back to the default limit, so a run
meant to stay under 20 kPa commanded 30 kPa. Every section of a scenario or rig file is checked
against the keys it understands; the error names the section, the key and the closest match.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Mapping


class UnknownKeyError(ValueError):
    """A configuration section holds a key nobody reads."""


def check_keys(section: str, data: object, allowed: Iterable[str]) -> dict:
    """Return ``data`` as a dict after checking it is a table whose keys are all in ``allowed``.

    Parameters
    ----------
    section : name for messages, e.g. ``"[safety]"`` or ``"[[heater]] #2"``.
    data : the parsed section (a mapping); None counts as empty.
    allowed : the keys the section understands.

    Raises
    ------
    UnknownKeyError naming the first unknown key (sorted) and the closest allowed one.
    """
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise UnknownKeyError(f"{section} must be a table of keys, got {type(data).__name__}")
    known = sorted(set(allowed))
    extra = sorted(k for k in data if k not in known)
    if extra:
        key = extra[0]
        close = difflib.get_close_matches(str(key), known, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        more = f" (and {len(extra) - 1} more: {extra[1:]})" if len(extra) > 1 else ""
        raise UnknownKeyError(f"unknown key {key!r} in {section}{hint}{more}; allowed keys: "
                              f"{', '.join(known)}")
    return dict(data)
