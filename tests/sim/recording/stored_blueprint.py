"""Reading a blueprint (or a recording) back from an ``.rrd``/``.rbl`` file, as tables of rows.

Shared by the layout tests (the files ikservo writes, the stream a live viewer gets) and the
browser test (the blueprint the web viewer holds once it has loaded a recording).
"""

from __future__ import annotations

import uuid
from pathlib import Path
from typing import Any

import pyarrow as pa
from rerun.chunk import RrdReader

Rows = dict[str, dict[str, Any]]
INFINITE = 3  # the type code of TimeRangeBoundary's Infinite variant (1 is CursorRelative)


def store_rows(path: Path, blueprint: bool) -> Rows:
    """Each entity's latest value of every component, of the file's blueprint or recording."""
    reader = RrdReader(path)
    store = reader.blueprints()[0] if blueprint else None
    rows: Rows = {}
    for chunk in reader.stream(store=store).to_chunks():
        batch = chunk.to_record_batch()
        mine = rows.setdefault(str(chunk.entity_path), {})
        for field, column in zip(batch.schema, batch.columns, strict=True):
            if (field.metadata or {}).get(b"rerun:kind") == b"data" and column.null_count < len(
                column
            ):
                mine[field.name] = column.drop_null()[-1]
    return rows


def views(rows: Rows) -> list[str]:
    """The views of the layout, walking the containers from the viewport's root."""
    (root,) = rows["/viewport"]["ViewportBlueprint:root_container"].as_py()
    todo, found = [f"/container/{uuid.UUID(bytes=bytes(root))}"], []
    while todo:
        node = todo.pop()
        if node.startswith("/view/"):
            found.append(node)
        else:
            contents = rows[node]["ContainerBlueprint:contents"].as_py()
            todo += ["/" + c.lstrip("/") for c in contents]  # the viewer writes "/container/…"
    return found


def kind(rows: Rows, view: str) -> str:
    """A view's class ("3D", "TimeSeries", "TextDocument")."""
    name: str = rows[view]["ViewBlueprint:class_identifier"].as_py()[0]
    return name


def title(rows: Rows, view: str) -> str:
    """A view's display name."""
    name: str = rows[view]["ViewBlueprint:display_name"].as_py()[0]
    return name


def opening_timeline(rows: Rows) -> str | None:
    """The timeline the time panel opens on (None: the viewer's choice)."""
    stored = rows.get("/time_panel", {}).get("TimePanelBlueprint:timeline")
    return None if stored is None else str(stored.as_py()[0])


def time_axis_bounds(rows: Rows, view: str) -> tuple[int, int] | None:
    """The type codes of a plot's stored time-axis range (start, end); None where none is stored."""
    stored = rows.get(f"{view}/TimeAxis", {}).get("TimeAxis:view_range")
    if stored is None:
        return None
    bounds = stored.values  # a struct array of one range
    assert len(bounds) == 1, bounds
    start, end = bounds.field("start"), bounds.field("end")
    assert isinstance(start, pa.UnionArray) and isinstance(end, pa.UnionArray)
    return start.type_codes[0].as_py(), end.type_codes[0].as_py()
