"""Helpers every rsfix command shares: one-line errors on stderr and exit codes."""
from __future__ import annotations

import functools
from enum import Enum
from typing import Any, Callable, NoReturn, TypeVar

import typer

EXIT_FAILURE = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


class Precision(str, Enum):
    """Numeric precision of a model run (auto: the fastest that keeps quality on the device)."""

    auto = "auto"
    fp32 = "fp32"
    bf16 = "bf16"
    fp16 = "fp16"


class Motion(str, Enum):
    """Camera motion presets of the simulator (``rsfix.data.synth.MOTIONS``; kept as a copy here
    so that the CLI starts without importing the simulator, and tested to match)."""

    smooth = "smooth"
    vibration = "vibration"
    mixed = "mixed"
    rotation = "rotation"


class UserError(Exception):
    """An error caused by the user's input; shown as one line, exit code 1 (or ``code``)."""

    def __init__(self, message: str, code: int = EXIT_FAILURE) -> None:
        super().__init__(message)
        self.code = code


def fail(message: str, code: int = EXIT_FAILURE) -> NoReturn:
    """Print ``rsfix: error: <message>`` on stderr and exit with ``code``."""
    typer.echo(f"rsfix: error: {message}", err=True)
    raise typer.Exit(code)


F = TypeVar("F", bound=Callable[..., Any])


def cli_errors(func: F) -> F:
    """Decorate a command: UserError -> one stderr line + its exit code; Ctrl-C -> exit 130.

    Applied per command (not only in the console-script wrapper) so that typer's test
    runner and ``python -m rsfix`` behave exactly like the installed ``rsfix``.
    """

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except UserError as e:
            fail(str(e), e.code)
        except KeyboardInterrupt:
            fail("interrupted", EXIT_INTERRUPTED)

    return wrapper  # type: ignore[return-value]
