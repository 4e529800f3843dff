"""Table 2 harness on the stage-3 task envs with tiny untrained bundles."""

import json

import pytest

from anybody_studio.policy.bundle import make_untrained_bundle, save_bundle
from trainer.eval.cli import main
from trainer.eval.tables import TASK_ROWS, select_task_rows
from trainer.eval.task_metrics import TaskEpisode
from trainer.eval.task_report import tasks_markdown
from trainer.eval.tasks import (
    TaskCell,
    TaskEvalConfig,
    TaskResults,
    TaskRowResult,
    configure_for_eval,
    evaluate_tasks,
    task_env_config,
)
from trainer.tasks import make_task
from trainer.tasks.base import KeypointTaskEnv

BOXES_PER_FAMILY = {"open": 0, "barrier": 1, "low-clearance": 1, "container": 5}


def _residual(task: str, seed: int = 4):
    b = make_untrained_bundle("tiny", "residual", seed=seed)
    b.task = task
    return b


@pytest.fixture(scope="module")
def stage3_bundles(tmp_path_factory):
    d = tmp_path_factory.mktemp("s3")
    return {t: save_bundle(_residual(t), d / f"{t}.pt") for t in ("reach", "writing", "locomotion")}


def test_a_reach_row_pins_its_scene_family():
    decoder = make_untrained_bundle("tiny", "kp5").build("decoder")
    for row in (r for r in TASK_ROWS if r.task == "reach"):
        env = KeypointTaskEnv(task_env_config(3, num_threads=1), make_task("reach"), decoder, seed=0)
        try:
            configure_for_eval(env.task, row)
            env.restart()
            assert env.task.families == (row.family,) and (env.task.family == 0).all()
            assert (env.task.valid.sum(-1) == BOXES_PER_FAMILY[row.family]).all(), row.family
        finally:
            env.close()


def test_same_seed_same_task_numbers_and_every_policy_sees_the_same_episodes():
    kp = make_untrained_bundle("tiny", "kp5", seed=3)
    cfg = TaskEvalConfig(episodes=2, seed=11, num_threads=1, bootstrap=50)
    rows = (TASK_ROWS[-1],)
    a = evaluate_tasks(kp, [("w", _residual("writing"))], cfg, rows=rows)
    b = evaluate_tasks(kp, [("w", _residual("writing"))], cfg, rows=rows)
    for col in ("without_rl", "with_rl"):
        assert a.rows[0].cells[col].episodes == b.rows[0].cells[col].episodes
    # the corrector starts at dz ~ 0, so on the same episodes the two policies nearly agree
    without, with_rl = (a.rows[0].cells[c].episodes for c in ("without_rl", "with_rl"))
    for e0, e1 in zip(without, with_rl, strict=True):
        assert e0.final_err_cm == pytest.approx(e1.final_err_cm, abs=2.0)


def test_tiny_bundles_produce_a_complete_table_2(tiny_kp5_bundle, stage3_bundles, tmp_path):
    out = tmp_path / "t2"
    args = ["tasks", "--checkpoint", str(tiny_kp5_bundle), "--out", str(out), "--episodes", "2", "--num-threads", "1",
            "--bootstrap", "50", "--stage3", str(stage3_bundles["reach"]), str(stage3_bundles["writing"])]  # fmt: skip
    assert main(args) == 0
    data = json.loads((out / "tasks.json").read_text())
    assert [r["key"] for r in data["rows"]] == [r.key for r in TASK_ROWS]
    for row in data["rows"]:
        for col in ("without_rl", "with_rl"):
            cell = row["ours"][col]
            assert cell["episodes"] == 2 and 0.0 <= cell["success_rate"] <= 100.0, (row["key"], col)
            assert len(cell["per_episode"]) == 2
        assert row["paper"]["with_rl"] > 95.0
    md = (out / "tasks.md").read_text()
    for row in TASK_ROWS:
        assert f"| {row.label} |" in md
    assert "not run" not in md
    assert (out / "tasks_success.png").read_bytes()[:4] == b"\x89PNG"


def test_without_stage3_bundles_the_with_column_is_not_run(tiny_kp5_bundle, tmp_path):
    kp = make_untrained_bundle("tiny", "kp5", seed=3)
    res = evaluate_tasks(kp, [], TaskEvalConfig(episodes=1, num_threads=1, bootstrap=20), rows=(TASK_ROWS[0],))
    assert res.rows[0].cells["with_rl"] is None and res.rows[0].cells["without_rl"].episodes


def test_bad_stage3_bundles_fail_with_a_reason(tiny_kp5_bundle, stage3_bundles, tmp_path, capsys):
    base = ["tasks", "--checkpoint", str(tiny_kp5_bundle), "--out", str(tmp_path / "o"), "--episodes", "1"]
    assert main([*base, "--stage3", str(stage3_bundles["locomotion"])]) == 2
    assert "table 2 has reach, writing" in capsys.readouterr().err
    assert main([*base, "--stage3", str(stage3_bundles["reach"]), str(stage3_bundles["reach"])]) == 2
    assert "two stage-3 bundles" in capsys.readouterr().err
    assert main([*base, "--stage3", str(tiny_kp5_bundle)]) == 2
    assert "not a stage-3 residual bundle" in capsys.readouterr().err
    assert main([*base[:5], "--episodes", "0"]) == 2
    assert "at least 1" in capsys.readouterr().err


def test_a_row_run_alone_plays_the_episodes_it_plays_in_the_full_table():
    kp = make_untrained_bundle("tiny", "kp5", seed=3)
    cfg = TaskEvalConfig(episodes=1, seed=5, num_threads=1, bootstrap=20)
    full = evaluate_tasks(kp, [], cfg)
    alone = evaluate_tasks(kp, [], cfg, rows=select_task_rows(("writing",)))
    assert [r.row.key for r in alone.rows] == ["writing"]
    assert alone.rows[0].cells["without_rl"].episodes == full.rows[-1].cells["without_rl"].episodes
    assert [r.key for r in select_task_rows(("reach",))] == [r.key for r in TASK_ROWS if r.task == "reach"]


def test_tasks_rows_option_writes_only_those_rows_and_refuses_bad_names(
    tiny_kp5_bundle, stage3_bundles, tmp_path, capsys
):
    out = tmp_path / "w"
    base = ["tasks", "--checkpoint", str(tiny_kp5_bundle), "--out", str(out), "--episodes", "1", "--num-threads", "1",
            "--bootstrap", "20"]  # fmt: skip
    assert main([*base, "--rows", "writing", "--stage3", str(stage3_bundles["writing"])]) == 0
    data = json.loads((out / "tasks.json").read_text())
    assert [r["key"] for r in data["rows"]] == ["writing"] and data["rows"][0]["ours"]["with_rl"]["episodes"] == 1
    assert main([*base, "--rows", "typing"]) == 2
    assert "unknown task row(s) typing" in capsys.readouterr().err
    assert main([*base, "--rows", "writing", "--stage3", str(stage3_bundles["reach"])]) == 2
    assert "run no row of the task of" in capsys.readouterr().err


def test_no_baseline_runs_only_the_stage3_bundles_and_needs_one(tiny_kp5_bundle, stage3_bundles, tmp_path, capsys):
    out = tmp_path / "nb"
    base = ["tasks", "--checkpoint", str(tiny_kp5_bundle), "--out", str(out), "--episodes", "3", "--num-threads", "1",
            "--bootstrap", "20", "--rows", "reach_open", "--no-baseline"]  # fmt: skip
    assert main([*base, "--stage3", str(stage3_bundles["reach"])]) == 0
    row = json.loads((out / "tasks.json").read_text())["rows"][0]
    assert row["ours"]["without_rl"] is None and row["ours"]["with_rl"]["episodes"] == 3
    for e in row["ours"]["with_rl"]["per_episode"]:
        assert len(e["target_m"]) == 3 and 0.7 <= e["target_m"][2] <= 1.25
    md = (out / "tasks.md").read_text()
    assert "not run (--no-baseline)" in md and "w/o RL column is not run" in md
    by_height = md.split("## Reach by target height")[1].split("## Plots")[0]
    counts = [line.split("|")[3] for line in by_height.splitlines() if "| with rl |" in line]
    assert sum(map(int, counts)) == 3 and "without rl" not in md
    assert main(base) == 2
    assert "nothing to run" in capsys.readouterr().err


def test_reach_episodes_carry_their_targets_and_writing_episodes_none():
    kp = make_untrained_bundle("tiny", "kp5", seed=3)
    cfg = TaskEvalConfig(episodes=4, seed=2, num_threads=1, bootstrap=20)
    reach, writing = evaluate_tasks(kp, [], cfg, rows=select_task_rows(("reach_barrier", "writing"))).rows
    heights = [e.target_m[2] for e in reach.cells["without_rl"].episodes]
    assert len(set(heights)) == 4 and all(0.7 <= h <= 1.25 for h in heights)
    words = writing.cells["without_rl"].episodes
    assert all(e.target_m is None for e in words)
    assert all(e.lead_in_max_err_cm is not None for e in words)
    assert all(e.lead_in_max_err_cm is None and e.word_max_err_cm is None for e in reach.cells["without_rl"].episodes)
    for e in words:  # the two parts cover the episode: its largest error is one of theirs
        parts = [v for v in (e.lead_in_max_err_cm, e.word_max_err_cm) if v is not None]
        assert e.max_err_cm == pytest.approx(max(parts))


def test_writing_lead_in_ends_where_the_target_reaches_the_word(monkeypatch):
    from trainer.eval.tasks import run_task_batch
    from trainer.tasks.writing import WritingTask

    original = WritingTask.reset

    def slow_start(self, ids, state):  # the lead-in lasts exactly 0.1 s (5 ticks), the word 0.2 s more
        original(self, ids, state)
        lead = (self.points[ids, 1] - self.points[ids, 0]).norm(dim=-1)
        self.speed[ids] = lead / 0.1
        self.duration[ids] = 0.29

    monkeypatch.setattr(WritingTask, "reset", slow_start)
    kp = make_untrained_bundle("tiny", "kp5", seed=3)
    row = next(r for r in TASK_ROWS if r.task == "writing")
    episodes = run_task_batch(kp, row, 2, 0, TaskEvalConfig(episodes=2, num_threads=1))
    for e in episodes:
        assert e.ticks == 15 and e.lead_in_max_err_cm is not None and e.word_max_err_cm is not None


def _reach_episode(height: float, success: bool, final_err_cm: float) -> TaskEpisode:
    return TaskEpisode(success, 400, final_err_cm, final_err_cm, final_err_cm, False, target_m=(0.3, -0.2, height))


def test_the_report_splits_reach_episodes_by_target_height():
    eps = [_reach_episode(0.75, False, 9.0), _reach_episode(0.8, True, 1.0), _reach_episode(0.8, False, 7.0),
           _reach_episode(0.95, True, 1.5), _reach_episode(1.2, False, 3.0)]  # fmt: skip
    rows = [r for r in TASK_ROWS if r.task == "reach"][:2]
    cells = [TaskCell("b", eps[:3], 33.3, (0.0, 100.0), 5.7), TaskCell("b", eps[3:], 50.0, (0.0, 100.0), 2.2)]
    res = TaskResults(
        [TaskRowResult(row, {"without_rl": c, "with_rl": None}) for row, c in zip(rows, cells, strict=True)], 1.0
    )
    header = {"checkpoints": {"kp5": {"path": "kp5.pt", "iteration": 1}, "stage3": []},
              "config": {"episodes": 3, "seed": 0, "ci_level": 0.95, "baseline": True}}  # fmt: skip
    md = tasks_markdown(res, header, [])
    assert "| ..-0.85 | without rl | 3 | 33.3 | 7.00 |" in md
    assert "| 0.85-1.05 | without rl | 1 | 100.0 | 1.50 |" in md
    assert "| 1.05-.. | without rl | 1 | 0.0 | 3.00 |" in md
    assert "| with rl |" not in md


def test_the_report_says_where_each_words_largest_error_falls():
    def word(lead: float, rest: float, fell: bool = False) -> TaskEpisode:
        return TaskEpisode(False, 300, rest, max(lead, rest), 3.0, fell, lead_in_max_err_cm=lead, word_max_err_cm=rest)

    eps = [word(9.0, 4.0), word(3.0, 7.0), word(6.0, 4.5, fell=True), word(2.0, 4.9)]
    row = next(r for r in TASK_ROWS if r.task == "writing")
    res = TaskResults([TaskRowResult(row, {"without_rl": None, "with_rl": TaskCell("b", eps, 0.0, (0, 0), 5.0)})], 1.0)
    header = {"checkpoints": {"kp5": {"path": "kp5.pt", "iteration": 1}, "stage3": []},
              "config": {"episodes": 4, "seed": 0, "ci_level": 0.95, "baseline": False}}  # fmt: skip
    md = tasks_markdown(res, header, [])
    assert "## Writing: the lead-in and the word" in md
    assert "| with rl | 4 | 4.50 | 4.70 | 2 | 2 |" in md  # medians 4.5 and 4.7; 9 and 6 in the lead-in; 2 kept
    reach_only = TaskResults([TaskRowResult(TASK_ROWS[0], {"without_rl": None, "with_rl": None})], 1.0)
    assert "Writing: the lead-in" not in tasks_markdown(reach_only, header, [])


def test_reach_is_scored_at_the_time_limit_even_when_the_training_success_is_met(monkeypatch):
    from trainer.eval.tasks import run_task_batch
    from trainer.tasks.reach import ReachTask

    # a training success met on the first step, in 10-tick episodes
    monkeypatch.setattr(ReachTask, "success_radius", 100.0)
    monkeypatch.setattr(ReachTask, "success_steps", 1)
    monkeypatch.setattr(ReachTask, "episode_length_s", 0.2)
    kp = make_untrained_bundle("tiny", "kp5", seed=3)
    row = next(r for r in TASK_ROWS if r.key == "reach_open")
    episodes = run_task_batch(kp, row, 2, 0, TaskEvalConfig(episodes=2, num_threads=1))
    assert [(e.ticks, e.terminated) for e in episodes] == [(10, False), (10, False)]


def test_a_writing_episode_still_ends_with_its_word(monkeypatch):
    from trainer.eval.tasks import run_task_batch
    from trainer.tasks.writing import WritingTask

    original = WritingTask.reset

    def short_words(self, ids, state):  # every word is done after 0.2 s, long before the 14 s limit
        original(self, ids, state)
        self.duration[ids] = 0.19

    monkeypatch.setattr(WritingTask, "reset", short_words)
    kp = make_untrained_bundle("tiny", "kp5", seed=3)
    row = next(r for r in TASK_ROWS if r.task == "writing")
    episodes = run_task_batch(kp, row, 2, 0, TaskEvalConfig(episodes=2, num_threads=1))
    assert [e.ticks for e in episodes if not e.terminated] == [10] * sum(not e.terminated for e in episodes)
    assert not all(e.terminated for e in episodes)
