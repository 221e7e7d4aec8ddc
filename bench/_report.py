"""What a benchmark prints at the end: with ``--json`` one JSON object (for scripts and the
figures of bench/README.md), else its text report, rendered from the same object by a table of
line templates."""
from __future__ import annotations

import json


def report(out: dict, as_json: bool, text: tuple[tuple[str | None, str], ...]) -> int:
    """Print ``out`` as one JSON object, or each ``(needs, template)`` line of ``text`` as
    ``template.format(**out)``: always when ``needs`` is None, when ``out[needs]`` is not None,
    or, for ``needs = "-key"``, when ``out["key"]`` is None. Return 0 (the exit code)."""
    if as_json:
        print(json.dumps(out))
        return 0
    for needs, template in text:
        if needs is None or (out[needs[1:]] is None if needs[0] == "-" else
                             out[needs] is not None):
            print(template.format(**out))
    return 0
