"""Run every speed benchmark in this folder (each exposes ``main() -> dict``) and write one JSON report.

Each benchmark runs in a fresh Python process, as it does alone (``python benchmarks/NAME.py``), so that
nothing an earlier one leaves in the process (torch's threads, a Ray connection, a grown heap) can
touch a later one's timing: run last in one shared process, ``world_step`` gave 4.27× where alone it
gave 7.03–7.73× on the same day.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).parent
#: The line a benchmark's process prints its result after (the benchmark's own output comes before).
RESULT_MARK = "@@rogctl-bench-result@@ "

_RUN_ONE = """
import importlib.util, json, sys
spec = importlib.util.spec_from_file_location(sys.argv[1], sys.argv[2])
module = importlib.util.module_from_spec(spec)
spec.loader.exec_module(module)
result = module.main()
print(sys.argv[3] + json.dumps(result), flush=True)
"""


def benchmark_scripts() -> list[Path]:
    """The benchmark scripts of this folder: every ``*.py`` but this one."""
    return [path for path in sorted(HERE.glob("*.py")) if path.name not in ("run_all.py", "__init__.py")]


def run_one(path: Path) -> dict:
    """``main()`` of one benchmark script in a fresh process; its own output passes through."""
    proc = subprocess.Popen([sys.executable, "-c", _RUN_ONE, path.stem, str(path), RESULT_MARK], stdout=subprocess.PIPE, text=True)
    result = None
    for line in proc.stdout:
        if line.startswith(RESULT_MARK):
            result = json.loads(line[len(RESULT_MARK):])
        else:
            print(line, end="", flush=True)
    if proc.wait() != 0 or result is None:
        raise SystemExit(f"benchmark {path.name} failed (exit code {proc.returncode})")
    return result


def main(out: str | None = None) -> dict:
    results = {}
    for path in benchmark_scripts():
        print(f"== {path.stem}", flush=True)
        results[path.stem] = run_one(path)
        print(json.dumps(results[path.stem], indent=2), flush=True)
    if out:
        Path(out).write_text(json.dumps(results, indent=2) + "\n")
    return results


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
