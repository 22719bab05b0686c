"""The worker-thread half of the editor's explicit Write (Qt-free): evaluate the chosen Save nodes
with writing on and the write policy, then restore the editor's no-write engine setting.
`ui/write_action.py` is the menu/button/question half; `ui/evaluator.py` calls `run_write`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from nodeibl.errors import NodeiblError


@dataclass
class WriteResult:
    """What one explicit Write did: files written, per-node errors, or a graph-level error."""

    nodes: tuple[str, ...]
    written: dict[str, str] = field(default_factory=dict)  # node id -> file written
    errors: dict[str, str] = field(default_factory=dict)  # node id -> one-line error
    reports: dict[str, Any] = field(default_factory=dict)
    error: str | None = None


def run_write(engine: Any, job: Any, token: Any, progress: Any) -> WriteResult:
    """In the evaluator's worker thread: evaluate `job.write` with writing on and the write policy
    (the graph's folder + `job.allow_write`), then put the editor's no-write setting back."""
    result = WriteResult(tuple(job.write))
    saved = engine.write_outputs, engine.allow_write
    engine.write_outputs, engine.allow_write = True, list(job.allow_write)
    try:
        ev = engine.evaluate(job.graph, list(job.write), cancel=token, progress=progress)
    except NodeiblError as exc:
        result.error = str(exc)
        return result
    finally:
        engine.write_outputs, engine.allow_write = saved
    for nid in job.write:
        rep = ev.reports.get(nid)
        if rep is None:
            continue
        result.reports[nid] = rep
        if rep.error:
            result.errors[nid] = rep.error
        elif "written" in rep.stats:
            result.written[nid] = rep.stats["written"]
        else:
            result.errors[nid] = f"node '{nid}': {rep.status}, nothing written"
    return result
