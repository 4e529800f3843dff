"""The writing profile: its pieces on made-up traces, and its rollout against table 2's own numbers."""

import json

import numpy as np
import pytest

from anybody_studio.policy.bundle import make_untrained_bundle, save_bundle
from trainer.eval.cli import main
from trainer.eval.tables import TASK_ROWS
from trainer.eval.tasks import TaskEvalConfig, row_batches, run_task_batch
from trainer.eval.writing_profile import (
    WritingProbe,
    WritingTrace,
    corner_arcs,
    writing_profile,
    writing_profile_markdown,
)
from trainer.tasks.writing import WritingTask

DT = 0.02
WRITING_ROW = next(r for r in TASK_ROWS if r.task == "writing")


def _trace(offset, speed=0.2, lead_in=10, path_end=None, corners=(), board=0.35) -> WritingTrace:
    t = len(offset)
    arc = np.arange(1, t + 1) * DT * speed
    end = arc[-1] if path_end is None else path_end
    return WritingTrace(np.asarray(offset, float), np.minimum(arc, end), np.asarray(corners, float), lead_in, end,
                        speed, DT, board)  # fmt: skip


def test_corners_are_the_vertices_where_the_path_turns_sharply():
    pts = np.array([[0, 0, 0], [0, 0.1, 0], [0, 0.2, 0.0], [0, 0.2, 0.1], [0, 0.21, 0.2]], float)
    arc = np.r_[0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
    # straight at vertex 1, a right angle at vertex 2, about 6 degrees at vertex 3
    assert corner_arcs(pts, arc) == pytest.approx([0.2])
    assert len(corner_arcs(pts[:3], arc[:3])) == 0


def test_phases_split_at_the_lead_in_and_the_path_end():
    tr = _trace(np.zeros((30, 3)), speed=0.5, lead_in=5, path_end=0.2)  # the target reaches 0.2 m at tick 19
    p = tr.phases()
    assert (p[:5] == 0).all() and (p[5:19] == 1).all() and (p[19:] == 2).all()


def test_a_slow_swing_lands_in_the_lowest_band_and_errors_over_5_cm_are_counted():
    k = np.arange(500)
    swing = np.zeros((500, 3))
    swing[:, 0] = 0.06 * np.sin(2 * np.pi * 0.3 * k * DT)  # 0.3 Hz along the board's normal, 6 cm amplitude
    swing[:, 2] = 0.01  # a constant 1 cm below: a mean offset, no variance
    tr = _trace(swing, lead_in=0, path_end=10.0)
    p = writing_profile([tr])
    lowest = p["word_spectrum"]["bands"][0]
    assert lowest["band"] == "0-0.5 Hz" and lowest["normal"] > 0.95
    err = np.linalg.norm(swing, axis=1)
    assert p["phases"]["word"]["over_tolerance"] == pytest.approx((err > 0.05).mean())
    assert p["phases"]["lead_in"]["ticks"] == 0 and p["phases"]["hold"]["ticks"] == 0
    assert p["word_axes"]["vertical"]["mean_cm"] == pytest.approx(1.0)
    assert p["word_axes"]["normal"]["rms_cm"] == pytest.approx(6.0 / np.sqrt(2), rel=0.02)
    assert p["word_max_err_cm_median"] == pytest.approx(100 * err.max())
    md = writing_profile_markdown(p, "w.pt", 3)
    assert "| 0-0.5 Hz |" in md and "| word (strokes, pen-up moves) | 500 |" in md


def test_ticks_near_a_corner_are_grouped_by_their_arc_distance():
    off = np.zeros((100, 3))
    off[47:52, 1] = 0.08  # 8 cm off while the target is within 1 cm of the corner at 0.2 m (ticks 47-51)
    p = writing_profile([_trace(off, speed=0.2, lead_in=0, path_end=10.0, corners=[0.2])])
    near, *rest = p["word_by_corner_distance"]
    assert near["band"] == "0-0.01 m" and near["over_tolerance"] > 0.9
    assert all(b["over_tolerance"] in (0.0, None) for b in rest)
    with pytest.raises(ValueError, match="no writing episodes"):
        writing_profile([])


def test_words_are_grouped_by_their_boards_distance_and_where_they_leave_the_tube():
    def word(board: float, lead_cm: float, rest_cm: float) -> WritingTrace:
        off = np.zeros((40, 3))
        off[:10, 0], off[10:, 0] = lead_cm / 100, rest_cm / 100  # the lead-in is the first 10 ticks
        return _trace(off, lead_in=10, path_end=10.0, board=board)

    traces = [word(0.31, 1, 1), word(0.32, 1, 1), word(0.44, 6, 1), word(0.43, 1, 7), word(0.45, 6, 6)]
    near, middle, far = writing_profile(traces)["words_by_board_distance"]
    assert (near["band"], middle["band"], far["band"]) == ("0.3-0.35 m", "0.35-0.4 m", ">= 0.4 m")
    assert near["words"] == 2 and near["anywhere"] == 0.0
    assert middle["words"] == 0 and middle["anywhere"] is None
    assert far["words"] == 3
    assert far["lead_in"] == pytest.approx(2 / 3) and far["after"] == pytest.approx(2 / 3) and far["anywhere"] == 1.0
    md = writing_profile_markdown(writing_profile(traces), "w.pt", 3)
    assert "| >= 0.4 m | 3 | 66.7 % | 66.7 % | 100.0 % |" in md and "| 0.35-0.4 m | 0 | -- | -- | -- |" in md


def test_the_probe_sees_the_errors_table_2_scores():
    bundle = make_untrained_bundle("tiny", "residual", seed=4)
    bundle.task = "writing"
    cfg = TaskEvalConfig(episodes=3, seed=2, num_threads=1, baseline=False)
    (n, seed), *_ = row_batches(WRITING_ROW, cfg)
    probe = WritingProbe()
    episodes = run_task_batch(bundle, WRITING_ROW, n, seed, cfg, probe=probe)
    assert len(probe.traces) == len(episodes) == 3
    for tr, ep in zip(probe.traces, episodes, strict=True):
        err = 100 * np.linalg.norm(tr.offset, axis=1)
        assert len(err) == ep.ticks
        assert err.max() == pytest.approx(ep.max_err_cm, rel=1e-4)
        assert err[-1] == pytest.approx(ep.final_err_cm, rel=1e-4)
        if ep.lead_in_max_err_cm is not None and tr.lead_in_ticks > 0:
            assert err[: tr.lead_in_ticks].max() == pytest.approx(ep.lead_in_max_err_cm, rel=1e-4)
        assert (np.diff(tr.arc) >= -1e-9).all() and tr.arc[-1] <= tr.path_end + 1e-9
        near, far = WritingTask.forward_range
        assert near - 1e-6 <= tr.board_distance <= far + 1e-6


def test_the_cli_writes_the_profile_and_refuses_other_bundles(tmp_path, capsys):
    writing = make_untrained_bundle("tiny", "residual", seed=4)
    writing.task = "writing"
    path = save_bundle(writing, tmp_path / "w.pt")
    out = tmp_path / "wp"
    assert (
        main(["writing-profile", "--stage3", str(path), "--out", str(out), "--episodes", "2", "--num-threads", "1"])
        == 0
    )
    data = json.loads((out / "writing_profile.json").read_text())
    assert data["words"] == 2 and set(data["phases"]) == {"lead_in", "word", "hold"}
    assert "# Writing: where the error lies" in (out / "writing_profile.md").read_text()
    kp5 = save_bundle(make_untrained_bundle("tiny", "kp5", seed=3), tmp_path / "kp5.pt")
    assert main(["writing-profile", "--stage3", str(kp5), "--out", str(out)]) == 2
    assert "not a stage-3 writing bundle" in capsys.readouterr().err
