"""Where numba keeps the compiled kernels: one directory per version of the compiled sources.

numba caches each ``@njit(cache=True)`` function and, when it loads one, checks only the timestamp of
that function's own source file. A kernel that calls a function of another module keeps the callee's
machine code as it was compiled into the caller: the rollout's frame loop (rollout.py) calls the
controllers (control.py), which call the path queries (geometry.py). Numba's fix for this (PR #8396,
dependency stamps) was never merged. Measured with numba 0.68.1 on a copy of the package: after an
edit of ``closest_on_path`` in geometry.py, ``closest_on_path`` returned the new numbers but
``lateral_update`` and ``ego_rollout`` still returned the old ones from their caches; a fresh cache
directory gave the new ones. A checkout that pulls a change of geometry.py would drive the old code
without a word.

So every process points numba at a cache directory named after a hash of the sources of all the
compiled modules (:data:`COMPILED_MODULES`): an edit of any of them compiles every kernel afresh into
a new directory (~11 s for the kernels of one route here), and a checkout that goes back to an
earlier version finds that version's directory again. :func:`use_versioned_cache` runs when
``rogctl.core`` is imported, before any compiled module is (numba reads the directory when it
decorates a function). The directories live in ``rogctl/core/__pycache__/numba/``, or under the
user's ``NUMBA_CACHE_DIR`` when one is set; the :data:`KEEP` most recently used are kept.

Compiled code reads globals only from these modules (numba freezes them into the machine code), so
their sources are all that the compiled code depends on besides numba itself, which invalidates its
caches on a version change of its own.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
import time
from contextlib import contextmanager
from pathlib import Path

CORE_DIR = Path(__file__).resolve().parent

#: The modules under rogctl/core that define ``@njit(cache=True)`` functions (tests/test_compile_cache.py
#: checks that the list is complete).
COMPILED_MODULES = ("control.py", "geometry.py", "idm.py", "kinematics.py", "rollout.py", "ttc.py")

PREFIX = "rogctl-"  # a cache directory is PREFIX + the sources' key
KEEP = 4  # cache directories kept: the current one and the most recently used others
PRUNE_AFTER_S = 3600.0  # never prune a directory used in the last hour (a run of that version may be on)


def sources_key(core_dir: Path = CORE_DIR, modules: tuple[str, ...] = COMPILED_MODULES) -> str:
    """16 hex digits of the sha256 of the compiled modules' names and contents."""
    digest = hashlib.sha256()
    for name in modules:
        digest.update(name.encode() + b"\0" + (core_dir / name).read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def cache_base(environ=os.environ, core_dir: Path = CORE_DIR) -> Path:
    """The directory that holds the versioned cache directories: the user's ``NUMBA_CACHE_DIR`` (the
    one a parent rogctl process pointed into a versioned directory counts as its parent), else
    ``rogctl/core/__pycache__/numba``."""
    user = environ.get("NUMBA_CACHE_DIR")
    if user:
        path = Path(user)
        return path.parent if path.name.startswith(PREFIX) else path
    return core_dir / "__pycache__" / "numba"


def prune(base: Path, current: Path, keep: int = KEEP, older_than_s: float = PRUNE_AFTER_S, now: float | None = None) -> list[Path]:
    """Remove the versioned cache directories under ``base`` beyond the ``keep`` most recently used
    (``current`` counts as one), except those used in the last ``older_than_s`` seconds. Best effort:
    errors are ignored. Returns what it removed."""
    now = time.time() if now is None else now
    try:
        others = [p for p in base.iterdir() if p.name.startswith(PREFIX) and p.is_dir() and p != current]
        others.sort(key=lambda p: p.stat().st_mtime, reverse=True)
    except OSError:
        return []
    removed = []
    for path in others[max(keep - 1, 0) :]:
        try:
            if now - path.stat().st_mtime > older_than_s:
                shutil.rmtree(path, ignore_errors=True)
                removed.append(path)
        except OSError:
            pass
    return removed


def use_versioned_cache(environ=os.environ, core_dir: Path = CORE_DIR) -> Path | None:
    """Point numba's cache at ``base/rogctl-<key>`` (:func:`cache_base`, :func:`sources_key`), mark it
    used, prune old ones. Sets ``NUMBA_CACHE_DIR`` (child processes inherit it) and, where numba is
    already imported, its config. Returns the directory; None (numba's defaults stay) when it cannot
    be created."""
    directory = cache_base(environ, core_dir) / (PREFIX + sources_key(core_dir))
    try:
        directory.mkdir(parents=True, exist_ok=True)
        os.utime(directory)  # "most recently used", for prune
    except OSError:
        return None
    environ["NUMBA_CACHE_DIR"] = str(directory)
    config = sys.modules.get("numba.core.config")
    if config is not None:  # numba read the environment when it was imported
        config.CACHE_DIR = str(directory)
    prune(directory.parent, directory)
    return directory


@contextmanager
def compilations():
    """Yields a list that, once the block is over, holds the names of the functions numba compiled in it
    — compiled, not loaded from its cache: the first process after a checkout or an edit of a compiled
    module compiles every kernel it meets (~11 s for one route's), and a benchmark that timed that
    timed the compiler (``benchmarks/expert_overhead.py`` runs again when this is not empty)."""
    from numba.core import event

    names: list[str] = []
    with event.install_recorder("numba:compile") as recorder:
        yield names
    names.extend(sorted({ev.data["dispatcher"].py_func.__qualname__ for _, ev in recorder.buffer if ev.is_start}))
