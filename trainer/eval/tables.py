"""The rows of the paper's tables 1 and 2 and the paper's numbers beside them (anybody_paper.tex)."""

from __future__ import annotations

from dataclasses import dataclass

from anybody_studio.editor.mask_modes import FIXED_MASK_MODES
from anybody_studio.robot import facts as F

#: Policies a table-1 row runs: the KP5 encoder, the JC encoder with / without the anchor-position goal term, or
#: the stage-1a teacher (an extra row, not in the paper: the ceiling its students are distilled from).
POLICIES = ("kp", "jc", "jc_no_anchor", "teacher")
ALL_KP5 = tuple(True for _ in F.KP5)


@dataclass(frozen=True)
class PaperTracking:
    """One row of the paper's table 1."""

    success_rate: float
    """SR (%)."""
    pos_err_cm: float
    """POI position error (cm)."""
    vel_err: float
    """POI velocity error (m/s)."""


@dataclass(frozen=True)
class TrackingRow:
    """A table-1 row: a policy under one or more keypoint masks whose results are averaged per clip."""

    key: str
    label: str
    points: str
    """The "# Points" column."""
    policy: str
    """One of :data:`POLICIES`."""
    variants: tuple[tuple[str, tuple[bool, ...]], ...]
    """(name, KP5 visibility) per variant; the row averages its variants clip by clip (single wrist: L and R)."""
    paper: PaperTracking | None
    """None for a row the paper does not have."""

    def poi(self, variant: int) -> tuple[bool, ...]:
        """The bodies whose errors count: the commanded keypoints (all five KP5 bodies for JC rows)."""
        return self.variants[variant][1] if self.policy == "kp" else ALL_KP5


def _mode(name: str) -> tuple[str, tuple[bool, ...]]:
    return name, FIXED_MASK_MODES[name]


#: Table 1 of the paper, in its order.
TRACKING_ROWS: tuple[TrackingRow, ...] = (
    TrackingRow("full", "Full Body", "5", "kp", (_mode("full"),), PaperTracking(97.6, 10.90, 0.301)),
    TrackingRow("upper", "Upper Body (Wrists + Torso)", "3", "kp", (_mode("vr"),), PaperTracking(94.8, 9.48, 0.284)),
    TrackingRow("wrists", "Wrists Only", "2", "kp", (_mode("both-wrists"),), PaperTracking(94.3, 10.41, 0.325)),
    TrackingRow(
        "single_wrist",
        "Single Wrist (L/R)",
        "1",
        "kp",
        (_mode("left-wrist"), _mode("right-wrist")),
        PaperTracking(93.7, 10.79, 0.335),
    ),
    TrackingRow("torso", "Torso Only", "1", "kp", (_mode("torso"),), PaperTracking(94.3, 8.34, 0.216)),
    TrackingRow("ankles", "Ankles Only", "2", "kp", (_mode("both-ankles"),), PaperTracking(95.4, 13.39, 0.351)),
    TrackingRow(
        "jc_privileged",
        "Joint Command w/ Privileged Info",
        "--",
        "jc",
        (("jc", ALL_KP5),),
        PaperTracking(99.3, 8.31, 0.225),
    ),
    TrackingRow(
        "jc_no_privileged",
        "Joint Command w/o Privileged Info",
        "--",
        "jc_no_anchor",
        (("jc_no_anchor", ALL_KP5),),
        PaperTracking(99.1, 16.98, 0.378),
    ),
)

#: Run after table 1's rows when a teacher bundle is given: the privileged teacher on the same clips.
TEACHER_ROW = TrackingRow(
    "teacher", "Teacher (stage 1a; not in the paper)", "--", "teacher", (("teacher", ALL_KP5),), None
)


def select_rows(keys: tuple[str, ...], with_teacher: bool) -> tuple[TrackingRow, ...]:
    """Table 1's rows with these keys, in the table's order (all for no keys); the teacher row is added by
    :func:`~trainer.eval.tracking.evaluate_tracking` when its bundle is given. Unknown keys, or the teacher's
    without a teacher bundle, are a ValueError."""
    known = [r.key for r in TRACKING_ROWS] + [TEACHER_ROW.key]
    unknown = [k for k in keys if k not in known]
    if unknown:
        raise ValueError(f"unknown row(s) {', '.join(unknown)}; the rows are {', '.join(known)}")
    if TEACHER_ROW.key in keys and not with_teacher:
        raise ValueError("the teacher row needs --teacher BUNDLE")
    return tuple(r for r in TRACKING_ROWS if not keys or r.key in keys)


@dataclass(frozen=True)
class TaskRow:
    """A table-2 row: a task (and obstacle family) with the paper's success rates w/o and w/ stage 3."""

    key: str
    label: str
    task: str
    """The stage-3 task name (bundle ``task``): ``reach`` or ``writing``."""
    family: str | None
    """Obstacle scene family for reach rows."""
    paper_without: float
    """SR (%) of the frozen stage-2 controller."""
    paper_with: float
    """SR (%) after latent-space PPO."""


#: Table 2 of the paper, in its order.
TASK_ROWS: tuple[TaskRow, ...] = (
    TaskRow("reach_open", "Obstacle-reach: Open", "reach", "open", 54.68, 97.09),
    TaskRow("reach_barrier", "Obstacle-reach: Barrier", "reach", "barrier", 10.49, 96.04),
    TaskRow("reach_low_clearance", "Obstacle-reach: Low-clearance", "reach", "low-clearance", 44.36, 99.47),
    TaskRow("reach_container", "Obstacle-reach: Container", "reach", "container", 3.04, 95.56),
    TaskRow("writing", "Wrist-writing", "writing", None, 0.00, 97.87),
)


def select_task_rows(keys: tuple[str, ...]) -> tuple[TaskRow, ...]:
    """Table 2's rows named by key (``reach_open``, ..., ``writing``) or by task (``reach``: its four rows), in the
    table's order (all for no keys); an unknown name is a ValueError."""
    known = [r.key for r in TASK_ROWS] + sorted({r.task for r in TASK_ROWS})
    unknown = [k for k in keys if k not in known]
    if unknown:
        raise ValueError(f"unknown task row(s) {', '.join(unknown)}; the rows are {', '.join(known)}")
    return tuple(r for r in TASK_ROWS if not keys or r.key in keys or r.task in keys)
