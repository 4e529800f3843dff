"""The reference clock of each env: which clip frame is the reference at an episode tick.

Normally frame = start + tick. A *hold* stops the clock for a while at a quasi-static frame, then lets the clip
go on where it stopped: what a studio user makes when they drag a keypoint and let go (the keypoint window's
future goes still while its past still shows the motion). With ``fraction`` > 0, that share of the sampled
episodes holds once, after ``after_s`` for ``duration_s`` (both drawn uniformly). A hold due on a frame that is
not quasi-static (see :meth:`trainer.motion_library.MotionLibrary.quasi_static_rows`) waits for the next one
that is, so the robot is never asked to freeze mid-stride.

    frame(tick) = start + tick - clamp(tick - t0, 0, H)
"""

from __future__ import annotations

import torch


class ReferenceClock:
    """Per-env start frame and (optional) hold ``[t0, t0 + H)`` in episode ticks."""

    def __init__(
        self,
        num_envs: int,
        holdable_rows: torch.Tensor,
        dt: float,
        generator: torch.Generator,
        fraction: float = 0.0,
        after_s: tuple[float, float] = (0.5, 3.0),
        duration_s: tuple[float, float] = (1.0, 4.0),
    ):
        if not 0.0 <= fraction <= 1.0:
            raise ValueError(f"the hold fraction must be in [0, 1], got {fraction}")
        for name, (lo, hi) in (("after", after_s), ("duration", duration_s)):
            if not 0.0 <= lo <= hi:
                raise ValueError(f"the hold {name} range must satisfy 0 <= low <= high, got ({lo}, {hi})")
        device = holdable_rows.device
        self.holdable_rows = holdable_rows
        self.fraction, self.generator = fraction, generator
        self._after = (max(1, round(after_s[0] / dt)), max(1, round(after_s[1] / dt)))
        self._duration = (round(duration_s[0] / dt), round(duration_s[1] / dt))
        self.start = torch.zeros(num_envs, dtype=torch.long, device=device)
        self.t0 = torch.zeros(num_envs, dtype=torch.long, device=device)
        self.length = torch.zeros(num_envs, dtype=torch.long, device=device)
        """Hold length in ticks (0: no hold)."""

    @property
    def enabled(self) -> bool:
        """Episodes may hold (``fraction`` > 0); when not, no step pays for holds (no device syncs)."""
        return self.fraction > 0

    def _uniform_ticks(self, bounds: tuple[int, int], n: int) -> torch.Tensor:
        lo, hi = bounds
        return torch.randint(lo, hi + 1, (n,), generator=self.generator, device=self.start.device)

    def reset(self, ids: torch.Tensor, start: torch.Tensor, draw_holds: bool) -> None:
        """New episodes of ``ids`` starting at clip frames ``start``; ``draw_holds`` False gives no holds."""
        self.start[ids] = start
        self.t0[ids], self.length[ids] = 0, 0
        n = len(ids)
        if not (draw_holds and self.enabled and n):
            return  # no draws: runs without holds keep their random streams
        hold = torch.rand(n, generator=self.generator, device=self.start.device) < self.fraction
        self.t0[ids] = self._uniform_ticks(self._after, n)
        self.length[ids] = torch.where(hold, self._uniform_ticks(self._duration, n), 0)

    def frame_at(self, tick: torch.Tensor) -> torch.Tensor:
        """Clip frames at episode ticks ``tick`` ((N,) or (N, K)); negative ticks reach before the start."""
        if tick.dim() == 2:
            start, t0, length = self.start[:, None], self.t0[:, None], self.length[:, None]
        else:
            start, t0, length = self.start, self.t0, self.length
        return start + tick - torch.minimum((tick - t0).clamp_min(0), length)

    def enter(self, tick: torch.Tensor, rows_of) -> torch.Tensor:
        """Move to episode ``tick`` (N,): a hold due now on a frame that is not quasi-static is put off by a tick.
        ``rows_of(frames)`` maps clip frames to library rows. Returns the clip frames at ``tick``."""
        due = (self.length > 0) & (tick == self.t0)
        if self.enabled and due.any():
            still = self.holdable_rows[rows_of(self.start + self.t0)]
            self.t0 = torch.where(due & ~still, self.t0 + 1, self.t0)
        return self.frame_at(tick)

    def holding(self, tick: torch.Tensor) -> torch.Tensor:
        """(N,) bool: the reference stands still at ``tick`` (its velocities are zero)."""
        return (self.length > 0) & (tick >= self.t0) & (tick < self.t0 + self.length)
