"""Helpers every rsfix command shares: one-line errors on stderr and exit codes."""

from __future__ import annotations

import functools
import os
import signal
import sys
import threading
from enum import Enum
from fractions import Fraction
from typing import Any, Callable, NoReturn, TypeVar

import typer

EXIT_FAILURE = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130
EXIT_PIPE_CLOSED = 141  # 128 + SIGPIPE: what a shell reports for a filter whose reader went away
EXIT_TERMINATED = 143  # 128 + SIGTERM


class Precision(str, Enum):
    """Numeric precision of a model run (auto: the fastest that keeps quality on the device)."""

    auto = "auto"
    fp32 = "fp32"
    bf16 = "bf16"
    fp16 = "fp16"


class MotionPreset(str, Enum):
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


class Terminated(BaseException):
    """SIGTERM arrived: unwinds like Ctrl-C, so every writer aborts and removes its temporary files."""


def _raise_terminated(signum: int, frame: Any) -> None:
    raise Terminated()


def quiet_closed_stdout() -> None:
    """After a BrokenPipeError on stdout: point stdout at /dev/null so that the interpreter's
    final flush does not fail again (the Python docs' SIGPIPE note)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass  # stdout is no real file (a test runner's buffer): nothing will flush it


def cli_errors(func: F) -> F:
    """Decorate a command: UserError -> one stderr line + its exit code; Ctrl-C -> exit 130;
    SIGTERM -> exit 143; a closed stdout (``| head``) -> exit 141 without a word.

    Applied per command (not only in the console-script wrapper) so that typer's test
    runner and ``python -m rsfix`` behave exactly like the installed ``rsfix``.
    """

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        main = threading.current_thread() is threading.main_thread()
        previous = signal.signal(signal.SIGTERM, _raise_terminated) if main else None
        try:
            return func(*args, **kwargs)
        except UserError as e:
            fail(str(e), e.code)
        except KeyboardInterrupt:
            fail("interrupted", EXIT_INTERRUPTED)
        except Terminated:
            fail("terminated", EXIT_TERMINATED)
        except BrokenPipeError:
            quiet_closed_stdout()
            raise typer.Exit(EXIT_PIPE_CLOSED) from None
        finally:
            if previous is not None:
                signal.signal(signal.SIGTERM, previous)

    return wrapper  # type: ignore[return-value]


def parse_fps(text: str | None) -> Fraction | None:
    """``--fps``: None, or a positive number / fraction like 30000/1001 (UserError otherwise)."""
    if text is None:
        return None
    try:
        rate = Fraction(text)
    except (ValueError, ZeroDivisionError):
        rate = Fraction(0)
    if rate <= 0:
        raise UserError(f"--fps must be a number or a fraction like 30000/1001, got {text!r}", EXIT_USAGE)
    return rate
