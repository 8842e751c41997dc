"""Progress of a run for people: what :mod:`model.training.runs` reports, and a bar that shows it.

A run reports through a :class:`Progress` handed to it, never by printing: the ``traffic-rules
train-*`` commands and the service's job worker both hand it a :class:`Bar` (on stderr, which is
the job's ``log.txt`` there); tests and library callers hand nothing and see nothing.
"""

from __future__ import annotations

from typing import Protocol


class Progress(Protocol):
    """Observer of a run: a counter of rounds or iterations, a status text and report lines."""

    def start(self, *, total: int, done: int, desc: str, unit: str) -> None:
        """The run begins (``done`` of ``total`` already behind it when resumed)."""

    def status(self, text: str) -> None:
        """What the run is doing now (replaces the previous status)."""

    def advance(self, line: str | None = None) -> None:
        """One round or iteration is done; ``line`` is its report, if it has one worth keeping."""

    def close(self) -> None:
        """The run has ended (finished or interrupted)."""


class Quiet:
    """A :class:`Progress` that shows nothing."""

    def start(self, *, total: int, done: int, desc: str, unit: str) -> None:
        pass

    def status(self, text: str) -> None:
        pass

    def advance(self, line: str | None = None) -> None:
        pass

    def close(self) -> None:
        pass


class Bar:
    """A tqdm bar on stderr; report lines are written above it."""

    def __init__(self):
        self._bar = None

    def start(self, *, total: int, done: int, desc: str, unit: str) -> None:
        from tqdm import tqdm

        self._bar = tqdm(total=total, initial=done, desc=desc, unit=unit, dynamic_ncols=True)

    def status(self, text: str) -> None:
        self._bar.set_postfix_str(text)

    def advance(self, line: str | None = None) -> None:
        self._bar.update(1)
        if line is not None:
            self._bar.write(line)

    def close(self) -> None:
        self._bar.close()
