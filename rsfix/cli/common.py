"""Helpers every rsfix command shares: one-line errors on stderr and exit codes."""
from __future__ import annotations

from typing import NoReturn

import typer

EXIT_FAILURE = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


class UserError(Exception):
    """An error caused by the user's input; shown as one line, exit code 1 (or ``code``)."""

    def __init__(self, message: str, code: int = EXIT_FAILURE) -> None:
        super().__init__(message)
        self.code = code


def fail(message: str, code: int = EXIT_FAILURE) -> NoReturn:
    """Print ``rsfix: error: <message>`` on stderr and exit with ``code``."""
    typer.echo(f"rsfix: error: {message}", err=True)
    raise typer.Exit(code)
