"""The CLI's consoles: results on stdout, progress on stderr; readable when piped.

A pipe or a file gets no 80-column wrapping (rich's default when it cannot
ask a terminal): lines stay whole, tables keep their natural width, so
``toponav run ... | grep`` and a saved log read like the terminal did.
"""

from __future__ import annotations

from rich.console import Console

PIPE_WIDTH = 250
"""Width [characters] given to a console that is not a terminal."""


def make_console(*, stderr: bool = False) -> Console:
    """A console for stdout (results) or stderr (progress, warnings)."""
    probe = Console(stderr=stderr)
    if probe.is_terminal:
        return probe
    return Console(stderr=stderr, width=PIPE_WIDTH, soft_wrap=True)


def progress_console() -> Console:
    """Where progress bars and per-trial lines go: stderr, so stdout holds only results."""
    return make_console(stderr=True)
