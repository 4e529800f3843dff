"""Where a writing corrector's error lies: by phase, by the board's distance, near the word's corners or away,
along which axis, how slowly.

Plays the writing row's episodes (the same as table 2's for a seed) and records each tick's wrist-to-target
offset. A word's ticks split into the lead-in (until the target reaches the word's first point), the word and the
hold (the target at the path's end). Offsets are turned into the board's frame (the torso's heading when the word
was laid out): x is the board's normal, y lateral, z vertical.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from anybody_studio.policy.bundle import Bundle
from trainer.eval.recorder import FirstEpisodeRecorder
from trainer.eval.tables import TASK_ROWS
from trainer.eval.task_metrics import WRITING_TOLERANCE
from trainer.eval.tasks import TaskEvalConfig, row_batches, run_task_batch
from trainer.tasks.writing import WritingTask

CORNER_DEG = 45.0
"""A path vertex where the path turns by more than this is a corner."""
CORNER_EDGES_M = (0.01, 0.02, 0.04, 0.08)
"""Arc-length distances from the nearest corner at which the word's ticks are grouped."""
FREQ_EDGES_HZ = (0.5, 1.0, 2.0, 4.0)
"""Frequency bands of the word's offset spectrum."""
SPEED_EDGES = (0.2, 0.25)
"""Target speeds (m/s) at which the word's ticks are grouped."""
BOARD_EDGES_M = tuple(round(d, 4) for d in WritingTask.board_thirds())
"""Board distances (m) at which words are grouped: the thirds of the task's distance range."""
AXES = ("normal", "lateral", "vertical")
PHASES = ("lead_in", "word", "hold")
PHASE_LABELS = {"lead_in": "lead-in", "word": "word (strokes, pen-up moves)", "hold": "hold"}


@dataclass
class WritingTrace:
    """One word's first episode."""

    offset: np.ndarray
    """(T, 3) wrist minus target per tick, in the board's frame (m)."""
    arc: np.ndarray
    """(T,) the target's arc-length position along the path per tick (m)."""
    corners: np.ndarray
    """(K,) arc-length positions of the path's corners (m)."""
    lead_in_ticks: int
    """Ticks before the target reaches the word's first point."""
    path_end: float
    """The path's length (m): ticks whose target is there are the hold."""
    speed: float
    """The target's speed along the path (m/s)."""
    dt: float
    """Seconds per tick."""
    board_distance: float
    """The board's distance in front of the torso (m)."""

    def phases(self) -> np.ndarray:
        """(T,) phase index per tick: 0 lead-in, 1 word, 2 hold."""
        k = np.arange(len(self.arc))
        return np.where(k < self.lead_in_ticks, 0, np.where(self.arc >= self.path_end - 1e-6, 2, 1))


def corner_arcs(points: np.ndarray, arc: np.ndarray, deg: float = CORNER_DEG) -> np.ndarray:
    """Arc positions of the interior vertices of a polyline (M, 3) where it turns by more than ``deg``."""
    v = np.diff(points, axis=0)
    length = np.linalg.norm(v, axis=1)
    a, b, la, lb = v[:-1], v[1:], length[:-1], length[1:]
    ok = (la > 1e-6) & (lb > 1e-6)
    cos = np.einsum("ij,ij->i", a, b) / np.maximum(la * lb, 1e-12)
    turn = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    return arc[1:-1][ok & (turn > deg)]


class WritingProbe:
    """:class:`trainer.eval.tasks.TaskProbe` collecting a batch's :class:`WritingTrace` s."""

    def __init__(self):
        self.traces: list[WritingTrace] = []

    def start(self, env) -> None:
        task = env.task
        self.dt = env.dt
        self.points, self.arc = task.points.cpu().numpy().copy(), task.arc.cpu().numpy().copy()
        self.path_end, self.speed = task.path_end.cpu().numpy().copy(), task.speed.cpu().numpy().copy()
        self.lead_in = task.lead_in_ticks(env.dt).cpu().numpy()
        self.yaw = task.board_yaw.copy()
        self.board = task.board_distance.cpu().numpy().copy()

    def tick(self, env) -> dict[str, np.ndarray]:
        return {"offset": env.task.wrist_offset.cpu().numpy()}

    def finish(self, recorder: FirstEpisodeRecorder) -> None:
        for i in range(recorder.num_envs):
            off = recorder.series(i, "offset").reshape(-1, 3)
            c, s = math.cos(self.yaw[i]), math.sin(self.yaw[i])
            local = np.stack([c * off[:, 0] + s * off[:, 1], -s * off[:, 0] + c * off[:, 1], off[:, 2]], -1)
            ticks = np.arange(1, len(off) + 1) * self.dt  # tick k lies at (k + 1) dt
            m = int(np.searchsorted(self.arc[i], self.path_end[i] - 1e-9)) + 1  # the path's own points
            self.traces.append(
                WritingTrace(
                    offset=local,
                    arc=np.minimum(ticks * self.speed[i], self.path_end[i]),
                    corners=corner_arcs(self.points[i, :m], self.arc[i, :m]),
                    lead_in_ticks=int(self.lead_in[i]),
                    path_end=float(self.path_end[i]),
                    speed=float(self.speed[i]),
                    dt=self.dt,
                    board_distance=float(self.board[i]),
                )
            )


def writing_traces(bundle: Bundle, cfg: TaskEvalConfig) -> list[WritingTrace]:
    """The writing row's ``cfg.episodes`` first episodes under ``bundle`` (those of table 2 at ``cfg.seed``)."""
    row = next(r for r in TASK_ROWS if r.task == "writing")
    traces: list[WritingTrace] = []
    for n, seed in row_batches(row, cfg):
        probe = WritingProbe()
        run_task_batch(bundle, row, n, seed, cfg, probe=probe)
        traces += probe.traces
    return traces


def _ticks(err: np.ndarray) -> dict:
    if len(err) == 0:
        return {"ticks": 0, "mean_err_cm": None, "over_tolerance": None}
    return {"ticks": int(len(err)), "mean_err_cm": float(100 * err.mean()),
            "over_tolerance": float((err > WRITING_TOLERANCE).mean())}  # fmt: skip


def _bands(edges: tuple[float, ...], unit: str, first: float = 0.0) -> list[tuple[float, float, str]]:
    bounds = (first, *edges, math.inf)
    return [
        (lo, hi, f"{lo:g}-{hi:g} {unit}" if hi < math.inf else f">= {lo:g} {unit}")
        for lo, hi in zip(bounds[:-1], bounds[1:], strict=True)
    ]


def offset_spectrum(offset: np.ndarray, dt: float) -> np.ndarray:
    """(bands, 3) power of each axis of ``offset`` (T, 3), its mean removed, per band of :data:`FREQ_EDGES_HZ`."""
    spec = np.abs(np.fft.rfft(offset - offset.mean(0), axis=0)) ** 2
    freq = np.fft.rfftfreq(len(offset), dt)
    return np.stack([spec[(freq >= lo) & (freq < hi)].sum(0) for lo, hi, _ in _bands(FREQ_EDGES_HZ, "Hz")])


def _median(values: list[float]) -> float | None:
    return float(np.median(values)) if values else None


def _grouped(err: np.ndarray, key: np.ndarray, edges: tuple[float, ...], unit: str) -> list[dict]:
    return [{"band": label, **_ticks(err[(key >= lo) & (key < hi)])} for lo, hi, label in _bands(edges, unit)]


def _leaves_tube(t: WritingTrace) -> tuple[bool, bool]:
    """Whether the wrist leaves the 5 cm tube in the word's lead-in, and after it (the word and the hold)."""
    over = np.linalg.norm(t.offset, axis=1) > WRITING_TOLERANCE
    lead = t.phases() == 0
    return bool(over[lead].any()), bool(over[~lead].any())


def _words_by_board_distance(traces: list[WritingTrace]) -> list[dict]:
    """Per band of board distance: its words and the shares that leave the tube in the lead-in, after it and
    anywhere."""
    dist = np.array([t.board_distance for t in traces])
    leaves = np.array([_leaves_tube(t) for t in traces]).reshape(-1, 2)
    out_lead, out_rest = leaves[:, 0], leaves[:, 1]
    rows = []
    for lo, hi, label in _bands(BOARD_EDGES_M, "m", first=WritingTask.forward_range[0]):
        m = (dist >= lo) & (dist < hi)
        shares = {k: float(v[m].mean()) if m.any() else None
                  for k, v in (("lead_in", out_lead), ("after", out_rest), ("anywhere", out_lead | out_rest))}  # fmt: skip
        rows.append({"band": label, "words": int(m.sum()), **shares})
    return rows


def writing_profile(traces: list[WritingTrace], min_word_ticks: int = 50) -> dict:
    """Every number of the profile (see the module docstring); spectra use words of at least ``min_word_ticks``."""
    if not traces:
        raise ValueError("no writing episodes to profile")
    err, phase, w_off, w_corner, w_speed = [], [], [], [], []
    power = np.zeros((len(FREQ_EDGES_HZ) + 1, 3))
    offsets, swings, largest = [], [], []
    for t in traces:
        p = t.phases()
        err.append(np.linalg.norm(t.offset, axis=1))
        phase.append(p)
        o, arc = t.offset[p == 1], t.arc[p == 1]
        w_off.append(o)
        w_corner.append(np.abs(arc[:, None] - t.corners[None]).min(1) if len(t.corners) else np.full(len(o), np.inf))
        w_speed.append(np.full(len(o), t.speed))
        if len(o):
            largest.append(float(100 * np.linalg.norm(o, axis=1).max()))
        if len(o) >= min_word_ticks:
            power += offset_spectrum(o, t.dt)
            offsets.append(float(100 * np.linalg.norm(o.mean(0))))
            swings.append(float(100 * np.sqrt(((o - o.mean(0)) ** 2).sum(1).mean())))
    all_err, all_phase = np.concatenate(err), np.concatenate(phase)
    w_err, w_off = all_err[all_phase == 1], np.concatenate(w_off)
    share = power / np.maximum(power.sum(0), 1e-12)
    return {
        "words": len(traces),
        "phases": {name: _ticks(all_err[all_phase == k]) for k, name in enumerate(PHASES)},
        "words_by_board_distance": _words_by_board_distance(traces),
        "word_by_corner_distance": _grouped(w_err, np.concatenate(w_corner), CORNER_EDGES_M, "m"),
        "word_by_speed": _grouped(w_err, np.concatenate(w_speed), SPEED_EDGES, "m/s"),
        "word_axes": {
            a: {
                "mean_cm": float(100 * w_off[:, k].mean()) if len(w_off) else None,
                "rms_cm": float(100 * np.sqrt((w_off[:, k] ** 2).mean())) if len(w_off) else None,
            }
            for k, a in enumerate(AXES)
        },  # fmt: skip
        "word_spectrum": {
            "words": len(offsets),
            "bands": [
                {"band": label, **{a: float(share[j, k]) for k, a in enumerate(AXES)}}
                for j, (_, _, label) in enumerate(_bands(FREQ_EDGES_HZ, "Hz"))
            ],
        },
        "word_offset_cm_median": _median(offsets),
        "word_swing_cm_median": _median(swings),
        "word_max_err_cm_median": _median(largest),
    }


def _fmt(x, spec: str = ".2f") -> str:
    return "--" if x is None else format(x, spec)


def _share(x: float | None) -> str:
    return "--" if x is None else f"{100 * x:.1f} %"


def _tick_rows(rows: list[tuple[str, dict]]) -> list[str]:
    out = ["| | ticks | mean error cm | ticks over 5 cm |", "|---|---|---|---|"]
    for label, d in rows:
        out.append(f"| {label} | {d['ticks']} | {_fmt(d['mean_err_cm'])} | {_share(d['over_tolerance'])} |")
    return out


def writing_profile_markdown(p: dict, bundle: str, seed: int) -> str:
    """The profile as a markdown report."""
    axes = p["word_axes"]
    lines = [
        "# Writing: where the error lies",
        "",
        f"Stage-3 bundle `{bundle}`, {p['words']} words (table 2's writing row at seed {seed}). Ticks over 5 cm are",
        "those table 2's success (every tick within 5 cm) fails on.",
        "",
        "## By phase",
        "",
        *_tick_rows([(PHASE_LABELS[name], p["phases"][name]) for name in PHASES]),
        "",
        "## Words by the board's distance in front of the torso: the shares that leave the 5 cm tube",
        "",
        "| board distance | words | in the lead-in | in the word or hold | anywhere |",
        "|---|---|---|---|---|",
        *(
            f"| {d['band']} | {d['words']} | {_share(d['lead_in'])} | {_share(d['after'])} | {_share(d['anywhere'])} |"
            for d in p["words_by_board_distance"]
        ),
        "",
        "## The word, by arc-length distance from the nearest corner (a turn over 45 degrees)",
        "",
        *_tick_rows([(d["band"], d) for d in p["word_by_corner_distance"]]),
        "",
        "## The word, by the target's speed",
        "",
        *_tick_rows([(d["band"], d) for d in p["word_by_speed"]]),
        "",
        "## The word's offset (wrist minus target) by axis, in the board's frame",
        "",
        "| axis | mean cm | RMS cm |",
        "|---|---|---|",
        *(f"| {a} | {_fmt(axes[a]['mean_cm'], '+.2f')} | {_fmt(axes[a]['rms_cm'])} |" for a in AXES),
        "",
        f"Per word: the mean offset's length {_fmt(p['word_offset_cm_median'])} cm and the RMS swing about it",
        f"{_fmt(p['word_swing_cm_median'])} cm (medians of words); the largest error over the strokes and pen-up",
        f"moves {_fmt(p['word_max_err_cm_median'])} cm (median of words).",
        "",
        f"## How slowly the word's offset varies (share of its variance per band, {p['word_spectrum']['words']} words)",
        "",
        "| band | " + " | ".join(AXES) + " |",
        "|---|---|---|---|",
        *(
            "| " + d["band"] + " | " + " | ".join(f"{100 * d[a]:.1f} %" for a in AXES) + " |"
            for d in p["word_spectrum"]["bands"]
        ),  # fmt: skip
        "",
    ]
    return "\n".join(lines)
