"""
The numerical core, the bag layer and the analysis import with rclpy made unimportable.

Each check runs in a fresh interpreter (this venv's, so numpy and scipy are there) in which
``sys.modules['rclpy'] = None`` turns any ``import rclpy`` into an ``ImportError``. Every
submodule of a subpackage is imported, so a module added later is covered too.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys

import pytest

# Only the subpackages that exist in the tree are checked: bag and analysis are being written.
# core always exists, so this list is never empty.
ISOLATED = [
    name
    for name in ("bistable_sim.core", "bistable_sim.bag", "bistable_sim.analysis")
    if name == "bistable_sim.core" or importlib.util.find_spec(name) is not None
]

IMPORT_ALL = """
import importlib, pkgutil, sys
sys.modules["rclpy"] = None
package = importlib.import_module({package!r})
names = [package.__name__]
for info in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
    importlib.import_module(info.name)
    names.append(info.name)
leaked = sorted(m for m in sys.modules if m.split(".")[0] in ("rclpy", "rosidl_parser", "bistable_sim_msgs")
                and sys.modules[m] is not None)
print(" ".join(names))
print("leaked:", " ".join(leaked))
"""


def run_python(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )


@pytest.mark.parametrize("package", ISOLATED)
def test_imports_without_rclpy(package: str) -> None:
    result = run_python(IMPORT_ALL.format(package=package))
    assert result.returncode == 0, f"importing {package} without rclpy failed:\n{result.stderr}"
    names_line, leaked_line = result.stdout.strip().splitlines()[-2:]
    assert package in names_line.split()
    assert leaked_line == "leaked:", f"{package} pulled in ROS modules: {leaked_line}"


def test_core_imports_its_submodules() -> None:
    result = run_python(IMPORT_ALL.format(package="bistable_sim.core"))
    assert result.returncode == 0, result.stderr
    names = result.stdout.strip().splitlines()[-2].split()
    # The existing core modules are found, so the walk above really covers the package.
    assert {"bistable_sim.core.model", "bistable_sim.core.params"} <= set(names)


def test_blocking_rclpy_really_blocks_it() -> None:
    result = run_python("import sys; sys.modules['rclpy'] = None; import rclpy")
    assert result.returncode != 0
    assert "ImportError" in result.stderr or "ModuleNotFoundError" in result.stderr
