"""``python -m rsfix`` and the ``rsfix`` console script.

The command line (typer, rich) is imported inside :func:`main`, so that a Ctrl-C while it
loads ends with exit 130 and one line, not a traceback.
"""

from __future__ import annotations

import sys


def main() -> None:
    try:
        from rsfix.cli.main import run
    except KeyboardInterrupt:
        sys.stderr.write("rsfix: interrupted\n")
        sys.exit(130)
    run()


if __name__ == "__main__":
    main()
