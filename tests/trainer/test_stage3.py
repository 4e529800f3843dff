import json

import numpy as np
import pytest
import torch

from anybody_studio.policy.bundle import load_bundle, make_untrained_bundle
from anybody_studio.policy.corrector import ResidualCorrector
from anybody_studio.policy.networks import unit
from anybody_studio.robot import facts as F
from anybody_studio.sim.state import RobotState
from trainer.cli import main
from trainer.config import train_config
from trainer.stage3_policy import LATENT_GROUP, LatentPolicy, pack_policy_obs, unpack_policy_obs
from trainer.tasks import make_task
from trainer.tasks.base import KeypointTaskEnv
from trainer.tasks.reach import box_penetration
from trainer.tasks.strokes import ALPHABET, GLYPHS, word_path


def test_alphabet_covers_letters_and_digits():
    assert set("ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789") <= set(ALPHABET)
    assert all(len(GLYPHS[c]) >= 1 for c in ALPHABET)


@pytest.mark.parametrize("word", ["A", "HELLO", "G1", "XYZ09"])
def test_word_path_is_continuous_and_inside_the_box(word):
    path, writing = word_path(word, height=0.15, width=0.4)
    assert path.shape[1] == 2 and len(path) == len(writing)
    assert path.min() >= -1e-9
    assert path[:, 1].max() <= 0.15 + 1e-9 and path[:, 0].max() <= 0.4 + 1e-9
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert steps.max() < 0.4  # consecutive points never jump across the board
    assert writing.sum() >= len(word)  # every glyph draws at least one segment
    with pytest.raises(ValueError):
        word_path("a~", 0.1)


def test_box_penetration_on_constructed_poses():
    centers = torch.tensor([[[0.5, 0.0, 1.0], [2.0, 0.0, 0.0]]])
    half = torch.tensor([[[0.1, 0.1, 0.1], [0.1, 0.1, 0.1]]])
    valid = torch.tensor([[True, False]])
    points = torch.tensor([[[0.5, 0.0, 1.0], [0.65, 0.0, 1.0], [0.5, 0.0, 1.5], [2.0, 0.0, 0.0]]])
    d = box_penetration(points, centers, half, valid)
    assert d[0, 0, 0] == pytest.approx(0.1)  # centre: the shortest way out is 10 cm
    assert d[0, 1, 0] == 0  # outside along x
    assert d[0, 2, 0] == 0  # above the box
    assert d[0, 3, 1] == 0  # inside an invalid (empty) slot: ignored
    d = box_penetration(points, centers, half, valid, radius=0.06)
    assert d[0, 1, 0] == pytest.approx(0.01, abs=1e-6)  # a 6 cm sphere 15 cm from the centre touches by 1 cm


def test_policy_observation_packing_round_trips():
    tokens = torch.randn(3, 5, 45)
    visible = torch.tensor([[True, False, True, False, False]] * 3)
    tokens[~visible] = torch.nan
    proprio, boxes = torch.randn(3, 450), torch.randn(3, 5, 7)
    t, v, p, b = unpack_policy_obs(pack_policy_obs(tokens, visible, proprio, boxes))
    assert torch.equal(v, visible) and torch.equal(p, proprio) and torch.equal(b, boxes)
    assert torch.equal(t[visible], tokens[visible]) and torch.isnan(t[~visible]).all()


@pytest.mark.parametrize("task", ["locomotion", "writing", "reach"])
def test_zero_correction_reproduces_the_stage2_policy(task):
    kp5 = make_untrained_bundle("tiny", "kp5", seed=1)
    enc, dec = kp5.build("kp_encoder").eval(), kp5.build("decoder").eval()
    corrector = ResidualCorrector(kp5.config)
    torch.nn.init.zeros_(corrector.out.weight)  # dz = 0 exactly
    policy = LatentPolicy(enc, corrector)
    cfg = train_config("tiny").env
    env = KeypointTaskEnv(cfg, make_task(task), dec, seed=0)
    obs = env.get_observations()
    with torch.no_grad():
        z = policy(obs)
        ours = env.decode(z)
        expected = dec(enc(env.obs.kp_tokens, env.obs.kp_visible, env.obs.proprio), env.obs.proprio)
    torch.testing.assert_close(ours, expected, rtol=1e-5, atol=1e-6)
    vis = env.obs.kp_visible[0].tolist()
    assert vis == {"locomotion": [True] + [False] * 4, "writing": [False, False, True, False, False],
                   "reach": [False, False, True, False, False]}[task]  # fmt: skip
    env.close()


def test_writing_targets_follow_the_word_on_the_board():
    cfg = train_config("tiny").env
    task = make_task("writing")
    kp5 = make_untrained_bundle("tiny", "kp5")
    env = KeypointTaskEnv(cfg, task, kp5.build("decoder"), seed=3)
    t = torch.linspace(0, 5, 200)[None].expand(env.num_envs, -1)
    target = task.wrist_target(t)
    steps = (target[:, 1:] - target[:, :-1]).norm(dim=-1)
    assert (steps <= task.speed[:, None] * (5 / 199) + 1e-5).all()  # continuous, at most the path speed
    torso = env.state.body_pos_w[:, F.body_index(F.ANCHOR_BODY)]
    board = target[:, -1]  # after 5 s the target is on the board (or at the word's end)
    assert ((board - torso).norm(dim=-1) < 0.8).all()
    env.close()


def test_fallen_robot_terminates_and_states_are_finite():
    cfg = train_config("tiny").env
    kp5 = make_untrained_bundle("tiny", "kp5")
    env = KeypointTaskEnv(cfg, make_task("locomotion"), kp5.build("decoder"), seed=0)
    s = env.state.clone()
    s.body_pos_w[0, :, 2] -= 0.5
    assert env._fallen(s).tolist()[0] is True and env._fallen(env.state).tolist()[1] is False
    assert isinstance(env.state, RobotState)
    env.close()


def test_tiny_pipeline_writes_every_bundle(pipeline_run):
    stages = {"teacher": ("teacher", 2), "jc": ("jc", 3), "kp5": ("kp5", 5)}
    for d, (stage, iterations) in stages.items():
        b = load_bundle(pipeline_run / d / "final.pt")
        assert (b.stage, b.iteration) == (stage, iterations)
    for task in ("locomotion", "writing", "reach"):
        b = load_bundle(pipeline_run / f"stage3-{task}" / "final.pt")
        assert b.stage == "residual" and b.task == task and b.has("corrector") and b.iteration == 2
        st = json.loads((pipeline_run / f"stage3-{task}" / "status.json").read_text())
        assert st["state"] == "finished"


def test_pipeline_resume_skips_finished_stages(pipeline_run, small_corpus, capsys):
    mtimes = {p: p.stat().st_mtime for p in pipeline_run.glob("*/final.pt")}
    assert main(["pipeline", "--preset", "tiny", "--motions", str(small_corpus), "--out", str(pipeline_run)]) == 0
    out = capsys.readouterr().out
    assert out.count("skipped") == 6
    assert {p: p.stat().st_mtime for p in pipeline_run.glob("*/final.pt")} == mtimes


def test_fixed_schedule_keeps_the_actor_and_critic_rates():
    from trainer.distributed import DistInfo
    from trainer.stage3 import Stage3

    kp5 = make_untrained_bundle("tiny", "kp5", seed=1)
    cfg = train_config("tiny").replace(
        stage3_lr_schedule="fixed", stage3_lr=3e-4, stage3_critic_lr=2e-3, stage3_critic_warmup=1
    )
    stage = Stage3(cfg, kp5, "reach", 0, "cpu", DistInfo(), {})
    groups = stage.alg.optimizer.param_groups
    assert {id(p) for p in groups[0]["params"]} == {id(p) for p in stage.corrector.parameters()}
    assert {id(p) for p in groups[1]["params"]} == {id(p) for p in stage.alg.critic.parameters()}
    before = {k: v.clone() for k, v in stage.corrector.state_dict().items()}
    metrics = [stage.iterate() for _ in range(3)]
    assert [g["lr"] for g in stage.alg.optimizer.param_groups] == [3e-4, 2e-3]
    assert all(m["policy/lr"] == 3e-4 for m in metrics)
    assert any(not torch.equal(before[k], v) for k, v in stage.corrector.state_dict().items())  # it trained
    stage.close()


def test_an_unknown_stage3_schedule_is_refused():
    from trainer.distributed import DistInfo
    from trainer.stage3 import Stage3

    with pytest.raises(ValueError, match="adaptive"):
        Stage3(train_config("tiny").replace(stage3_lr_schedule="cosine"), make_untrained_bundle("tiny", "kp5"),
               "reach", 0, "cpu", DistInfo(), {})  # fmt: skip


def test_staggered_first_episodes_leave_lock_step():
    cfg = train_config("tiny").env
    decoder = make_untrained_bundle("tiny", "kp5").build("decoder")
    plain = KeypointTaskEnv(cfg, make_task("reach"), decoder, seed=0)
    assert (plain.episode_length_buf == 0).all()
    env = KeypointTaskEnv(cfg, make_task("reach"), decoder, seed=0, stagger_first_episodes=True)
    lengths = env.episode_length_buf
    assert lengths.unique().numel() > 1 and (lengths >= 0).all() and (lengths < env.max_episode_length).all()
    longest = int(lengths.max())
    z = torch.nn.functional.normalize(torch.randn(env.num_envs, env.num_actions), dim=-1)
    for _ in range(env.max_episode_length - longest):
        _, _, dones, extras = env.step(z)
        if dones.any():
            break
    assert dones.any()  # the most advanced env's first episode ends early (time-out or fall)
    steps = env.max_episode_length - longest if not extras["episodes"]["failed"].any() else None
    if steps is not None:  # a time-out: the reported length counts the steps it ran, not the clock's offset
        assert (extras["episodes"]["length"] <= steps).all()
    plain.close()
    env.close()


def test_prior_kl_measures_the_shift_from_the_encoders_latent():
    kp5 = make_untrained_bundle("tiny", "kp5", seed=1)
    cfg = train_config("tiny").env
    env = KeypointTaskEnv(cfg, make_task("writing"), kp5.build("decoder"), seed=0)
    corrector = ResidualCorrector(kp5.config)
    torch.nn.init.zeros_(corrector.out.weight)
    policy = LatentPolicy(kp5.build("kp_encoder").eval(), corrector)
    obs = env.get_observations()
    with torch.no_grad():
        policy(obs)
        assert torch.allclose(policy.prior_kl(), torch.zeros(env.num_envs), atol=1e-10)  # dz = 0: on the prior
        corrector.out.bias.fill_(0.5)
        mean = policy(obs)
        std = policy.output_std
        prior = unit(policy._z_enc)  # normalize(z_enc + 0)
        expected = (((mean - prior) / std) ** 2).sum(-1) / 2
        assert (policy.prior_kl() > 1).all()
        torch.testing.assert_close(policy.prior_kl(), expected)
    env.close()


def _shifted_stage3(prior_kl: float):
    from trainer.distributed import DistInfo
    from trainer.stage3 import Stage3

    torch.manual_seed(0)
    kp5 = make_untrained_bundle("tiny", "kp5", seed=1)
    cfg = train_config("tiny").replace(
        stage3_lr_schedule="fixed", stage3_lr=2e-2, stage3_critic_warmup=0, stage3_prior_kl=prior_kl
    )
    stage = Stage3(cfg, kp5, "writing", 0, "cpu", DistInfo(), {})
    with torch.no_grad():
        stage.corrector.out.bias.fill_(0.1)  # a policy already pushed off its prior
    return stage


def _mean_prior_kl(stage) -> float:
    with torch.no_grad():
        stage.actor(stage.obs)
        return float(stage.actor.prior_kl().mean())


def test_the_prior_kl_term_pulls_the_corrector_back():
    pulled, free = _shifted_stage3(10.0), _shifted_stage3(0.0)
    start = _mean_prior_kl(pulled)
    assert start == pytest.approx(_mean_prior_kl(free))
    for stage in (pulled, free):
        for _ in range(2):
            stage.iterate()
    assert _mean_prior_kl(pulled) < 0.5 * start  # the term reaches PPO's loss and wins over the noise
    assert _mean_prior_kl(pulled) < _mean_prior_kl(free)
    assert "loss/prior_kl" not in free.iterate() and pulled.iterate()["loss/prior_kl"] > 0
    pulled.close()
    free.close()


def test_the_update_reads_the_encoders_latent_from_the_rollout():
    """The frozen encoder runs once per env step; PPO's epochs reuse the latent stored with the rollout."""
    stage = _shifted_stage3(0.0)
    calls = []
    stage.kp_encoder.register_forward_hook(lambda *_: calls.append(1))
    stage.iterate()
    assert len(calls) == stage.cfg.ppo.num_steps_per_env  # none in the update's epochs and minibatches
    stored = stage.alg.storage.observations.flatten(0, 1)
    tokens, visible, proprio, _ = unpack_policy_obs(stored["policy"])
    with torch.no_grad():
        torch.testing.assert_close(stored[LATENT_GROUP], stage.kp_encoder(tokens, visible, proprio))
    stage.close()


def test_a_value_net_rate_of_its_own_needs_the_fixed_schedule():
    from trainer.distributed import DistInfo
    from trainer.stage3 import Stage3

    cfg = train_config("tiny").replace(stage3_lr_schedule="adaptive", stage3_critic_lr=1e-3)
    with pytest.raises(ValueError, match="fixed lr schedule"):
        Stage3(cfg, make_untrained_bundle("tiny", "kp5"), "reach", 0, "cpu", DistInfo(), {})
