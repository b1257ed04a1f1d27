"""Reading a recording's blueprint and entities back (the GUI cannot be looked at in tests)."""

from __future__ import annotations

from pathlib import Path

from rerun.chunk import RrdReader

WANTED = ("ViewBlueprint:display_name", "ViewContents:query", "PlotLegend:visible")


def blueprint_views(path: Path) -> dict[str, list[str]]:
    """The time-series views of a .rrd's blueprint: display name -> entity paths it plots (its
    ``+ /path`` content queries); a view whose legend is not set visible is left out."""
    reader = RrdReader(path)
    (store,) = reader.blueprints()
    names: dict[str, str] = {}
    contents: dict[str, list[str]] = {}
    legends: dict[str, bool] = {}
    for chunk in reader.stream(store=store).to_chunks():
        batch = chunk.to_record_batch()
        view = chunk.entity_path.split("/")[2] if chunk.entity_path.startswith("/view/") else None
        if view is None:
            continue
        for column in batch.schema.names:
            if column not in WANTED:
                continue
            values = batch.column(column).to_pylist()[-1]
            if column == "ViewBlueprint:display_name":
                names[view] = values[0]
            elif column == "ViewContents:query":
                contents[view] = [q.removeprefix("+ ") for q in values]
            elif column == "PlotLegend:visible":
                legends[view] = bool(values[0])
    return {names[v]: paths for v, paths in contents.items() if legends.get(v) and v in names}


def scalar_entities(path: Path, scalars_only: bool = False) -> set[str]:
    """Entity paths of a .rrd's recording (with ``scalars_only``: those with scalar series)."""
    reader = RrdReader(path)
    (store,) = reader.recordings()
    found = set()
    for chunk in reader.stream(store=store).to_chunks():
        if scalars_only and (
            chunk.is_static or "Scalars:scalars" not in chunk.to_record_batch().schema.names
        ):
            continue
        found.add(chunk.entity_path)
    return found
