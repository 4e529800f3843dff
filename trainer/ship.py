"""``anybody-train ship``: copy a pipeline's final bundles (inference weights) into the package's default folder.

The studio starts with ``kp5.pt``; the JC, stage-3 and teacher bundles sit beside it (the teacher one lets a
later run warm-start with ``stage1-teacher --init``). ``manifest.json`` records, per file, where it came from,
the stage, iteration counts, preset, corpus and last training metrics.

A stage may be picked from one of its checkpoints instead of ``final.pt`` (checkpoint selection: a run's last
iteration is not always its best); the checkpoint's training state is dropped, only inference weights ship.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

from anybody_studio.atomic_io import atomic_write_text
from anybody_studio.policy.bundle import Bundle, BundleError, load_bundle, save_bundle
from trainer.pipeline import STAGE_DIRS

#: Metrics worth keeping in the manifest (the rest stays in the bundle).
MANIFEST_METRICS = (
    "episode_length", "fail_rate", "step_reward", "success", "cos_align", "error/anchor_pos", "error/body_pos",
    "error/poi_pos",
)  # fmt: skip


def _summary(name: str, path: Path, source: Path) -> dict:
    b = load_bundle(path)
    meta = b.metadata
    metrics = {k: v for k, v in b.metrics.items() if k in MANIFEST_METRICS or k.startswith("mode_cos/")}
    return {
        "file": path.name,
        "source": str(source),
        "stage": b.stage,
        "task": b.task,
        "iteration": b.iteration,
        "iterations_before_init": int(meta.get("init_iteration", 0)),
        "preset": meta.get("preset"),
        "seed": meta.get("seed"),
        "corpus": meta.get("corpus"),
        "metrics": metrics,
        "bytes": path.stat().st_size,
        "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
    }


def _check_pick(name: str, path: Path) -> Bundle:
    """The bundle of a picked checkpoint, refused unless it belongs to stage ``name``."""
    if name not in STAGE_DIRS:
        raise ValueError(f"--pick {name}=...: unknown stage (one of {', '.join(STAGE_DIRS)})")
    if not path.is_file():
        raise FileNotFoundError(f"--pick {name}={path}: no such file")
    bundle = load_bundle(path)
    stage = f"stage3-{bundle.task}" if bundle.stage == "residual" else bundle.stage
    if stage != name:
        raise BundleError(f"--pick {name}={path}: that bundle is a {stage} bundle")
    return dataclasses.replace(bundle, extra_state={})


def ship(pipeline: Path, out: Path, picks: dict[str, Path] | None = None) -> list[dict]:
    """Copy every finished stage of ``pipeline`` to ``out/<stage>.pt``; returns the manifest entries.

    ``picks`` maps stage names to checkpoints (or bundles) shipped instead of ``pipeline/<stage>/final.pt``.
    """
    pipeline, out = Path(pipeline), Path(out)
    picks = {name: Path(path) for name, path in (picks or {}).items()}
    picked = {name: _check_pick(name, path) for name, path in picks.items()}
    sources = {name: pipeline / name / "final.pt" for name in STAGE_DIRS if (pipeline / name / "final.pt").is_file()}
    sources.update(picks)
    if not sources:
        raise FileNotFoundError(f"{pipeline}: no finished stage (no */final.pt of {', '.join(STAGE_DIRS)})")
    entries = []
    for name in (n for n in STAGE_DIRS if n in sources):
        src = sources[name]
        bundle = picked[name] if name in picked else load_bundle(src)
        if bundle.extra_state:
            raise BundleError(f"{src} holds training state (a checkpoint?); ship final.pt bundles only")
        dest = save_bundle(bundle, out / f"{name}.pt")
        entries.append(_summary(name, dest, src))
    atomic_write_text(out / "manifest.json", json.dumps({"source": str(pipeline), "bundles": entries}, indent=1))
    return entries
