"""Reading a blueprint (or a recording) back from an ``.rrd``/``.rbl`` file, as tables of rows.

Shared by the tests that read back what ikservo wrote.
"""

from __future__ import annotations

import uuid
from pathlib import Path
from typing import Any

from rerun.chunk import RrdReader

Rows = dict[str, dict[str, Any]]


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
            todo += ["/" + c for c in rows[node]["ContainerBlueprint:contents"].as_py()]
    return found
