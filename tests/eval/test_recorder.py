"""Each env's first episode, including the tick that ends it; later episodes are ignored."""

import numpy as np
import pytest
import torch

from trainer.eval.recorder import FirstEpisodeRecorder, first_reasons


def test_first_episodes_only_with_their_ending_tick():
    rec = FirstEpisodeRecorder(3)
    ends = {1: [True, False, False], 2: [False, False, True], 3: [True, True, False]}
    for tick in range(1, 4):
        rec.record(x=np.full(3, float(tick)))
        done = np.array(ends[tick])
        terminated = done & np.array([False, True, True])
        rec.end(done, terminated, ["", "fall", "nan"])
    assert rec.all_done
    assert rec.series(0, "x").tolist() == [1.0]  # env 0 restarted after tick 1: ticks 2-3 are another episode
    assert rec.series(1, "x").tolist() == [1.0, 2.0, 3.0]
    assert rec.series(2, "x").tolist() == [1.0, 2.0]
    assert rec.terminated.tolist() == [False, True, True] and rec.reason == ["", "fall", "nan"]


def test_first_reason_follows_the_termination_order():
    term = {"nan": torch.tensor([False, True, False]), "anchor_height": torch.tensor([True, True, False])}
    assert first_reasons(term, 3) == ["anchor_height", "nan", ""]


def test_per_env_vectors_are_recorded_row_by_row():
    rec = FirstEpisodeRecorder(2)
    for tick in range(2):
        rec.record(q=np.array([[tick, 0.0, 1.0], [tick, 2.0, 3.0]]))
        rec.end(np.array([tick == 0, True]), np.zeros(2, bool), ["", ""])
    assert rec.series(0, "q").tolist() == [[0.0, 0.0, 1.0]] and rec.series(1, "q").shape == (1, 3)
    with pytest.raises(ValueError, match="expected \\(2, ...\\)"):
        rec.record(q=np.zeros((3, 3)))
