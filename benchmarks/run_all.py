"""Run every speed benchmark in this folder (each exposes ``main() -> dict``) and write one JSON report."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

HERE = Path(__file__).parent


def main(out: str | None = None) -> dict:
    results = {}
    for path in sorted(HERE.glob("*.py")):
        if path.name in ("run_all.py", "__init__.py"):
            continue
        spec = importlib.util.spec_from_file_location(path.stem, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        if hasattr(module, "main"):
            print(f"== {path.stem}", flush=True)
            results[path.stem] = module.main()
            print(json.dumps(results[path.stem], indent=2), flush=True)
    if out:
        Path(out).write_text(json.dumps(results, indent=2) + "\n")
    return results


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
