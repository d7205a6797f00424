"""
The repository builds with colcon (from PyPI) as a ROS 2 workspace: ``ros2 run`` would find the node.

A copy of the working tree is the workspace's ``src``; ``bistable_sim_msgs`` gets its own
``--base-paths`` entry because colcon does not look for packages inside a package's folder.
The checks run in a subprocess with the install's environment (``install/local_setup.sh``),
the way ``ros2 run bistable_sim sim_node`` resolves the executable: through
``ament_index_python.get_package_prefix`` and ``<prefix>/lib/bistable_sim/<executable>``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
VENV_BIN = Path(sys.executable).parent

# Build products, caches and environments of the working tree are not sources.
NOT_SOURCES = shutil.ignore_patterns(
    ".git", ".venv", "build", "install", "log", "paper_out", "demo_out", "bags",
    "__pycache__", "*.egg-info", ".pytest_cache", ".ruff_cache", "*.pyc",
)  # fmt: skip

BUILD_TIMEOUT_S = 600
RUN_TIMEOUT_S = 120


def build_env() -> dict[str, str]:
    """Return this test's environment with the venv's bin first on PATH, so colcon and CMake use its python."""
    env = os.environ.copy()
    env["PATH"] = os.pathsep.join([str(VENV_BIN), env.get("PATH", "")])
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    return env


def install_env(install: Path, base: dict[str, str]) -> dict[str, str]:
    """Return ``base`` as ``install/local_setup.sh`` leaves it."""
    result = subprocess.run(
        ["sh", "-c", '. "$1/local_setup.sh" && env -0', "sh", str(install)],
        env=base, capture_output=True, timeout=RUN_TIMEOUT_S, check=True,
    )  # fmt: skip
    pairs = (item.split(b"=", 1) for item in result.stdout.split(b"\0") if b"=" in item)
    return {key.decode(): value.decode() for key, value in pairs}


def run_in(env: dict[str, str], args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(args, env=env, cwd=cwd, capture_output=True, text=True, timeout=RUN_TIMEOUT_S, check=False)


@pytest.fixture(scope="module")
def workspace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    ws = tmp_path_factory.mktemp("colcon_ws")
    src = ws / "src" / "bistable_sim"
    shutil.copytree(REPO, src, ignore=NOT_SOURCES, symlinks=True)
    env = build_env()
    result = subprocess.run(
        [
            str(VENV_BIN / "colcon"), "--log-base", str(ws / "log"), "build",
            "--base-paths", str(src), str(src / "msg_schemas"),
            "--build-base", str(ws / "build"), "--install-base", str(ws / "install"),
            "--event-handlers", "console_direct-", "console_stderr-",
        ],
        cwd=ws, env=env, capture_output=True, text=True, timeout=BUILD_TIMEOUT_S, check=False,
    )  # fmt: skip
    assert result.returncode == 0, f"colcon build failed:\n{result.stdout[-6000:]}\n{result.stderr[-6000:]}"
    assert "2 packages finished" in result.stdout, result.stdout[-3000:]
    return ws


@pytest.mark.slow
def test_colcon_install_provides_the_executables(workspace: Path) -> None:
    install = workspace / "install"
    env = install_env(install, build_env())
    probe = run_in(
        env,
        [
            str(VENV_BIN / "python"), "-c",
            "from ament_index_python import get_package_prefix\n"
            "import bistable_sim, bistable_sim_msgs.msg\n"
            "print(get_package_prefix('bistable_sim'))\n"
            "print(get_package_prefix('bistable_sim_msgs'))\n"
            "print(bistable_sim.__file__)\n"
            "print(bistable_sim_msgs.msg.__file__)\n"
            "print(bistable_sim_msgs.msg.SliderState.PHASE_STICK)\n",
        ],
        workspace,
    )  # fmt: skip
    assert probe.returncode == 0, probe.stderr
    prefix, msgs_prefix, package_file, msgs_file, phase_stick = probe.stdout.split("\n")[:5]
    # The install's packages, not the venv's editable copy or pip-built messages, are found.
    assert Path(prefix) == install / "bistable_sim"
    assert Path(msgs_prefix) == install / "bistable_sim_msgs"
    assert Path(package_file).is_relative_to(install / "bistable_sim")
    assert Path(msgs_file).is_relative_to(install / "bistable_sim_msgs")
    assert phase_stick == "1"

    lib = Path(prefix) / "lib" / "bistable_sim"
    for executable in ("sim_node", "bistable_model"):
        path = lib / executable
        assert path.is_file(), f"{path} missing; lib/bistable_sim has {sorted(p.name for p in lib.iterdir())}"
        assert os.access(path, os.X_OK), f"{path} is not executable"

    for executable in ("sim_node", "bistable_model"):
        result = run_in(env, [str(lib / executable), "--help"], workspace)
        assert result.returncode == 0, f"{executable} --help failed:\n{result.stdout}\n{result.stderr}"
        assert "usage" in result.stdout.lower(), result.stdout
