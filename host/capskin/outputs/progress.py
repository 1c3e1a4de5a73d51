"""One progress display for long commands (replay, and whatever else reads a big file): rich.progress.

On a terminal it is a bar redrawn in place on stderr; elsewhere (a pipe, a log) rich draws
nothing while it runs and writes the final state once when it closes, so logs get one line.
The total and the count are in the same unit (bytes of a file, lines of a CSV): it ends at 100 %.
"""

from __future__ import annotations

import sys
from typing import IO

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskProgressColumn,
    TextColumn,
    TimeElapsedColumn,
)


class ProgressBar:
    """`replay run.mcap ━━━━━━━━━ 42% 512000/1219000 bytes 0:00:03`; `update(done)`, then `close()`."""

    def __init__(self, total: int, label: str, unit: str, stream: IO[str] | None = None) -> None:
        console = Console(file=stream if stream is not None else sys.stderr)
        self.total = max(int(total), 1)
        self._progress = Progress(
            TextColumn(label),
            BarColumn(),
            TaskProgressColumn(),
            MofNCompleteColumn(),
            TextColumn(unit),
            TimeElapsedColumn(),
            console=console,
            redirect_stdout=False,  # stdout may carry JSON lines: never write there
            redirect_stderr=False,
        )
        self._task = self._progress.add_task(label, total=self.total)
        self._progress.start()
        self.done = 0

    def update(self, done: int) -> None:
        self.done = min(int(done), self.total)
        self._progress.update(self._task, completed=self.done)

    def close(self, finished: bool = True) -> None:
        """`finished`: the whole input was read (a run stopped early shows where it stopped)."""
        if finished:
            self.update(self.total)
        self._progress.stop()
