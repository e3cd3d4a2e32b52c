"""Keep glibc from handing numpy's mid-sized temporaries back to the kernel frame after frame.

A replanning step's candidate paths and actor forecasts are 50–300 KB arrays, made and freed every
frame. glibc serves a block above its mmap threshold (128 KB at first, then the largest block freed so
far) with a fresh mmap, and trims the heap top once twice that is free, so those arrays keep coming
back as new, zero-filled pages: 0.4–0.6 ms per RoG replanning step when this was measured, before the
rollout was compiled (``benchmarks/rollout.py``). Fixed
thresholds — blocks up to 4 MB from the heap, up to 64 MB of free heap kept — keep them in the process.
Large arrays (datasets, models) still come from their own mmaps and go back on free.

:func:`tune_malloc` is called once per process: by the CLI, in every fan-out worker (and by the
in-process runner) before its first route, and by the benchmarks. Where the C library has no
``mallopt`` (not glibc) it does nothing.
"""

from __future__ import annotations

import ctypes

_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc's mallopt parameters (malloc.h)
MMAP_THRESHOLD_BYTES = 4 << 20
TRIM_THRESHOLD_BYTES = 64 << 20

_tuned: bool | None = None  # None: not tried in this process yet


def tune_malloc() -> bool:
    """Set glibc's mmap and trim thresholds for this process (once). True where they are set."""
    global _tuned
    if _tuned is None:
        mallopt = getattr(ctypes.CDLL(None), "mallopt", None)
        _tuned = bool(
            mallopt is not None
            and mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES) == 1
            and mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES) == 1
        )
    return _tuned
