"""Table-2 success definitions on constructed rollouts."""

import numpy as np
import pytest

from trainer.eval.task_metrics import reach_success, score_task_episode, writing_success


def test_writing_needs_the_poi_within_5cm_throughout():
    err = np.full(300, 0.03)
    assert writing_success(err, terminated=False)
    err[150] = 0.051  # one tick outside
    assert not writing_success(err, terminated=False)
    assert writing_success(np.full(300, 0.05), terminated=False)  # on the boundary counts as within
    assert not writing_success(np.full(300, 0.01), terminated=True)  # a fall is a failure
    err[150] = np.nan
    assert not writing_success(err, terminated=False)


def test_reach_needs_the_target_held_within_2cm_at_the_end():
    approach = np.linspace(0.5, 0.01, 200)
    held = np.concatenate([approach, np.full(50, 0.01)])
    assert reach_success(held, terminated=False)
    assert not reach_success(held, terminated=True)  # fell at the end
    passing = np.concatenate([approach, np.full(49, 0.03), [0.015]])  # within 2 cm only on the last tick
    assert not reach_success(passing, terminated=False)
    near_miss = np.concatenate([approach, np.full(50, 0.021)])
    assert not reach_success(near_miss, terminated=False)
    assert reach_success(np.full(10, 0.0), terminated=False)  # shorter than the hold window: all ticks
    with pytest.raises(ValueError):
        reach_success([], terminated=False)


def test_scored_episodes_report_errors_and_reject_unknown_tasks():
    e = score_task_episode("writing", np.array([0.01, 0.02, 0.04]), terminated=False)
    assert e.success and e.ticks == 3
    assert e.final_err_cm == pytest.approx(4.0) and e.max_err_cm == pytest.approx(4.0)
    assert e.mean_err_cm == pytest.approx(7.0 / 3.0)
    f = score_task_episode("reach", np.array([0.3, 0.2]), terminated=True, reason="fall")
    assert not f.success and f.reason == "fall"
    with pytest.raises(ValueError, match="locomotion"):
        score_task_episode("locomotion", np.array([0.0]), terminated=False)


def test_writing_reports_the_lead_in_and_the_word_apart_and_still_judges_both():
    err = np.r_[np.full(10, 0.02), [0.08], np.full(20, 0.03), [0.045]]  # the largest error just before the word
    e = score_task_episode("writing", err, terminated=False, lead_in_ticks=11)
    assert not e.success  # the lead-in's 8 cm still fails the word
    assert e.lead_in_max_err_cm == pytest.approx(8.0) and e.word_max_err_cm == pytest.approx(4.5)
    assert e.max_err_cm == pytest.approx(8.0)
    late = score_task_episode("writing", err, terminated=False, lead_in_ticks=10)
    assert late.lead_in_max_err_cm == pytest.approx(2.0) and late.word_max_err_cm == pytest.approx(8.0)
    r = score_task_episode("reach", err, terminated=False)
    assert r.lead_in_max_err_cm is None and r.word_max_err_cm is None
