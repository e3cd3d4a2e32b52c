"""Fan-out of independent routes over workers (DESIGN §12): one function for collect, diagnose, evaluate.

A stage hands over a picklable top-level ``task(item) -> result`` and the items; results come back to
the parent, which alone writes shards (one writer, no races). A task that raises is recorded as a
failure for its item while the others go on; the caller decides what a failure means.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class TaskFailure:
    key: str
    error: str  # the exception's one-line summary
    detail: str  # the worker's traceback


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))


def _call(task: Callable, item: Any):
    try:
        return True, task(item)
    except Exception as exc:  # noqa: BLE001 — reported per item, never swallowed
        return False, (f"{type(exc).__name__}: {' '.join(str(exc).split())}", traceback.format_exc())


def run_tasks(
    task: Callable[[Any], Any],
    items: Iterable[Any],
    key: Callable[[Any], str],
    on_result: Callable[[str, Any], None],
    workers: int = 1,
) -> list[TaskFailure]:
    """Run ``task`` on every item; call ``on_result(key, result)`` in the parent as each finishes.

    ``workers == 1`` runs in-process (no pickling, easy debugging); more use a spawn-started process
    pool (fork is unsafe with torch's threads). At most ``workers`` tasks are in flight, so an
    interrupt loses at most that many unfinished routes. Returns the failures.
    """
    items = list(items)
    failures: list[TaskFailure] = []
    if workers <= 1 or len(items) <= 1:
        for item in items:
            ok, value = _call(task, item)
            if ok:
                on_result(key(item), value)
            else:
                failures.append(TaskFailure(key(item), *value))
        return failures
    ctx = mp.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        queue = list(items)
        running = {}
        while queue or running:
            while queue and len(running) < workers:
                item = queue.pop(0)
                running[pool.submit(_call, task, item)] = item
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in done:
                item = running.pop(fut)
                ok, value = fut.result()
                if ok:
                    on_result(key(item), value)
                else:
                    failures.append(TaskFailure(key(item), *value))
    return failures
