"""A training run's folder: status file, checkpoints, tensorboard events, log.

Layout::

    RUN_DIR/status.json          machine-readable progress (the studio's job panel reads it)
    RUN_DIR/checkpoints/ckpt_000200.pt, latest.pt   resumable bundles (with trainer state)
    RUN_DIR/final.pt             the stage's deployed bundle (inference weights only)
    RUN_DIR/events/              tensorboard event files
    RUN_DIR/config.json          the resolved configuration
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from anybody_studio.atomic_io import atomic_write_text


class RunDir:
    """Paths and status of one run folder."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.checkpoints = self.path / "checkpoints"
        self.events = self.path / "events"
        self.status_path = self.path / "status.json"
        self.final_path = self.path / "final.pt"
        self._status: dict = {}

    def ensure(self) -> None:
        self.checkpoints.mkdir(parents=True, exist_ok=True)
        self.events.mkdir(parents=True, exist_ok=True)

    def checkpoint_path(self, iteration: int) -> Path:
        return self.checkpoints / f"ckpt_{iteration:06d}.pt"

    @property
    def latest_path(self) -> Path:
        return self.checkpoints / "latest.pt"

    def check_resumable(self) -> bool:
        """Whether ``--resume`` finds a checkpoint here (False: the run starts at iteration 0). A folder whose
        sub-folders hold checkpoints but it none (a pipeline's run folder, the stages' parent) is refused with
        the folders to pass instead, before anything is written into it."""
        if self.latest_path.is_file():
            return True
        nested = sorted(str(p.parent.parent) for p in self.path.glob("*/checkpoints/latest.pt"))
        if nested:
            raise ValueError(
                f"--resume: {self.path} holds no checkpoint, its sub-folders do ({', '.join(nested)}): "
                "pass the stage's own folder as --out"
            )
        return False

    def read_status(self) -> dict:
        try:
            return json.loads(self.status_path.read_text())
        except (FileNotFoundError, json.JSONDecodeError):
            return {}

    def write_status(self, **fields) -> dict:
        self._status.update(fields, updated=time.time(), pid=os.getpid())
        atomic_write_text(self.status_path, json.dumps(self._status, indent=1, default=_jsonable))
        return self._status

    def write_config(self, config: dict) -> None:
        atomic_write_text(self.path / "config.json", json.dumps(config, indent=1, default=_jsonable))

    def prune_checkpoints(self, keep: int = 3) -> None:
        """Keep only the newest ``keep`` numbered checkpoints (latest.pt stays)."""
        numbered = sorted(self.checkpoints.glob("ckpt_*.pt"))
        for old in numbered[:-keep]:
            old.unlink(missing_ok=True)


def _jsonable(x):
    if hasattr(x, "item"):
        return x.item()
    if isinstance(x, (set, tuple)):
        return list(x)
    return str(x)
