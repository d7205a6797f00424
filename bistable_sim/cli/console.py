"""
The console scripts' entry points: each tool's ``main`` run with guarded standard output.

Every script of ``setup.py`` starts here, so that the same rules hold for all of them:

- stdout closed (``>&-``), full (``>/dev/full``) or a pipe whose reader went away: the first
  failed write ends the tool with one line ``error: cannot write to stdout: ...`` on stderr
  and exit code 1 (a broken pipe, as ``| head`` gives, ends quietly with 1), never a
  traceback; fd 1 is then pointed at ``/dev/null`` so that nothing later (Python's final
  flush, a C library) fails again. With fd 1 closed from the start, ``/dev/null`` takes it
  so that no file opened later becomes fd 1.
- the ROS command-line errors rclpy raises before a node exists (``--ros-args --bogus``,
  ``--params-file`` naming a missing or bad file) are one line ``error: ...``, exit code 2.

The tools' ``main(argv) -> int`` functions stay importable and testable on their own.
"""

from __future__ import annotations

import errno
import faulthandler
import importlib
import os
import re
import sys
from collections.abc import Callable
from typing import Any, TextIO

EXIT_OUTPUT = 1
EXIT_USAGE = 2

# rclpy's exceptions for bad ROS arguments, matched by name (only ``ros/`` imports rclpy).
_ROS_ARGUMENT_ERRORS = ("UnknownROSArgsError", "RCLInvalidROSArgsError", "InvalidParameterValueException",
                        "ParameterException", "RCLError")


class OutputError(Exception):
    """Standard output cannot be written (closed, full, broken pipe); ``quiet`` for a broken pipe."""

    def __init__(self, message: str, *, quiet: bool = False) -> None:
        super().__init__(message)
        self.quiet = quiet


class _GuardedStream:
    """Wrap ``sys.stdout`` so that a failed write or flush raises :class:`OutputError`."""

    def __init__(self, stream: TextIO | None) -> None:
        self._stream = stream

    def _fail(self, err: OSError | None) -> OutputError:
        if err is None:
            return OutputError("cannot write to stdout: it is closed")
        quiet = isinstance(err, BrokenPipeError) or err.errno == errno.EPIPE
        return OutputError(f"cannot write to stdout: {err.strerror or err}", quiet=quiet)

    def write(self, text: str) -> int:
        if self._stream is None:
            raise self._fail(None)
        try:
            return self._stream.write(text)
        except OSError as err:
            raise self._fail(err) from err

    def flush(self) -> None:
        if self._stream is None:
            return
        try:
            self._stream.flush()
        except OSError as err:
            raise self._fail(err) from err

    def isatty(self) -> bool:
        return self._stream is not None and self._stream.isatty()

    def fileno(self) -> int:
        if self._stream is None:
            raise OSError(errno.EBADF, "stdout is closed")
        return self._stream.fileno()

    def __getattr__(self, name: str) -> Any:
        if self._stream is None:
            raise AttributeError(name)
        return getattr(self._stream, name)


def _fd_open(fd: int) -> bool:
    try:
        os.fstat(fd)
    except OSError:
        return False
    return True


def _silence_stdout() -> None:
    """Point fd 1 at /dev/null and drop what Python still buffers for it."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    if devnull != 1:
        os.close(devnull)
    sys.stdout = open(os.devnull, "w")  # lives until the interpreter exits


def _ros_message(err: BaseException) -> str:
    """Return rclpy's argument error as one line, without its C source locations."""
    if type(err).__name__ == "UnknownROSArgsError":
        unknown = re.findall(r"'([^']*)'", str(err)) or [str(err)]
        return "unknown ROS arguments: " + " ".join(unknown)
    text = re.sub(r",? at /\S+:\d+", "", " ".join(str(err).split()))
    return text or type(err).__name__


def run(main: Callable[..., int | None], argv: list[str] | None = None) -> int:
    """Run ``main`` (``main()`` or ``main(argv)``) with guarded stdout; return its exit code."""
    if not _fd_open(1):
        devnull = os.open(os.devnull, os.O_WRONLY)
        if devnull != 1:
            os.dup2(devnull, 1)
            os.close(devnull)
        sys.stdout = _GuardedStream(None)  # type: ignore[assignment]
    else:
        sys.stdout = _GuardedStream(sys.stdout)  # type: ignore[assignment]
    try:
        code = main() if argv is None else main(argv)
        sys.stdout.flush()
    except OutputError as err:
        _silence_stdout()
        if not err.quiet:
            print(f"error: {err}", file=sys.stderr)
        return EXIT_OUTPUT
    except Exception as err:
        if type(err).__name__ in _ROS_ARGUMENT_ERRORS and type(err).__module__.startswith("rclpy"):
            print(f"error: {_ros_message(err)}", file=sys.stderr)
            return EXIT_USAGE
        raise
    return int(code or 0)


def _entry(target: str) -> Callable[[], None]:
    module, name = target.split(":")

    def entry() -> None:
        # A fatal signal (a crash in a native library, e.g. a DDS teardown) prints the Python
        # stack of every thread to stderr, so that such a rare failure says where it happened.
        faulthandler.enable()
        sys.exit(run(getattr(importlib.import_module(module), name)))

    entry.__name__ = entry.__qualname__ = module.rsplit(".", 1)[-1]
    entry.__doc__ = f"Console script: ``{target}`` with guarded stdout."
    return entry


sim_node = _entry("bistable_sim.ros.sim_node:main")
send_command = _entry("bistable_sim.ros.send_command:main")
bistable_model = _entry("bistable_sim.cli.model:main")
analyze_bag = _entry("bistable_sim.cli.analyze_bag:main")
recover_bag = _entry("bistable_sim.cli.recover_bag:main")
reproduce_paper = _entry("bistable_sim.cli.reproduce_paper:main")
run_scenario = _entry("bistable_sim.cli.run_scenario:main")
bistable_atlas = _entry("bistable_sim.cli.atlas:main")
