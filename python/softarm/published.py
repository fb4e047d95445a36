"""The dissertation's published numbers, read from ``seed_values.json``.

The package ships a copy of ``shared/reference/seed_values.json`` (a test checks that the copy is
identical), so reproduction reports put our numbers next to the published ones without retyping.
"""

from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources
from typing import Any


@lru_cache(maxsize=1)
def seed_values() -> dict[str, Any]:
    """Return the whole transcription of the dissertation's numbers as a nested dict."""
    text = resources.files("softarm").joinpath("data/seed_values.json").read_text()
    return json.loads(text)


def section(name: str) -> dict[str, Any]:
    """Return one top-level section, e.g. ``"cosserat_tracking_ch3_1"``.

    Raises KeyError naming the sections that exist.
    """
    values = seed_values()
    if name not in values:
        raise KeyError(f"no section {name!r} in seed_values.json; have {sorted(values)}")
    return values[name]
