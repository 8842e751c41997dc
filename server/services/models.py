"""Model registry: validated model directories under ``<data>/models/<id>/`` plus one row each.

Every model enters through :meth:`ModelRegistry.install`, which checks the pair of files with
``model.weights.load`` (safetensors and a JSON sidecar; nothing is ever unpickled) in a temporary
directory on the data volume, then renames the directory into place and commits its row.
"""

from __future__ import annotations

import json
import logging
import re
import secrets
import shutil
import threading
from pathlib import Path

from model import GRNN, SIDECAR_FILE, WEIGHTS_FILE, WeightsError, load
from server.errors import Invalid, NotFound, ServiceError
from server.services.sidecar import check_sidecar
from server.settings import Settings
from server.store import Store, now

log = logging.getLogger(__name__)
_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


def period_of(meta: dict) -> int | None:
    """A sidecar's timed-rule period (``architecture.period``); None for a static rule."""
    return (meta.get("architecture") or {}).get("period")


class ModelRegistry:
    """Registered models and a cache of their loaded nets (a net is small: ~12k parameters)."""

    def __init__(self, store: Store, default_model: str, settings: Settings | None = None):
        self.store = store
        self.default_model = default_model
        self.settings = settings or Settings()
        self._nets: dict[str, GRNN] = {}
        self._lock = threading.Lock()

    def list(self) -> list[dict]:
        return self.store.list("models")

    def get(self, model_id: str) -> dict:
        row = self.store.get("models", model_id)
        if row is None:
            raise NotFound(f"no model {model_id!r}")
        return row

    def period(self, model_id: str | None) -> int | None:
        """The cycle of ``model_id``'s timed rule, in steps; None for a static rule or no model."""
        row = self.store.get("models", model_id) if model_id else None
        return None if row is None else period_of(row["meta"])

    def default_id(self) -> str | None:
        """The configured default model if registered, else the newest registered one, else None."""
        if self.store.get("models", self.default_model) is not None:
            return self.default_model
        rows = self.list()
        return rows[-1]["id"] if rows else None

    def net(self, model_id: str) -> GRNN:
        """The loaded net of a registered model (checked again on load, then cached)."""
        with self._lock:
            if model_id not in self._nets:
                self.get(model_id)
                net, _ = load(self.store.model_dir(model_id))
                self._nets[model_id] = net
            return self._nets[model_id]

    def lookup(self, model_id: str) -> GRNN | None:
        """The loaded net of ``model_id``, None where no such model is registered (a policy lookup)."""
        return self.net(model_id) if self.store.get("models", model_id) is not None else None

    def install(self, files: dict[str, bytes], *, model_id: str | None = None, name: str = "",
                source: str = "upload") -> dict:
        """Validate ``{file name: bytes}`` for the two model files and register them.

        Raises:
            Invalid: a file is missing, or ``model.weights.load`` refuses the pair (its reason is returned).
        """
        model_id = model_id or f"m-{secrets.token_hex(6)}"
        if not _ID.match(model_id):
            raise Invalid([("id", f"model id {model_id!r} must match {_ID.pattern}")])
        for fname in (WEIGHTS_FILE, SIDECAR_FILE):
            if fname not in files:
                raise Invalid([(fname, "file is missing")])
        check_sidecar(files[SIDECAR_FILE], self.settings)
        tmp = self.store.temp_dir()
        try:
            for fname in (WEIGHTS_FILE, SIDECAR_FILE):
                self.store.write_file(tmp / fname, files[fname])
            try:
                load(tmp)
            except WeightsError as err:
                raise Invalid([(err.path.name, err.reason)]) from None
            meta = json.loads(files[SIDECAR_FILE])
            target = self.store.model_dir(model_id)
            if target.exists():
                shutil.rmtree(target)  # an orphan left by a crash between rename and commit
            self.store.install_dir(tmp, target)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        row = {"id": model_id, "name": name or model_id, "source": source, "meta": meta, "created": now()}
        try:
            self.store.insert("models", row)
        except BaseException:
            self.store.remove_dir(target)  # no row, so no files
            raise
        return row

    def install_dir(self, directory: Path, *, model_id: str, name: str = "", source: str) -> dict:
        """Copy and register the model files of ``directory`` (a snapshot: later changes there are not seen)."""
        files = {f: (directory / f).read_bytes() for f in (WEIGHTS_FILE, SIDECAR_FILE) if (directory / f).exists()}
        return self.install(files, model_id=model_id, name=name, source=source)

    def register_shipped(self, root: Path) -> list[str]:
        """Register every ``root/*/`` model directory whose name is not yet a model id; skip broken ones."""
        added = []
        if not root.is_dir():
            return added
        # Every worker of `serve --workers N` runs this at once: one at a time, or two would
        # install the same directory and the loser would remove the winner's files.
        with self.store.exclusive("models"):
            for directory in sorted(p for p in root.iterdir() if (p / SIDECAR_FILE).exists()):
                if not _ID.match(directory.name) or self.store.get("models", directory.name) is not None:
                    continue
                try:
                    self.install_dir(directory, model_id=directory.name, source="shipped")
                except (ServiceError, OSError) as err:
                    log.warning("shipped model %s not registered: %s", directory, err)
                    continue
                added.append(directory.name)
        return added
