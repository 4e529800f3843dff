"""Survival from many starts (not in the paper): the share of fixed-length windows, started every few seconds
of every clip exactly on the reference, that a policy lives through without a termination.

Table 1 starts each clip at its first frame, so one early stumble decides the whole clip and a clip's result
can flip between nearby checkpoints. Windows from every second of every clip are a steadier measure of where
a policy fails: the training sampler's per-segment failure, without action noise, randomisation or pushes.
Definitions: docs/evaluation.md.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from anybody_studio.motion.clip import MotionClip
from anybody_studio.policy.bundle import Bundle
from anybody_studio.robot import facts as F
from trainer.eval.run_config import EvalRunConfig
from trainer.eval.tables import TEACHER_ROW, TrackingRow
from trainer.eval.tracking import Episode, EpisodeRecord, Policies, eval_env_config, run_batch
from trainer.motion_library import MotionLibrary
from trainer.tracking_env import TrackingEnv


@dataclass(frozen=True, kw_only=True)
class SurvivalConfig(EvalRunConfig):
    every_s: float = 1.0
    """Seconds between window starts."""
    window_s: float = 3.0
    """Length of a window (s); a window also ends at its clip's end."""


def window_starts(lengths: Sequence[int], every: int, window: int) -> list[tuple[int, int]]:
    """(clip, frame) of every window: frames 0, every, 2 x every, ... while a whole window fits before the
    clip's last frame; a clip shorter than a window gets one window from its start."""
    if every < 1 or window < 1:
        raise ValueError("the window spacing and length must be at least one control tick")
    out = []
    for clip, length in enumerate(lengths):
        last = int(length) - 1 - window
        out += [(clip, f) for f in (range(0, last + 1, every) if last >= 0 else [0])]
    return out


@dataclass
class SurvivalRow:
    row: TrackingRow
    windows: int
    failed: float
    """Share of windows that ended in a termination (a row's variants averaged per window)."""
    by_family: dict[str, tuple[int, float]]
    """Family -> (windows, failed share)."""
    by_clip: dict[str, float]
    """Clip name -> failed share of its windows."""


def _aggregate(row: TrackingRow, recs: list[EpisodeRecord], names: list[str], families: list[str]) -> SurvivalRow:
    per_window: dict[tuple[int, int], list[float]] = {}
    for r in recs:
        per_window.setdefault((r.episode.clip, r.episode.frame), []).append(0.0 if r.result.success else 1.0)
    keys = sorted(per_window)
    fails = np.array([np.mean(per_window[k]) for k in keys])
    clips = np.array([c for c, _ in keys])
    by_family = {}
    for fam in sorted({families[c] for c in clips}):
        sel = np.array([families[c] == fam for c in clips])
        by_family[fam] = (int(sel.sum()), float(fails[sel].mean()))
    by_clip = {names[c]: float(fails[clips == c].mean()) for c in sorted(set(clips.tolist()))}
    return SurvivalRow(row, len(keys), float(fails.mean()), by_family, by_clip)


def evaluate_survival(
    kp_bundle: Bundle,
    clips: list[MotionClip],
    rows: tuple[TrackingRow, ...],
    cfg: SurvivalConfig = SurvivalConfig(),
    jc_bundle: Bundle | None = None,
    teacher_bundle: Bundle | None = None,
    progress=None,
) -> tuple[list[SurvivalRow], float]:
    """Every window of every clip under each row's policy (and the teacher's after them when given). Returns
    the rows whose policy was available and the wall time (s)."""
    t0 = time.time()
    lib = MotionLibrary(clips, device=cfg.device)
    policies = Policies(kp_bundle, jc_bundle, cfg.device, teacher_bundle)
    if teacher_bundle is not None:
        rows = (*rows, TEACHER_ROW)
    rows = tuple(r for r in rows if r.policy in policies.available)
    every, window = round(cfg.every_s / F.CONTROL_DT), round(cfg.window_s / F.CONTROL_DT)
    starts = window_starts(lib.length.tolist(), every, window)
    episodes = [Episode(r, v, c, f) for r, row in enumerate(rows) for v in range(len(row.variants)) for c, f in starts]
    if not episodes:
        raise ValueError("no policy to evaluate")
    n = min(cfg.batch_size, len(episodes))
    env = TrackingEnv(eval_env_config(n, cfg.window_s, cfg.num_threads), lib, seed=cfg.seed, device=cfg.device)
    records: list[EpisodeRecord] = []
    try:
        for start in range(0, len(episodes), n):
            records += run_batch(env, policies, rows, episodes[start : start + n])
            if progress is not None:
                progress(len(records), len(episodes))
    finally:
        env.close()
    names, families = list(lib.names), list(lib.families)
    out = [_aggregate(row, [x for x in records if x.episode.row == r], names, families) for r, row in enumerate(rows)]
    return out, time.time() - t0


def survival_json(rows: list[SurvivalRow], header: dict) -> dict:
    return {
        "table": "survival",
        **header,
        "rows": [
            {
                "key": r.row.key,
                "label": r.row.label,
                "windows": r.windows,
                "failed": r.failed,
                "by_family": {k: {"windows": n, "failed": f} for k, (n, f) in r.by_family.items()},
                "by_clip": r.by_clip,
            }
            for r in rows
        ],
    }


def survival_markdown(rows: list[SurvivalRow], header: dict, seconds: float) -> str:
    cfg = header["config"]
    out = [
        "# Survival from many starts (not in the paper)",
        "",
        f"- Motions: {', '.join(header['motions'])} (split `{header['split']}`); windows of {cfg['window_s']} s "
        f"started every {cfg['every_s']} s of every clip, exactly on the reference; no noise, randomisation or "
        "pushes. Definitions: docs/evaluation.md.",
        "",
        "| Command mode | windows | failed % |",
        "|---|---|---|",
    ]
    out += [f"| {r.row.label} | {r.windows} | {100 * r.failed:.1f} |" for r in rows]
    families = sorted({f for r in rows for f in r.by_family})
    out += ["", "## Failed % per motion family", ""]
    out += ["| family | windows | " + " | ".join(r.row.label for r in rows) + " |"]
    out += ["|---|---|" + "---|" * len(rows)]
    for fam in families:
        n = next(r.by_family[fam][0] for r in rows if fam in r.by_family)
        cells = [f"{100 * r.by_family[fam][1]:.1f}" if fam in r.by_family else "--" for r in rows]
        out.append(f"| {fam} | {n} | " + " | ".join(cells) + " |")
    out += ["", f"Wall time: {seconds:.1f} s.", ""]
    return "\n".join(out)
