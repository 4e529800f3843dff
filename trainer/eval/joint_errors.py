"""Joint-angle errors of evaluated episodes (not in the paper's tables): where a policy's posture leaves the
reference's even when the tracked points follow it (a hip or waist twisted about a straight limb, a rolled
wrist).

Per joint, over every tick the episodes lived (finite ticks only): the mean signed offset ``q - q_ref`` (rad)
and the RMS offset. A row pools its episodes' ticks; its overall RMS is over ticks and joints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from anybody_studio.robot import facts as F


@dataclass(frozen=True)
class JointErrorSums:
    """Running sums of one or more episodes' per-tick joint offsets."""

    total: np.ndarray
    """(29,) sum of ``q - q_ref`` over the ticks (rad)."""
    squares: np.ndarray
    """(29,) sum of ``(q - q_ref)^2``."""
    ticks: int

    @classmethod
    def of_series(cls, offsets: np.ndarray) -> JointErrorSums:
        """From an episode's (T, 29) offsets; non-finite ticks are skipped."""
        offsets = np.asarray(offsets, float)
        if offsets.ndim != 2 or offsets.shape[1] != F.NUM_JOINTS:
            raise ValueError(f"need (ticks, {F.NUM_JOINTS}) joint offsets, got {offsets.shape}")
        ok = np.isfinite(offsets).all(-1)
        kept = offsets[ok]
        return cls(kept.sum(0), np.square(kept).sum(0), int(ok.sum()))

    @classmethod
    def pooled(cls, parts: list[JointErrorSums]) -> JointErrorSums:
        zero = np.zeros(F.NUM_JOINTS)
        return cls(
            sum((p.total for p in parts), zero), sum((p.squares for p in parts), zero), sum(p.ticks for p in parts)
        )

    def mean(self) -> np.ndarray:
        return self.total / max(self.ticks, 1)

    def rms(self) -> np.ndarray:
        return np.sqrt(self.squares / max(self.ticks, 1))

    def overall_rms(self) -> float:
        return float(np.sqrt(self.squares.sum() / max(self.ticks * F.NUM_JOINTS, 1)))

    def to_dict(self) -> dict:
        mean, rms = self.mean(), self.rms()
        return {
            "rms_rad": self.overall_rms(),
            "ticks": self.ticks,
            "per_joint": {
                n: {"mean": float(m), "rms": float(r)} for n, m, r in zip(F.JOINT_NAMES, mean, rms, strict=True)
            },
        }

    def worst(self, count: int = 3) -> list[tuple[str, float, float]]:
        """The ``count`` joints of largest RMS offset: (name, mean, rms)."""
        mean, rms = self.mean(), self.rms()
        order = np.argsort(-rms, kind="stable")[:count]
        return [(F.JOINT_NAMES[i], float(mean[i]), float(rms[i])) for i in order]


def joint_error_markdown(rows: list[tuple[str, JointErrorSums]]) -> list[str]:
    """A report section: per row the RMS over joints and its three worst joints (mean offset / RMS)."""
    out = [
        "## Joint-angle error (not in the paper)",
        "",
        "RMS of `q - q_ref` over the ticks lived and the 29 joints; the three joints of largest RMS with their "
        "mean signed offset (a steady twist) / RMS. Definitions: docs/evaluation.md.",
        "",
        "| Command mode | RMS rad | worst joints: mean / RMS rad |",
        "|---|---|---|",
    ]
    for label, sums in rows:
        worst = ", ".join(f"{n.removesuffix('_joint')} {m:+.2f} / {r:.2f}" for n, m, r in sums.worst())
        out.append(f"| {label} | {sums.overall_rms():.3f} | {worst} |")
    return out + [""]
