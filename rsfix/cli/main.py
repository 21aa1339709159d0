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
from rsfix.cli.common import EXIT_INTERRUPTED, EXIT_PIPE_CLOSED, UserError, quiet_closed_stdout

# Modules under rsfix.cli that define ``register(app: typer.Typer) -> None``.
COMMAND_MODULES = ("weights", "correct", "readout", "train", "synth", "evaluate")

app = typer.Typer(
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


def run() -> None:
    """Console-script entry point: maps user errors, Ctrl-C and closed pipes to exit codes."""
    try:
        app()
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


if __name__ == "__main__":
    run()
