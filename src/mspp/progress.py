"""A progress bar for reads and uploads that take more than a second (the CLI's and the
viewer's stderr; rich draws it, only on a terminal)."""

from __future__ import annotations

import math
import time

__all__ = ["Bar"]


class Bar:
    """A rich progress bar on stderr, shown once a read has taken a second (and only where
    stderr is a terminal, or rich is forced to think so)."""

    def __init__(self, label: str, total: int) -> None:
        self.label, self.total, self.start = label, total, time.monotonic()
        self.bar = self.task = None

    def __call__(self, done: int) -> None:
        if self.bar is None:
            if time.monotonic() - self.start < 1.0:
                return
            from rich.console import Console
            from rich.progress import Progress

            console = Console(stderr=True)
            if not console.is_terminal:
                self.start = math.inf
                return
            self.bar = Progress(console=console, transient=True)
            self.bar.start()
            self.task = self.bar.add_task(self.label, total=self.total)
        self.bar.update(self.task, completed=done)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()
