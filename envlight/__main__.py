"""``python -m envlight`` and the ``envlight`` command: :func:`envlight.cli.main`, except that
a plain ``--help`` is printed from stored text (:mod:`envlight.helptext`) without loading click."""

from __future__ import annotations

import sys


def main() -> None:
    """Console-script entry point."""
    from envlight.helptext import stored_help

    text = stored_help(sys.argv[1:])
    if text is not None:
        sys.stdout.write(text)
        sys.stdout.flush()
        raise SystemExit(0)
    from envlight.cli import main as cli_main

    cli_main()


if __name__ == "__main__":
    main()
