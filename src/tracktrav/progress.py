"""A small progress-bar wrapper (rich) that is a no-op when disabled, for long batch work."""

from __future__ import annotations


class ProgressBar:
    """``with ProgressBar(total, "assess", enabled) as bar: bar.update(n)``; prints to stderr."""

    def __init__(self, total: int, description: str = "working", enabled: bool = True):
        self.total = total
        self.description = description
        self.enabled = enabled
        self._progress = None
        self._task = None

    def __enter__(self) -> "ProgressBar":
        if self.enabled:
            from rich.console import Console
            from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                                       TimeRemainingColumn)

            self._progress = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                      TimeElapsedColumn(), TimeRemainingColumn(),
                                      console=Console(stderr=True), transient=False)
            self._progress.start()
            self._task = self._progress.add_task(self.description, total=self.total)
        return self

    def update(self, n: int = 1) -> None:
        if self._progress is not None:
            self._progress.update(self._task, advance=n)

    def __exit__(self, *exc) -> None:
        if self._progress is not None:
            self._progress.stop()
