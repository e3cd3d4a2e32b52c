"""numba's compiled kernels are cached per version of the compiled sources (rogctl/core/compile_cache.py):
an edit of a callee in another module is never run as its old machine code."""

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

from rogctl.core import compile_cache
from rogctl.core.compile_cache import COMPILED_MODULES, PREFIX, cache_base, prune, sources_key

PACKAGE = Path(compile_cache.__file__).resolve().parents[1]  # rogctl/


def test_the_compiled_modules_are_all_listed():
    cached = re.compile(r"^\s*@(?:numba\.)?(?:njit|jit|vectorize|guvectorize)\([^)]*cache\s*=\s*True", re.MULTILINE)
    found = {str(p.relative_to(PACKAGE / "core")) for p in PACKAGE.rglob("*.py") if cached.search(p.read_text())}
    assert found == set(COMPILED_MODULES)  # a compiled module outside rogctl/core would not be relative to it either


def test_the_key_changes_with_every_compiled_module_and_only_with_them(tmp_path):
    for name in (*COMPILED_MODULES, "warmup.py"):
        shutil.copy(PACKAGE / "core" / name, tmp_path / name)
    key = sources_key(tmp_path)
    assert key == sources_key(tmp_path) and re.fullmatch(r"[0-9a-f]{16}", key)
    for name in COMPILED_MODULES:
        original = (tmp_path / name).read_bytes()
        (tmp_path / name).write_bytes(original + b"\n# an edit\n")
        assert sources_key(tmp_path) != key, name
        (tmp_path / name).write_bytes(original)
    (tmp_path / "warmup.py").write_text("# not compiled\n")
    assert sources_key(tmp_path) == key


def test_the_cache_base_is_the_users_numba_cache_dir_or_the_packages(tmp_path):
    assert cache_base({}, tmp_path) == tmp_path / "__pycache__" / "numba"
    assert cache_base({"NUMBA_CACHE_DIR": "/u/cache"}, tmp_path) == Path("/u/cache")
    # a child of a rogctl process inherits the versioned directory: it counts as its parent
    assert cache_base({"NUMBA_CACHE_DIR": f"/u/cache/{PREFIX}0123456789abcdef"}, tmp_path) == Path("/u/cache")


def test_prune_keeps_the_most_recently_used_and_any_used_within_the_hour(tmp_path):
    now = time.time()
    ages = {"a": 9000, "b": 8000, "c": 7000, "d": 6000, "e": 100}  # seconds since last use
    for name, age in ages.items():
        (tmp_path / (PREFIX + name)).mkdir()
        os.utime(tmp_path / (PREFIX + name), (now - age, now - age))
    (tmp_path / "not-ours").mkdir()
    os.utime(tmp_path / "not-ours", (now - 9000, now - 9000))
    current = tmp_path / (PREFIX + "new")
    current.mkdir()
    removed = prune(tmp_path, current, keep=3, older_than_s=3600.0, now=now)
    # current + the 2 most recent others (e, d) stay; of the rest, c, b and a are over an hour old
    assert sorted(p.name for p in removed) == [PREFIX + "a", PREFIX + "b", PREFIX + "c"]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([PREFIX + "d", PREFIX + "e", PREFIX + "new", "not-ours"])
    assert prune(tmp_path / "missing", current) == []


PROBE = """
import numpy as np
from rogctl.core.control import LateralParams, lateral_update
from rogctl.core.geometry import arc_length
path = np.stack([np.linspace(0.0, 50.0, 501), np.zeros(501)], -1)
steer = lateral_update(path, arc_length(path), 10.0, 1.0, 0.0, 10.0, 0.5, 90, np.zeros(6), 0.0, 0, LateralParams().values())[0]
print(repr(steer))
"""


def _probe(package_root: Path, **env) -> str:
    environ = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    environ.update(PYTHONPATH=str(package_root), **env)
    proc = subprocess.run([sys.executable, "-c", PROBE], cwd=package_root, env=environ, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout.strip()


def test_an_edit_of_a_callee_in_another_module_is_compiled_not_loaded_stale(tmp_path):
    """lateral_update (control.py) calls closest_on_path (geometry.py): with numba's own caching, a
    cached lateral_update kept the old closest_on_path after geometry.py changed."""
    root = tmp_path / "copy"
    shutil.copytree(PACKAGE, root / "rogctl", ignore=shutil.ignore_patterns("__pycache__"))
    geometry = root / "rogctl" / "core" / "geometry.py"
    original = geometry.read_text()
    before = _probe(root)
    assert _probe(root) == before  # cached, same numbers
    line = "    return cum[j] + t * (cum[j + 1] - cum[j]), j\n"
    assert original.count(line) == 1
    geometry.write_text(original.replace(line, "    return cum[j] + t * (cum[j + 1] - cum[j]) - 1.0, j  # the projection 1 m back\n"))
    after = _probe(root)
    assert after != before
    assert after == _probe(root, NUMBA_CACHE_DIR=str(tmp_path / "fresh"))  # what a fresh compile gives
    geometry.write_text(original)
    assert _probe(root) == before  # back to the first version: its directory again
    versions = sorted(p.name for p in (root / "rogctl" / "core" / "__pycache__" / "numba").iterdir())
    assert len(versions) == 2 and all(v.startswith(PREFIX) for v in versions)


def test_compilations_names_what_numba_compiles_in_the_block_and_not_what_it_has():
    from numba import njit

    from rogctl.core.compile_cache import compilations

    @njit  # not cached: compiled on its first call in this process
    def twice(x):
        return 2 * x

    with compilations() as compiled:
        assert twice(2) == 4
    assert compiled == ["test_compilations_names_what_numba_compiles_in_the_block_and_not_what_it_has.<locals>.twice"]
    with compilations() as again:
        assert twice(3) == 6  # the int signature is compiled now
    assert again == []
    with compilations() as other:
        assert twice(1.5) == 3.0  # a new signature compiles again
    assert len(other) == 1
