"""
The numerical core, the bag layer and the analysis import with rclpy made unimportable.

Each check runs in a fresh interpreter (this venv's, so numpy and scipy are there) in which
``sys.modules['rclpy'] = None`` turns any ``import rclpy`` into an ``ImportError``. Every
submodule of a subpackage is imported, so a module added later is covered too.
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

# Only the subpackages that exist in the tree are checked: bag and analysis are being written.
# core always exists, so this list is never empty.
ISOLATED = [
    name
    for name in ("bistable_sim.core", "bistable_sim.sim", "bistable_sim.bag", "bistable_sim.analysis",
                 "bistable_sim.paper", "bistable_sim.atlas")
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


CLOCK_MODULES = {"time", "datetime", "timeit", "sched"}
CLOCK_CALLS = {"perf_counter", "perf_counter_ns", "monotonic", "monotonic_ns", "time_ns", "process_time", "now", "utcnow"}


def core_sources() -> list[Path]:
    """Return the sources of ``core`` and ``sim`` (a run is cut on simulated time only, never the wall clock)."""
    return sorted(path for package in ("bistable_sim.core", "bistable_sim.sim")
                  for path in Path(importlib.util.find_spec(package).origin).parent.glob("*.py"))


@pytest.mark.parametrize("path", core_sources(), ids=lambda p: f"{p.parent.name}/{p.name}")
def test_core_never_reads_a_clock(path: Path) -> None:
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            assert not {a.name.split(".")[0] for a in node.names} & CLOCK_MODULES, (path.name, node.lineno)
        elif isinstance(node, ast.ImportFrom):
            assert (node.module or "").split(".")[0] not in CLOCK_MODULES, (path.name, node.lineno)
        elif isinstance(node, ast.Attribute):
            assert node.attr not in CLOCK_CALLS, (path.name, node.lineno, node.attr)


# The modules of issues 3 and 4 outside the integrator (hybrid and rk are reviewed separately).
STATELESS = [
    "bistable_sim.core.params",
    "bistable_sim.core.model",
    "bistable_sim.core.equilibria",
    "bistable_sim.core.bifurcation",
    "bistable_sim.core.stick",
    "bistable_sim.core.orbits",
    "bistable_sim.core.basins",
]


@pytest.mark.parametrize("name", STATELESS)
def test_no_module_level_mutable_state(name: str) -> None:
    module = importlib.import_module(name)
    mutable = (dict, list, set, bytearray, np.ndarray)
    found = [k for k, v in vars(module).items() if not k.startswith("__") and isinstance(v, mutable)]
    assert found == [], f"{name} holds mutable module-level objects: {found}"
