"""The refusal every training entry point raises (:mod:`model.training.runs` and the modules it
calls): one class, so the CLI and the job worker report any of them the same way."""

from __future__ import annotations

import os


class RunError(Exception):
    """A run that cannot start or continue.

    Attributes:
        path: the file or folder at fault, None where there is none to name.
        reason: what is wrong, e.g. ``"a run exists there; pass --resume ..."``.
    """

    def __init__(self, path: str | os.PathLike | None, reason: str):
        self.path, self.reason = path, reason
        super().__init__(reason if path is None else f"{path}: {reason}")
