"""
Shared pieces of the command-line tools: parameter options, conversion to ``Params``, output.

Every CLI of the package parses the model parameters with :func:`params_parent` and
:func:`params_from_args`, prints with :func:`emit`, and reports user mistakes as one line
``error: ...`` with exit code 2 (:class:`CliParser` turns argparse's own errors into
:class:`UsageError` so that the caller decides how to print them).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Mapping, Sequence
from types import MappingProxyType
from typing import Any, NoReturn

from bistable_sim.core.params import Params, describe_range

# Command-line option -> Params field.
PARAM_OPTIONS: Mapping[str, str] = MappingProxyType({
    "--zeta": "zeta",
    "--alpha": "alpha",
    "--n": "n",
    "--V": "V",
    "--mu-s": "mu_s",
    "--mu-k": "mu_k",
    "--d": "d",
})

_HELP: Mapping[str, str] = MappingProxyType({
    "zeta": "damping ratio c/(m*omega)",
    "alpha": "spring pre-compression ratio a0/h (> 1)",
    "n": "dimensionless normal load N/(k*h)",
    "V": "dimensionless belt speed v_b/(omega*h)",
    "mu_s": "static friction coefficient",
    "mu_k": "kinetic friction coefficient (<= mu_s)",
    "d": "Stribeck decay rate of the friction coefficient",
})

EXIT_USAGE = 2


class UsageError(Exception):
    """A user mistake on the command line; the message is printed as ``error: <message>``."""


class CliParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` that raises :class:`UsageError` instead of printing usage and exiting."""

    def error(self, message: str) -> NoReturn:
        """Raise :class:`UsageError` with argparse's message."""
        raise UsageError(message)


def finite_float(text: str) -> float:
    """Parse a float option that must be finite (argparse ``type``)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid number: {quoted(text)}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {quoted(text)}")
    return value


def number_text(value: float | int) -> str:
    """Return a number for a message: as is when short, else with 3 significant digits (never 300 digits)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**15:
        digits = len(str(abs(value)))
        return f"{'-' if value < 0 else ''}{str(abs(value))[0]}.{str(abs(value))[1:3]}e+{digits - 1}"
    if isinstance(value, float):
        return f"{value:.6g}" if math.isfinite(value) else str(value)
    return str(value)


def quoted(text: str, limit: int = 40) -> str:
    """Return ``repr(text)``, cut to ``limit`` characters with the full length named (for messages)."""
    if len(text) <= limit:
        return repr(text)
    return f"{text[:limit]!r}... ({len(text)} characters)"


def real(text: str) -> float:
    """Parse a float option, NaN and inf included (argparse ``type``); a bad value is quoted short."""
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid float value: {quoted(text)}") from None


def integer(text: str) -> int:
    """Parse an integer option (argparse ``type``); a bad value is quoted short in the message."""
    try:
        return int(text)
    except ValueError:
        digits = text.strip().lstrip("+-")
        if digits.isdigit():  # beyond Python's int-from-text limit (4300 digits)
            raise argparse.ArgumentTypeError(f"out of range: a number with {len(digits)} digits") from None
        raise argparse.ArgumentTypeError(f"invalid int value: {quoted(text)}") from None


def params_parent() -> argparse.ArgumentParser:
    """
    Return a parent parser with the model parameter options and ``--json``.

    Options default to ``None`` so that :func:`params_from_args` falls back to the ``Params``
    defaults. Values are parsed as floats (NaN and inf included) and validated by ``Params``.
    """
    parent = CliParser(add_help=False)
    group = parent.add_argument_group("model parameters (dimensionless; defaults are the paper's)")
    defaults = Params()
    for option, name in PARAM_OPTIONS.items():
        group.add_argument(
            option,
            dest=name,
            type=real,
            default=None,
            metavar="X",
            help=f"{_HELP[name]}, in {describe_range(name)} (default {getattr(defaults, name):g})",
        )
    parent.add_argument("--json", action="store_true", help="print machine-readable JSON")
    return parent


def params_from_args(args: argparse.Namespace) -> Params:
    """Build validated ``Params`` from parsed options (``ValueError`` names a bad value)."""
    given = {
        name: getattr(args, name) for name in PARAM_OPTIONS.values() if getattr(args, name, None) is not None
    }
    return Params(**given)


def emit(data: dict[str, Any], text: str, as_json: bool) -> None:
    """Print ``data`` as JSON (``as_json``) or the human-readable ``text`` on stdout."""
    if as_json:
        print(json.dumps(data, indent=2, allow_nan=False))
    else:
        print(text.rstrip("\n"))


def report_error(message: str) -> int:
    """Print ``error: <message>`` (one line) on stderr and return the usage exit code."""
    print(f"error: {' '.join(str(message).split())}", file=sys.stderr)
    return EXIT_USAGE


def parse_or_exit_code(parser: argparse.ArgumentParser, argv: Sequence[str] | None) -> argparse.Namespace | int:
    """
    Parse ``argv`` with ``parser`` (a :class:`CliParser`).

    Returns the namespace, or the exit code to return at once: 2 after ``error: ...`` for bad
    options, argparse's own code (0) after ``--help``.
    """
    try:
        return parser.parse_args(argv)
    except UsageError as err:
        return report_error(str(err))
    except SystemExit as exit_:
        return exit_.code if isinstance(exit_.code, int) else 0
