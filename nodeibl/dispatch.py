"""Run a dependency graph of tasks with up to `jobs` at a time: the engine's concurrent mode.

Why: a chain over a big probe has branches that only need the loaded image (MedianCut next to
CrossToCube -> Diffuse/Specular); numpy and OpenImageIO release the GIL, so two such nodes on two
cores overlap. Rules, all decided on the calling thread:

- only tasks marked `threadsafe` go to worker threads; every other task (GL nodes above all: a
  moderngl context belongs to the thread that made it, see nodeibl.gl) runs on the calling thread,
  one at a time, in priority order, while workers carry on;
- at most `jobs` tasks run at once (the calling thread's task counts);
- memory: a task starts next to running ones only if the sum of their planned peaks (each node's
  `peak_bytes` estimate, taken when its inputs exist) stays within `memory_limit`; otherwise it waits
  until the others are done, i.e. it runs alone (the serial fallback);
- the next task is always the first ready one in the given order, so which tasks overlap depends on
  timing but every task's inputs, and so every result, are the same as in a serial run;
- `finish` (store outputs, release inputs) runs on the calling thread only, so callers need no locks;
- a cancel, Ctrl-C or an unexpected exception sets the token, waits for the running tasks (they stop
  at their next cancellation point) and re-raises: nothing half-done is returned.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from typing import Any

from .context import CancelToken


@dataclass
class Task:
    """One node to run: its id, the ids of the tasks it waits for, and where it may run."""

    id: str
    deps: set[str] = field(default_factory=set)
    threadsafe: bool = False


def dispatch(tasks: list[Task], compute: Callable[[str], Any], finish: Callable[[str, Any], None],
             peak: Callable[[str], int], jobs: int, memory_limit: int, cancel: CancelToken) -> None:
    """Run every task (`compute(id)` -> result, then `finish(id, result)` on this thread).

    `tasks` is in priority order (a topological order); deps outside `tasks` count as done.
    `peak(id)` is called once, on this thread, when the task's deps are finished. Raises what a
    `compute` raised (Cancelled included) after the running tasks have stopped.

    Nothing is done on this thread while it only waits: making the GL context there while HDRLoad
    decoded (to take it off the critical path) slowed the decode from ~0.9 s to 1.6-2.1 s at 8K and
    the whole run by ~1 s (3 of 3 interleaved runs), far more than the 0.09 s it would save."""
    ids = {t.id for t in tasks}
    pending = list(tasks)
    done: set[str] = set()
    running: dict[Future, tuple[str, int]] = {}
    peaks: dict[str, int] = {}
    jobs = max(1, int(jobs))
    pool = ThreadPoolExecutor(jobs, thread_name_prefix="nodeibl-node") if jobs > 1 else None

    def ready(t: Task) -> bool:
        return all(d in done or d not in ids for d in t.deps)

    def planned(tid: str) -> int:
        if tid not in peaks:
            peaks[tid] = max(0, int(peak(tid)))
        return peaks[tid]

    def fits(tid: str) -> bool:
        busy = sum(p for _, p in running.values())
        return not running or busy + planned(tid) <= memory_limit

    def harvest(futures: set[Future]) -> None:
        for fut in futures:
            tid, _ = running.pop(fut)
            finish(tid, fut.result())  # re-raises a worker's exception here
            done.add(tid)

    try:
        while pending or running:
            cancel.check()
            harvest({f for f in running if f.done()})
            started = False
            for t in [t for t in pending if ready(t)]:
                if len(running) + 1 > jobs or not fits(t.id):
                    break  # priority order: a later task never jumps the queue
                pending.remove(t)
                if t.threadsafe and pool is not None:
                    running[pool.submit(compute, t.id)] = (t.id, planned(t.id))
                    started = True
                    continue
                finish(t.id, compute(t.id))  # on this thread, while the workers go on
                done.add(t.id)
                started = True
                break  # re-scan: finishing may have made others ready
            if not started and running:
                harvest(wait(set(running), return_when=FIRST_COMPLETED)[0])
            elif not started and pending:  # nothing runs and nothing is ready: a dependency cycle
                raise RuntimeError(f"tasks {[t.id for t in pending]} wait for each other")
    except BaseException:
        cancel.cancel()  # the running tasks stop at their next cancellation point
        if running:
            wait(set(running))
        raise
    finally:
        if pool is not None:
            pool.shutdown(wait=True)
