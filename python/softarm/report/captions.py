"""Figure and table captions of the dissertation, by number ("2.3" -> "(a) H_inf norm ...").

The captions are the dissertation's own lines ``Figure N.M: ...`` / ``Table N.M: ...``,
extracted from the text in ``shared/seeds`` by :func:`extract` and packaged as
``softarm/data/dissertation_captions.json`` (the package does not ship the dissertation).
Regenerate with ``python -m softarm.report.captions PATH_TO_DISSERTATION.txt``; a test checks
the packaged copy against the text.
"""

from __future__ import annotations

import functools
import json
import re
import sys
from importlib import resources

_CAPTION = re.compile(r"^(Figure|Table) (\d+\.\d+): (.+)$")


def extract(text: str) -> dict[str, dict[str, str]]:
    """``{"figures": {"2.2": caption}, "tables": {"2.1": caption}}`` from the dissertation text
    (the first caption line of each number wins; running text that starts with "Figure 2.6
    shows" has no colon after the number and is not a caption)."""
    out: dict[str, dict[str, str]] = {"figures": {}, "tables": {}}
    for line in text.splitlines():
        m = _CAPTION.match(line.strip())
        if m:
            kind = "figures" if m.group(1) == "Figure" else "tables"
            out[kind].setdefault(m.group(2), m.group(3).strip())
    return out


@functools.lru_cache(maxsize=1)
def captions() -> dict[str, dict[str, str]]:
    """The packaged captions."""
    with resources.files("softarm").joinpath("data/dissertation_captions.json").open() as fh:
        return json.load(fh)


def figure_caption(number: str) -> str | None:
    return captions()["figures"].get(number)


def table_caption(number: str) -> str | None:
    return captions()["tables"].get(number)


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python -m softarm.report.captions DISSERTATION.txt", file=sys.stderr)
        return 2
    with open(argv[0], encoding="utf-8") as fh:
        data = extract(fh.read())
    path = resources.files("softarm").joinpath("data/dissertation_captions.json")
    with open(str(path), "w", encoding="utf-8") as fh:
        json.dump(data, fh, indent=1, ensure_ascii=False)
        fh.write("\n")
    print(f"{len(data['figures'])} figure and {len(data['tables'])} table captions -> {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
