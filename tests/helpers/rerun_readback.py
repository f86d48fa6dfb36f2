"""Reading a Rerun ``.rrd`` back in tests, with Rerun's own reader."""

from __future__ import annotations

import re


def rrd_rows(path) -> dict[str, int]:
    """Rows on the timelines per entity of an ``.rrd`` (``{"/observation.image": 50, ...}``; entities can span
    several chunks). Static rows (a series' line style) are not counted."""
    from rerun.experimental import RrdReader

    rows: dict[str, int] = {}
    for line in str(RrdReader(str(path)).store().summary()).splitlines():
        m = re.match(r"^(\S+) rows=(\d+)", line.strip())
        if m and "static=True" not in line:
            rows[m.group(1)] = rows.get(m.group(1), 0) + int(m.group(2))
    return rows
