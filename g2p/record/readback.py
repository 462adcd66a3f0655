"""Read a recording back into plain arrays with rerun-sdk's chunk reader (tests and checks).

`read_entities(path)` gathers every chunk of the file's recording per entity path: its static
components, and its temporal rows (timeline values and component values), ordered along the
first timeline. Durations come back in seconds.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import rerun.chunk as rrc

_ROW_ID = "rerun.controls.RowId"


@dataclass
class Entity:
    """static: component -> value list (one row); index: timeline -> (rows,); data: component -> rows."""

    static: dict[str, list] = field(default_factory=dict)
    index: dict[str, np.ndarray] = field(default_factory=dict)
    data: dict[str, list] = field(default_factory=dict)

    @property
    def rows(self) -> int:
        return len(next(iter(self.index.values()))) if self.index else 0

    def array(self, component: str) -> np.ndarray:
        """A temporal component whose rows each hold one value of fixed shape, as (rows, ...)."""
        return np.array([row[0] if isinstance(row, list) and len(row) == 1 else row for row in self.data[component]],
                        dtype=float)


def _timeline_values(col: pa.Array) -> np.ndarray:
    if pa.types.is_duration(col.type):
        unit = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}[col.type.unit]
        return col.cast(pa.int64()).to_numpy() * unit
    return col.to_numpy()


def read_entities(path: str | Path) -> dict[str, Entity]:
    """Every entity of the first recording store in `path` (blueprint stores are left out)."""
    out: dict[str, Entity] = {}
    parts: dict[str, list[tuple[dict, dict]]] = {}
    for chunk in rrc.RrdReader(str(path)).stream().to_chunks():
        batch = chunk.to_record_batch()
        ent = out.setdefault(chunk.entity_path, Entity())
        names = [n for n in batch.schema.names if n != _ROW_ID]
        timelines = set(chunk.timeline_names)
        comps = [n for n in names if n not in timelines]
        if chunk.is_static:
            for c in comps:
                ent.static[c] = batch.column(c).to_pylist()[-1]
            continue
        parts.setdefault(chunk.entity_path, []).append(
            ({t: _timeline_values(batch.column(t)) for t in chunk.timeline_names},
             {c: batch.column(c).to_pylist() for c in comps}))
    for path_, chunks in parts.items():
        ent = out[path_]
        timelines = sorted({t for idx, _ in chunks for t in idx})
        comps = sorted({c for _, d in chunks for c in d})
        index = {t: np.concatenate([idx[t] for idx, _ in chunks]) for t in timelines}
        data = {c: [v for idx, d in chunks for v in d.get(c, [None] * len(next(iter(idx.values()))))] for c in comps}
        order = np.argsort(index[timelines[0]], kind="stable")
        ent.index = {t: v[order] for t, v in index.items()}
        ent.data = {c: [v[i] for i in order] for c, v in data.items()}
    return out
