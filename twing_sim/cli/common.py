"""What every ``twing-sim`` command shares: exit codes, ``CliError``, the stderr log line and
the argument types."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable

__all__ = ["EXIT_INTERNAL", "EXIT_OK", "EXIT_USAGE", "CliError", "finite_float",
           "float_list", "int_at_least", "log_line"]

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_USAGE = 2

class CliError(Exception):
    """Bad input found by a command: printed as one line on stderr, exit code 2."""


def log_line(message: str) -> None:
    """One progress/log line on stderr (stdout is for results), ``twing-sim: ...``."""
    print(f"twing-sim: {message}", file=sys.stderr, flush=True)


# --------------------------------------------------------------------------- argument types
def float_list(text: str) -> tuple[float, ...]:
    """A number or a comma-separated list of finite numbers (``6.096`` or ``0,5,10``)."""
    items = [t.strip() for t in str(text).split(",")]
    try:
        values = tuple(float(t) for t in items)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a number or comma-separated numbers, got {text!r}") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected finite numbers, got {text!r}")
    return values


def finite_float(text: str) -> float:
    """One finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def int_at_least(low: int) -> Callable[[str], int]:
    """An integer type that must be >= ``low``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be >= {low}, got {value}")
        return value

    parse.__name__ = f"integer >= {low}"
    return parse
