"""Table 1: every command mode and the JC references over every held-out clip, batched in the tracking env.

Each episode is one (row, variant, clip): the env restarts at the clip's first frame exactly on the reference
(no RSI noise, no domain randomisation, no pushes, flat ground) and plays the whole clip under the policy. The
episode succeeds when it reaches the clip's end without a fall/deviation termination (the training env's
terminations). Episodes are packed into batches of up to ``batch_size`` envs, longest clips first.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch

from anybody_studio.motion.clip import MotionClip
from anybody_studio.policy import layout as L
from anybody_studio.policy.bundle import Bundle
from anybody_studio.policy.deployed import JointCommandPolicy, KeypointPolicy
from anybody_studio.robot import facts as F
from trainer.config import DomainRandConfig, EnvConfig
from trainer.eval.joint_errors import JointErrorSums
from trainer.eval.metrics import EpisodeResult, Summary, average_variants, poi_tick_errors, summarize, summarize_episode
from trainer.eval.recorder import FirstEpisodeRecorder, first_reasons
from trainer.eval.run_config import BootstrapConfig
from trainer.eval.tables import POLICIES, TEACHER_ROW, TRACKING_ROWS, TrackingRow
from trainer.motion_library import MotionLibrary
from trainer.tracking_env import TrackingEnv

KP5_IDS = list(F.KP5_BODY_IDS)
#: The JC observation's anchor-position goal term (the "privileged" information the w/o row zeroes).
ANCHOR_POS_SLICE = L.GOAL_SLICES["anchor_pos"]


@dataclass(frozen=True, kw_only=True)
class TrackingEvalConfig(BootstrapConfig):
    """How table 1 is run."""


def eval_env_config(num_envs: int, episode_length_s: float, num_threads: int = 0) -> EnvConfig:
    """The tracking env for evaluation: training terminations, exact reference starts, no randomisation."""
    return EnvConfig(
        num_envs=num_envs,
        episode_length_s=episode_length_s,
        rsi_joint_noise=0.0,
        rsi_root_pos_noise=(0.0, 0.0),
        rsi_root_rot_noise=0.0,
        rsi_vel_noise=0.0,
        domain_rand=DomainRandConfig(enabled=False),
        num_threads=num_threads,
    )


@dataclass(frozen=True)
class Episode:
    """What one env plays: a row's variant on a clip, from ``frame`` (the clip's start for table 1)."""

    row: int
    variant: int
    clip: int
    frame: int = 0


@dataclass
class EpisodeRecord:
    """A finished episode with its per-tick POI position error (cm) for the plots and its joint offsets."""

    episode: Episode
    result: EpisodeResult
    pos_err_cm_series: np.ndarray
    joint_errors: JointErrorSums


class Policies:
    """The networks of the rows: KP5 policy, the JC policy (with / without the anchor term) and the teacher when
    given."""

    def __init__(self, kp: Bundle, jc: Bundle | None, device, teacher: Bundle | None = None):
        self.kp = KeypointPolicy.from_bundle(kp, device)
        self.jc = JointCommandPolicy.from_bundle(jc, device) if jc is not None else None
        self.teacher = teacher.build("teacher", device).eval() if teacher is not None else None
        self.teacher_residual = teacher is not None and bool(teacher.metadata.get("residual_actions", True))
        self.action_scale = torch.as_tensor(kp.action_scale, dtype=torch.float32, device=device)
        self.action_offset = torch.as_tensor(kp.action_offset, dtype=torch.float32, device=device)

    @property
    def available(self) -> set[str]:
        """The :data:`~trainer.eval.tables.POLICIES` these networks can run."""
        return {"kp"} | ({"jc", "jc_no_anchor"} if self.jc else set()) | ({"teacher"} if self.teacher else set())

    @torch.inference_mode()
    def actions(self, obs, kind: torch.Tensor, reference_joint_pos: torch.Tensor) -> torch.Tensor:
        """(N, 29) absolute (default-relative) actions; ``kind`` (N,) indexes
        :data:`~trainer.eval.tables.POLICIES` per env (0: KP5, 1: JC, 2: JC with the anchor-position goal term
        zeroed, 3: teacher, whose residual on the reference joints is converted to the absolute action)."""
        out = torch.zeros(kind.shape[0], F.NUM_JOINTS, device=kind.device)
        kp = (kind == 0).nonzero().squeeze(-1)
        if len(kp):
            out[kp] = self.kp(obs["kp_tokens"][kp], obs["kp_visible"][kp], obs["proprio"][kp])[0]
        jc = ((kind == 1) | (kind == 2)).nonzero().squeeze(-1)
        if len(jc):
            jc_obs = obs["jc"][jc].clone()
            jc_obs[kind[jc] == 2, ANCHOR_POS_SLICE] = 0.0
            out[jc] = self.jc(jc_obs)[0]
        te = (kind == 3).nonzero().squeeze(-1)
        if len(te):
            out[te] = self.teacher(obs["actor"][te])
            if self.teacher_residual:
                out[te] += (reference_joint_pos[te] - self.action_offset) / self.action_scale
        return out


def plan_episodes(rows: tuple[TrackingRow, ...], lib: MotionLibrary, available: set[str]) -> list[Episode]:
    """Every (row, variant, clip) whose policy is ``available``, longest clips first (so a batch's envs finish
    together)."""
    order = sorted(range(lib.num_clips), key=lambda c: (-int(lib.length[c]), lib.names[c]))
    out = []
    for c in order:
        for r, row in enumerate(rows):
            if row.policy in available:
                out.extend(Episode(r, v, c) for v in range(len(row.variants)))
    return out


def run_batch(
    env: TrackingEnv, policies: Policies, rows: tuple[TrackingRow, ...], episodes: list[Episode]
) -> list[EpisodeRecord]:
    """Play ``episodes`` (at most ``env.num_envs``; the rest of the envs repeat the last one, discarded)."""
    n = env.num_envs
    padded = episodes + [episodes[-1]] * (n - len(episodes))
    dev = env.device
    kind = torch.tensor([POLICIES.index(rows[e.row].policy) for e in padded], device=dev)
    env.kp_visible = torch.tensor([rows[e.row].variants[e.variant][1] for e in padded], device=dev)
    poi = np.array([rows[e.row].poi(e.variant) for e in padded], bool)
    clip = torch.tensor([e.clip for e in padded], device=dev)
    obs = env.restart(clip, torch.tensor([e.frame for e in padded], device=dev))
    rec = FirstEpisodeRecorder(n)
    while not rec.all_done:
        action = policies.actions(obs, kind, env.reference().joint_pos)
        obs, _, done, extras = env.step(action, targets=policies.action_offset + policies.action_scale * action)
        st, ref = extras["state"], extras["reference"]
        pos, vel = poi_tick_errors(
            st.body_pos_w[:, KP5_IDS].cpu().numpy(),
            st.body_lin_vel_w[:, KP5_IDS].cpu().numpy(),
            ref.body_pos_w[:, KP5_IDS].cpu().numpy(),
            ref.body_lin_vel_w[:, KP5_IDS].cpu().numpy(),
            poi,
        )
        rec.record(pos=pos, vel=vel, joint=(st.joint_pos - ref.joint_pos).cpu().numpy())
        done_np = done.bool().cpu().numpy()
        terminated = done_np & ~extras["time_outs"].cpu().numpy()
        rec.end(done_np, terminated, first_reasons(extras["termination"], n))
    out = []
    for i, e in enumerate(episodes):
        pos, vel = rec.series(i, "pos"), rec.series(i, "vel")
        result = summarize_episode(pos, vel, bool(rec.terminated[i]), rec.reason[i])
        out.append(EpisodeRecord(e, result, 100.0 * pos, JointErrorSums.of_series(rec.series(i, "joint"))))
    return out


@dataclass
class RowResult:
    """A table-1 row's numbers: overall, per motion family and per variant."""

    row: TrackingRow
    overall: Summary | None
    """None when the row was not run (no JC policy / no teacher)."""
    by_family: dict[str, Summary]
    by_variant: dict[str, Summary]
    joint_errors: JointErrorSums | None = None
    """The row's episodes' joint offsets, pooled over their ticks."""


@dataclass
class TrackingResults:
    rows: list[RowResult]
    episodes: list[EpisodeRecord]
    clips: list[str]
    families: list[str]
    seconds: float


def _summaries(
    row: TrackingRow, recs: list[EpisodeRecord], families: list[str], cfg: TrackingEvalConfig, rng
) -> RowResult:
    by_clip: dict[int, dict[int, EpisodeResult]] = {}
    for r in recs:
        by_clip.setdefault(r.episode.clip, {})[r.episode.variant] = r.result
    clips = sorted(by_clip)
    per_variant = [[by_clip[c][v] for c in clips] for v in range(len(row.variants))]
    merged = average_variants(per_variant)

    def summary(idx: list[int]) -> Summary:
        cols = list(zip(*[merged[i] for i in idx], strict=True)) if idx else ([], [], [])
        return summarize(*cols, rng=rng, resamples=cfg.bootstrap, level=cfg.ci_level)

    by_family = {}
    for fam in sorted({families[c] for c in clips}):
        by_family[fam] = summary([i for i, c in enumerate(clips) if families[c] == fam])
    by_variant = {}
    if len(row.variants) > 1:
        for v, (name, _) in enumerate(row.variants):
            eps = per_variant[v]
            by_variant[name] = summarize(
                [e.success for e in eps], [e.pos_err_cm for e in eps], [e.vel_err for e in eps],
                rng=rng, resamples=cfg.bootstrap, level=cfg.ci_level,
            )  # fmt: skip
    joints = JointErrorSums.pooled([r.joint_errors for r in recs])
    return RowResult(row, summary(list(range(len(clips)))), by_family, by_variant, joints)


def evaluate_tracking(
    kp_bundle: Bundle,
    clips: list[MotionClip],
    jc_bundle: Bundle | None = None,
    cfg: TrackingEvalConfig = TrackingEvalConfig(),
    rows: tuple[TrackingRow, ...] = TRACKING_ROWS,
    progress=None,
    teacher_bundle: Bundle | None = None,
) -> TrackingResults:
    """Run table 1 (and the teacher's row after it when ``teacher_bundle`` is given). ``progress(done_episodes,
    total)`` is called after each batch."""
    t0 = time.time()
    lib = MotionLibrary(clips, device=cfg.device)
    policies = Policies(kp_bundle, jc_bundle, cfg.device, teacher_bundle)
    if teacher_bundle is not None:
        rows = (*rows, TEACHER_ROW)
    episodes = plan_episodes(rows, lib, policies.available)
    num_envs = min(cfg.batch_size, len(episodes))
    longest_s = float(lib.length.max()) * F.CONTROL_DT + 1.0
    env_cfg = eval_env_config(num_envs, longest_s, cfg.num_threads)
    env = TrackingEnv(env_cfg, lib, seed=cfg.seed, device=cfg.device)
    records: list[EpisodeRecord] = []
    try:
        for start in range(0, len(episodes), num_envs):
            records += run_batch(env, policies, rows, episodes[start : start + num_envs])
            if progress is not None:
                progress(len(records), len(episodes))
    finally:
        env.close()
    rng = np.random.default_rng(cfg.seed)
    results = []
    for r, row in enumerate(rows):
        recs = [x for x in records if x.episode.row == r]
        if not recs:
            results.append(RowResult(row, None, {}, {}))
            continue
        results.append(_summaries(row, recs, lib.families, cfg, rng))
    return TrackingResults(results, records, list(lib.names), list(lib.families), time.time() - t0)
