"""Ending a rogctl process without Python's teardown of the interpreter.

The teardown frees every imported module one object at a time: 0.3–1 s here once pandas (which
pyarrow imports), highway-env, numba and scipy are in. The ``rogctl`` command skips it after its exit
handlers have run (``rogctl.cli.run``), and so does the process pool's forkserver once its stage has
gone (``rogctl.core.warmup``), which would otherwise hold the stage's stdout and stderr that long.
"""

from __future__ import annotations

import os
import sys
from typing import NoReturn


def exit_now(code: int = 0) -> NoReturn:
    """Flush the standard streams and end this process with status ``code``, skipping the teardown
    (and any exit handler not run yet: the caller runs those it needs first)."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (rogctl … | head): nothing more to say
            pass
    os._exit(code)
