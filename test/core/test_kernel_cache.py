"""
Where the compiled kernel is cached: beside the source, in ``NUMBA_CACHE_DIR``, or nowhere.

Each case runs in a fresh interpreter on a small function compiled with ``kernel_field.jit``
(the decorator every kernel function uses), so no test waits for the whole kernel to compile.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

MODULE = '''
from bistable_sim.core.kernel_field import jit

@jit
def twice(x):
    return 2.0 * x
'''

RUN = '''
import sys
sys.path.insert(0, {folder!r})
{prelude}
import tiny
assert tiny.twice(1.5) == 3.0
print(type(tiny.twice._cache).__name__)
'''


def run(folder: Path, env_extra: dict[str, str], prelude: str = "") -> str:
    env = {k: v for k, v in __import__("os").environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(env_extra)
    result = subprocess.run(
        [sys.executable, "-c", RUN.format(folder=str(folder), prelude=prelude)],
        capture_output=True, text=True, timeout=300, env=env, check=False,
    )
    assert result.returncode == 0, result.stderr
    return result.stdout.strip()


def test_numba_cache_dir_receives_the_compiled_code(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    (src / "tiny.py").write_text(MODULE)
    cache = tmp_path / "cache"
    assert run(src, {"NUMBA_CACHE_DIR": str(cache)}) == "FunctionCache"
    files = sorted(p.suffix for p in cache.rglob("*") if p.is_file())
    assert ".nbi" in files and ".nbc" in files, files
    assert not (src / "__pycache__").exists() or not list((src / "__pycache__").glob("*.nbi"))
    assert run(src, {"NUMBA_CACHE_DIR": str(cache)}) == "FunctionCache"  # loaded from there


def test_read_only_install_caches_in_the_user_cache_directory(tmp_path):
    """The tree beside the source unusable (read-only site-packages): numba's user-wide directory."""
    src = tmp_path / "src"
    src.mkdir()
    (src / "tiny.py").write_text(MODULE)
    env = {"NUMBA_CACHE_LOCATOR_CLASSES": "UserWideCacheLocator", "XDG_CACHE_HOME": str(tmp_path / "xdg")}
    assert run(src, env) == "FunctionCache"
    assert list((tmp_path / "xdg").rglob("*.nbi"))
    assert not (src / "__pycache__").exists() or not list((src / "__pycache__").glob("*.nbi"))


def test_no_writable_cache_location_falls_back_to_compiling_in_memory(tmp_path):
    """No usable cache location at all: the function is compiled in memory and still runs."""
    src = tmp_path / "src"
    src.mkdir()
    (src / "tiny.py").write_text(MODULE)
    assert run(src, {"NUMBA_CACHE_LOCATOR_CLASSES": "ZipCacheLocator"}) == "NullCache"
    assert not list(tmp_path.rglob("*.nbi"))
