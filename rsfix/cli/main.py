"""The ``rsfix`` command line. Sub-commands live in their own modules, each with ``register(app)``.

Nothing heavy (torch, cv2, av) is imported at module level so ``rsfix --version`` and
``--help`` answer instantly.
"""

from __future__ import annotations

import importlib
import sys
from typing import Annotated, Optional

import typer

from rsfix._version import __version__
from rsfix.cli.common import (
    EXIT_INTERRUPTED,
    EXIT_PIPE_CLOSED,
    EXIT_USAGE,
    PlainHelpGroup,
    UserError,
    quiet_closed_stdout,
)

# Modules under rsfix.cli that define ``register(app: typer.Typer) -> None``.
COMMAND_MODULES = ("weights", "correct", "readout", "train", "synth", "evaluate")

app = typer.Typer(
    cls=PlainHelpGroup,
    name="rsfix",
    help="Remove rolling-shutter distortion (skew, wobble, jello) from videos and image sequences.",
    no_args_is_help=True,
    rich_markup_mode="rich",
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"rsfix {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        Optional[bool],
        typer.Option("--version", "-V", callback=_version, is_eager=True, help="Print the version and exit."),
    ] = None,
) -> None:
    """rsfix: rolling-shutter correction with SUNet (learned) or optical flow (no weights)."""


for _name in COMMAND_MODULES:
    importlib.import_module(f"rsfix.cli.{_name}").register(app)


def _usage_error(e: BaseException) -> str | None:
    """The one-line message of a command-line error raised by typer's parser (unknown option,
    bad choice, malformed value, missing argument: exit code 2), else None. Recognised by its
    interface, since typer vendors the parser and its classes are not ours to import."""
    if getattr(e, "exit_code", None) == EXIT_USAGE and callable(getattr(e, "format_message", None)):
        hint = ""
        ctx = getattr(e, "ctx", None)
        if ctx is not None:
            hint = f" (see {ctx.command_path} --help)"
        return f"{e.format_message()}{hint}"
    return None


def run() -> None:
    """Console-script entry point: one line and exit 2 for a wrong command line, one line and
    exit 1 for a failed run; Ctrl-C (130) and closed pipes (141) as :func:`cli_errors` says."""
    try:
        code = app(standalone_mode=False)
    except UserError as e:
        typer.echo(f"rsfix: error: {e}", err=True)
        sys.exit(e.code)
    except KeyboardInterrupt:
        typer.echo("rsfix: interrupted", err=True)
        sys.exit(EXIT_INTERRUPTED)
    except BrokenPipeError:
        # The reader went away (e.g. `| head`): end quietly, as the Python docs advise.
        quiet_closed_stdout()
        sys.exit(EXIT_PIPE_CLOSED)
    except Exception as e:  # typer's own parser errors; anything else is a bug and keeps its traceback
        if type(e).__name__ == "NoArgsIsHelpError":
            e.show()  # type: ignore[attr-defined]  # `rsfix` or `rsfix correct` alone: the help
            sys.exit(EXIT_USAGE)
        if type(e).__name__ == "Abort":  # Ctrl-C while the command line is parsed
            typer.echo("rsfix: interrupted", err=True)
            sys.exit(EXIT_INTERRUPTED)
        message = _usage_error(e)
        if message is None:
            raise
        typer.echo(f"rsfix: error: {message}", err=True)
        sys.exit(EXIT_USAGE)
    sys.exit(code if isinstance(code, int) else 0)


if __name__ == "__main__":
    run()
