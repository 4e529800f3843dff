"""Reference motions for training: clips resampled to the control rate and packed into flat tensors.

Frame ``k`` of clip ``c`` lives at row ``start[c] + k``. Per frame we keep what rewards, observations and
reference-state initialisation read: root pose and velocity, joint positions/velocities and the poses and
velocities of every body. :class:`SegmentSampler` draws start frames favouring segments the policy fails on.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from anybody_studio.motion.clip import MotionClip
from anybody_studio.robot import facts as F


@dataclass
class ReferenceFrames:
    """Reference quantities at a batch of frame rows (float32)."""

    root_pos_w: torch.Tensor
    root_quat_w: torch.Tensor
    root_lin_vel_w: torch.Tensor
    root_ang_vel_w: torch.Tensor
    joint_pos: torch.Tensor
    joint_vel: torch.Tensor
    body_pos_w: torch.Tensor
    body_quat_w: torch.Tensor
    body_lin_vel_w: torch.Tensor
    body_ang_vel_w: torch.Tensor


class MotionLibrary:
    """All reference clips of a run, at the control rate."""

    def __init__(self, clips: Sequence[MotionClip], fps: float = 1.0 / F.CONTROL_DT, device="cpu"):
        if not clips:
            raise ValueError("no motion clips to train on")
        clips = [c if abs(c.fps - fps) < 1e-9 else c.resample(fps) for c in clips]
        too_short = [c.name for c in clips if c.num_frames < 2]
        if too_short:
            raise ValueError(f"clips with fewer than 2 frames at {fps:g} fps: {', '.join(too_short)}")
        self.fps = fps
        self.names = [c.name for c in clips]
        self.families = [str(c.meta.get("family", "unknown")) for c in clips]
        lengths = np.array([c.num_frames for c in clips])
        self.length = torch.as_tensor(lengths, device=device)
        self.start = torch.as_tensor(np.concatenate([[0], np.cumsum(lengths)[:-1]]), device=device)

        def cat(get) -> torch.Tensor:
            return torch.as_tensor(np.concatenate([get(c) for c in clips]), dtype=torch.float32, device=device)

        self._frames = ReferenceFrames(
            root_pos_w=cat(lambda c: c.root_pos),
            root_quat_w=cat(lambda c: c.root_quat),
            root_lin_vel_w=cat(lambda c: c.root_lin_vel_w),
            root_ang_vel_w=cat(lambda c: c.root_ang_vel_w),
            joint_pos=cat(lambda c: c.joint_pos),
            joint_vel=cat(lambda c: c.joint_vel),
            body_pos_w=cat(lambda c: c.body_pos_w),
            body_quat_w=cat(lambda c: c.body_quat_w),
            body_lin_vel_w=cat(lambda c: c.body_lin_vel_w),
            body_ang_vel_w=cat(lambda c: c.body_ang_vel_w),
        )
        self.device = torch.device(device)

    @property
    def num_clips(self) -> int:
        return len(self.names)

    @property
    def total_frames(self) -> int:
        return int(self.length.sum())

    def frames(self, clip: torch.Tensor, frame: torch.Tensor) -> ReferenceFrames:
        """Reference at ``frame`` of ``clip`` (both (N,) long), clamped to the clip's last frame."""
        frame = torch.minimum(frame, self.length[clip] - 1).clamp_min(0)
        rows = self.start[clip] + frame
        return ReferenceFrames(**{k: v[rows] for k, v in self._frames.__dict__.items()})

    def rows(self, clip: torch.Tensor, frame: torch.Tensor) -> torch.Tensor:
        """Flat row indices of (clip, frame), clamped inside each clip."""
        return self.start[clip] + torch.minimum(frame, self.length[clip] - 1).clamp_min(0)

    def quasi_static_rows(self, max_speed: float) -> torch.Tensor:
        """(total_frames,) bool: the pelvis and both feet move slower than ``max_speed`` (m/s) at that row, a
        frame the robot can hold (both feet planted, the body nearly still)."""
        feet = [F.body_index(b) for b in F.FEET_BODIES]
        speeds = torch.cat([self._frames.root_lin_vel_w[:, None], self._frames.body_lin_vel_w[:, feet]], 1)
        return (speeds.norm(dim=-1) < max_speed).all(-1)

    def body_pos_at_rows(self, rows: torch.Tensor, body_ids: Sequence[int]) -> torch.Tensor:
        """(…, len(body_ids), 3) reference positions of some bodies at arbitrary rows."""
        return self._frames.body_pos_w[rows][..., list(body_ids), :]


class SegmentSampler:
    """Failure-weighted sampling of (clip, start frame).

    Each clip is cut into segments of ``bin_frames``; a segment's failure rate is an exponential moving
    average of the outcomes of episodes started in it, one step per update that saw it, bias-corrected like
    Adam's moments (divided by the EMA's total weight ``1 - decay^visits``) so that a rarely visited segment's
    estimate is its observed rate, not a value shrunk toward 0 by how seldom it was drawn. A segment never
    visited takes the mean estimate of the visited ones. Sampling probability is a mix of the normalised
    estimates raised to ``power`` and a uniform share, so every segment keeps being visited.

    Under training noise (action noise, pushes, randomisation) almost every segment fails now and then, so
    draws proportional to the rates (``power`` 1) spread out even when a few families fail far more than the
    rest; a larger power sharpens the contrast (at 3, a segment failing twice as often is drawn 8x as often).
    """

    def __init__(
        self,
        lib: MotionLibrary,
        bin_frames: int,
        uniform: float,
        decay: float,
        generator: torch.Generator,
        power: float = 1.0,
    ):
        if power <= 0:
            raise ValueError(f"the sampling power must be positive, got {power}")
        self.lib = lib
        self.bin_frames = max(1, int(bin_frames))
        bins = ((lib.length + self.bin_frames - 1) // self.bin_frames).clamp_min(1)
        self.bin_clip = torch.repeat_interleave(torch.arange(lib.num_clips, device=lib.device), bins)
        first = torch.cat([torch.zeros(1, dtype=torch.long, device=lib.device), torch.cumsum(bins, 0)[:-1]])
        self.first_bin = first
        """(num_clips,) segment id of each clip's first segment."""
        self.bin_index = torch.arange(len(self.bin_clip), device=lib.device) - first[self.bin_clip]
        self.failure = torch.zeros(len(self.bin_clip), device=lib.device)
        """The EMA accumulators (biased toward 0 by their start; see :meth:`estimates`)."""
        self.weight = torch.zeros(len(self.bin_clip), device=lib.device)
        """Each accumulator's total weight, ``1 - decay^visits`` (0: never visited)."""
        self.uniform = uniform
        self.decay = decay
        self.power = float(power)
        self.generator = generator

    def estimates(self) -> torch.Tensor:
        """(num_segments,) bias-corrected failure rates; unvisited segments get the visited ones' mean."""
        seen = self.weight > 0
        if not seen.any():
            return torch.zeros_like(self.failure)
        rate = self.failure / self.weight.clamp_min(1e-12)
        return torch.where(seen, rate, rate[seen].mean())

    def probabilities(self) -> torch.Tensor:
        n = len(self.failure)
        est = self.estimates() ** self.power
        fail = est / est.sum() if est.sum() > 0 else torch.full_like(est, 1 / n)
        return (1 - self.uniform) * fail + self.uniform / n

    def sample(self, n: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``n`` draws: (clip (n,), start frame (n,), segment id (n,))."""
        seg = torch.multinomial(self.probabilities(), n, replacement=True, generator=self.generator)
        clip = self.bin_clip[seg]
        lo = self.bin_index[seg] * self.bin_frames
        hi = torch.minimum(lo + self.bin_frames, self.lib.length[clip] - 1).clamp_min(lo + 1)
        u = torch.rand(n, generator=self.generator, device=self.failure.device)
        frame = (lo + (u * (hi - lo)).long()).clamp_max(self.lib.length[clip] - 1)
        return clip, frame, seg

    def segment_of(self, clip: torch.Tensor, frame: torch.Tensor) -> torch.Tensor:
        """Segment ids of (clip, frame) pairs (frames clamped inside their clips)."""
        frame = torch.minimum(frame, self.lib.length[clip] - 1).clamp_min(0)
        return self.first_bin[clip] + frame // self.bin_frames

    def update(self, segments: torch.Tensor, failed: torch.Tensor) -> None:
        """Record the outcome (failed: bool) of episodes that started in ``segments``."""
        if len(segments) == 0:
            return
        total = torch.zeros_like(self.failure).index_add_(0, segments, failed.float())
        count = torch.zeros_like(self.failure).index_add_(0, segments, torch.ones_like(failed, dtype=torch.float))
        seen = count > 0
        rate = total / count.clamp_min(1)
        d = self.decay
        self.failure = torch.where(seen, d * self.failure + (1 - d) * rate, self.failure)
        self.weight = torch.where(seen, d * self.weight + (1 - d), self.weight)

    def summary(self) -> dict[str, float]:
        """``sampler/mean_failure``: the segments' estimated failure rates averaged with equal weight, i.e. the
        estimated failure rate of a uniformly drawn start (comparable across runs and warm starts, unlike the
        logged episodes, which this sampler steers to hard segments); ``sampler/top_decile_share``: the
        sampling probability held by the 10 % most-failing segments (how concentrated the draws are)."""
        top = max(1, len(self.failure) // 10)
        share = self.probabilities().sort(descending=True).values[:top].sum()
        return {"sampler/mean_failure": float(self.estimates().mean()), "sampler/top_decile_share": float(share)}

    def state_dict(self) -> dict:
        return {"failure": self.failure.clone(), "weight": self.weight.clone()}

    def load_state_dict(self, d: dict) -> None:
        """A state of another corpus (other segment count) is ignored, and so is one saved before the bias
        correction (no ``weight``: its values mix failure rates with visit counts); the sampler then starts
        afresh, which the correction makes quick (one visit gives a segment its estimate)."""
        if d["failure"].shape == self.failure.shape and "weight" in d:
            self.failure = d["failure"].to(self.failure.device)
            self.weight = d["weight"].to(self.failure.device)


def resolve_motion_paths(motions: Sequence[str | Path]) -> list[Path]:
    """Expand folders (recursively, ``*.npz``/``*.csv``/``*.pkl``) and files into a sorted list of files."""
    out: list[Path] = []
    for m in motions:
        p = Path(m)
        if p.is_dir():
            out.extend(sorted(q for q in p.rglob("*") if q.suffix.lower() in {".npz", ".csv", ".pkl"}))
        elif p.is_file():
            out.append(p)
        else:
            raise FileNotFoundError(f"motion path not found: {p}")
    if not out:
        raise FileNotFoundError(f"no motion files in {', '.join(map(str, motions))}")
    return out
