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
from typer.core import TyperCommand, TyperGroup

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


def _plain_metavar(param: Any) -> None:
    """Give a parameter the plain placeholder help should show: nothing on a flag, ``N`` /
    ``NUMBER`` / ``PATH`` / ``TEXT`` or its choices on an option, its name in capitals on an argument."""
    if getattr(param, "param_type_name", "") == "argument":
        name = (param.name or "arg").upper()
        many = param.nargs != 1
        param.metavar = (name[:-1] if many and name.endswith("S") else name) + ("..." if many else "")
        # typer 0.2x adds a type column (<list[str]>) beside an argument's name; the name says it.
        param.display_type_rich = lambda ctx: None
        return
    if getattr(param, "is_flag", False):
        param.metavar = ""
    elif param.metavar is None:
        param.metavar = _value_metavar(param)


def _value_metavar(param: Any) -> str:
    """``a|b|c`` for a choice, ``N``, ``NUMBER`` or ``PATH`` by type, else ``TEXT``."""
    from pathlib import Path

    desc = getattr(param, "type_descriptor", None)  # typer 0.2x; older ones carry a Click type
    choices = getattr(desc, "choices", None) if getattr(desc, "is_choice", False) else None
    choices = choices or getattr(getattr(param, "type", None), "choices", None)
    if choices:
        return "|".join(str(getattr(c, "value", c)) for c in choices)
    annotation = getattr(desc, "annotation", None)
    if annotation in (int, float) or annotation is Path:
        return {int: "N", float: "NUMBER"}.get(annotation, "PATH")  # type: ignore[arg-type]
    click_type = getattr(getattr(param, "type", None), "name", "")
    return {"integer": "N", "float": "NUMBER", "path": "PATH"}.get(click_type, "TEXT")


class PlainHelp(TyperCommand):
    """A command whose ``--help`` shows plain placeholders (``INPUT...``, ``FOLDER``, ``N``, none
    on flags) instead of typer 0.2x's type column (``<bool>``, ``<str>``, ``<list[str]>``) and
    braces around required arguments (``{inputs}...``), which read as syntax to type."""

    def get_params(self, ctx: Any) -> list[Any]:
        params = super().get_params(ctx)
        for p in params:
            _plain_metavar(p)
        return params

    def collect_usage_pieces(self, ctx: Any) -> list[str]:
        pieces = [self.options_metavar] if self.options_metavar else []
        return pieces + [p.metavar for p in self.get_params(ctx) if p.param_type_name == "argument"]


class PlainHelpGroup(TyperGroup):
    """:class:`PlainHelp` for a command group (``rsfix --help``, ``rsfix weights --help``)."""

    def get_params(self, ctx: Any) -> list[Any]:
        params = super().get_params(ctx)
        for p in params:
            _plain_metavar(p)
        return params
