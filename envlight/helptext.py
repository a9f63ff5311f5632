"""``envlight --help`` and ``envlight COMMAND --help`` answered without loading click.

Starting click and the command modules costs a multiple of a bare ``python -c pass``
(docs/performance.md). For an 80-column terminal or a pipe (click's own fallback width), the texts
click prints are stored in :mod:`envlight._helptexts`, generated from the commands
themselves by ``python -m envlight.cli.helptext > envlight/_helptexts.py`` (a test fails
when they differ). Any other width, or any other argument, goes to click as before.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence

#: Terminal width the stored texts were rendered for (click's fallback when not a terminal).
HELP_COLUMNS = 80
HELP_FLAGS = ("-h", "--help")


def terminal_columns() -> int:
    """The terminal width click would use: ``COLUMNS``, else stdout's terminal, else 80
    (the rule of ``shutil.get_terminal_size``, without importing shutil)."""
    try:
        columns = int(os.environ["COLUMNS"])
    except (KeyError, ValueError):
        columns = 0
    if columns <= 0:
        try:
            columns = os.get_terminal_size(sys.__stdout__.fileno()).columns  # type: ignore[union-attr]
        except (AttributeError, ValueError, OSError):
            columns = 0
    return columns or HELP_COLUMNS


def help_key(args: Sequence[str]) -> str | None:
    """``""`` for ``envlight --help``, ``"detect"`` for ``envlight detect --help``, else None."""
    if len(args) == 1 and args[0] in HELP_FLAGS:
        return ""
    if len(args) == 2 and args[1] in HELP_FLAGS and not args[0].startswith("-"):
        return args[0]
    return None


def stored_help(args: Sequence[str]) -> str | None:
    """The stored help text for ``args`` if there is one for this terminal width, else None."""
    key = help_key(args)
    if key is None or terminal_columns() != HELP_COLUMNS:
        return None
    from envlight._helptexts import TEXTS

    return TEXTS.get(key)
