"""Camera trigger log: FLIGHT/events/triggers.csv with columns camera,file,gps_time_s.

Public API
----------
Trigger(camera: str "thermal"|"rgb", file: str (name inside thermal/ or rgb/), gps_time_s: float, line: int)
read_triggers(path) -> list[Trigger]   in file order

InputError (naming the file and line) for: missing file, missing columns, an unknown camera, a
non-numeric time, an empty file name, or the same (camera, file) triggered twice. Whether the named
file exists is checked later by build_frame_table (a missing one is a per-frame skip).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

from levee_inspect.errors import InputError

TRIGGER_COLUMNS = ("camera", "file", "gps_time_s")
CAMERAS = ("thermal", "rgb")


@dataclass(frozen=True)
class Trigger:
    camera: str
    file: str
    gps_time_s: float
    line: int


def read_triggers(path: str | Path) -> list[Trigger]:
    """Parse and validate the trigger log (see module docstring)."""
    path = Path(path)
    if not path.is_file():
        raise InputError("trigger log not found", path=path, hint="expected FLIGHT/events/triggers.csv")
    out: list[Trigger] = []
    seen: dict[tuple[str, str], int] = {}
    with open(path, newline="", encoding="utf-8-sig") as fh:
        reader = csv.DictReader(fh)
        header = [h.strip() for h in (reader.fieldnames or [])]
        reader.fieldnames = header
        missing = [c for c in TRIGGER_COLUMNS if c not in header]
        if missing:
            raise InputError(
                f"trigger log lacks column(s) {', '.join(missing)}",
                path=path,
                hint="header: camera,file,gps_time_s",
            )
        for row in reader:
            if not any((v or "").strip() for v in row.values()):
                continue
            ln = reader.line_num
            cam = (row["camera"] or "").strip().lower()
            name = (row["file"] or "").strip()
            if cam not in CAMERAS:
                raise InputError(
                    f"line {ln}: camera must be thermal or rgb, got {row['camera']!r}", path=path
                )
            if not name:
                raise InputError(f"line {ln}: empty file name", path=path)
            try:
                t = float(row["gps_time_s"])
            except (TypeError, ValueError) as exc:
                raise InputError(
                    f"line {ln}: gps_time_s {row['gps_time_s']!r} is not a number", path=path
                ) from exc
            if not math.isfinite(t):
                raise InputError(f"line {ln}: gps_time_s is not finite", path=path)
            key = (cam, name)
            if key in seen:
                raise InputError(
                    f"line {ln}: {cam} file {name} already triggered on line {seen[key]}", path=path
                )
            seen[key] = ln
            out.append(Trigger(cam, name, t, ln))
    return out
