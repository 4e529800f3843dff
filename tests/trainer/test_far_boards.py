"""Stage 3's ``--far-board-share P``: that share of the training words lies on a far board; off by default."""

from types import SimpleNamespace

import pytest
import torch

from anybody_studio.policy.bundle import make_untrained_bundle
from anybody_studio.robot import facts as F
from trainer.cli import Stage3Args
from trainer.config import train_config
from trainer.config_from_args import resolve_config
from trainer.distributed import DistInfo
from trainer.stage3 import Stage3
from trainer.tasks.base import ANCHOR_ID
from trainer.tasks.writing import RIGHT_WRIST, WritingTask

FAR_THIRD = WritingTask.forward_range[1] - (WritingTask.forward_range[1] - WritingTask.forward_range[0]) / 3


def _board_distances(share: float | None, n: int = 300, seed: int = 0) -> tuple[torch.Tensor, list[str]]:
    """Each word's board distance in front of a torso at the origin facing +x, and the words."""
    task = WritingTask()
    if share is not None:
        task.emphasise_far_boards(share)
    task.setup(n, "cpu", torch.Generator().manual_seed(seed))
    pos = torch.zeros(n, len(F.BODY_NAMES), 3)
    pos[:, RIGHT_WRIST] = torch.tensor([0.05, -0.2, -0.25])  # a hanging wrist
    quat = torch.zeros(n, len(F.BODY_NAMES), 4)
    quat[..., 0] = 1.0
    task.reset(torch.arange(n), SimpleNamespace(body_pos_w=pos, body_quat_w=quat))
    assert (pos[:, ANCHOR_ID] == 0).all()
    fwd = task.points[:, 1, 0]  # the word's first point: every point of the word lies on the board
    torch.testing.assert_close(task.board_distance, fwd)  # what the writing profile groups words by
    return fwd, list(task.words)


def test_by_default_the_board_distance_is_drawn_uniformly():
    fwd, _ = _board_distances(None)
    near, far = WritingTask.forward_range
    assert ((fwd >= near - 1e-6) & (fwd <= far + 1e-6)).all()
    assert 0.2 < (fwd >= FAR_THIRD).float().mean() < 0.45  # about a third
    assert fwd.min() < near + 0.02


def test_every_word_on_a_far_board_at_share_one():
    fwd, _ = _board_distances(1.0)
    assert (fwd >= FAR_THIRD - 1e-6).all() and (fwd <= WritingTask.forward_range[1] + 1e-6).all()


def test_half_the_words_moved_to_far_boards_at_one_half():
    fwd, _ = _board_distances(0.5)
    assert 0.55 < (fwd >= FAR_THIRD).float().mean() < 0.8  # a half moved there, plus a third of the rest


def test_share_zero_lays_out_the_same_words_as_the_default():
    plain_fwd, plain_words = _board_distances(None, n=40, seed=3)
    off_fwd, off_words = _board_distances(0.0, n=40, seed=3)
    assert plain_words == off_words and torch.equal(plain_fwd, off_fwd)  # table 2's words stay the same


@pytest.mark.parametrize("bad", [-0.1, 1.5, float("nan")])
def test_a_bad_share_is_refused(bad):
    with pytest.raises(ValueError, match="far-board-share"):
        resolve_config(Stage3Args(preset="cpu", far_board_share=bad), "stage3")
    with pytest.raises(ValueError, match="far_board_share"):
        WritingTask().emphasise_far_boards(bad)


def test_the_option_reaches_the_training_task_and_only_writing_takes_it():
    assert resolve_config(Stage3Args(preset="paper"), "stage3").stage3_far_board_share == 0.0  # the paper: none
    cfg = resolve_config(Stage3Args(preset="cpu", far_board_share=0.5), "stage3")
    assert cfg.stage3_far_board_share == 0.5
    kp5 = make_untrained_bundle("tiny", "kp5", seed=1)
    tiny = train_config("tiny").replace(stage3_far_board_share=0.5)
    stage = Stage3(tiny, kp5, "writing", 0, "cpu", DistInfo(), {})
    assert stage.env.task.far_board_share == 0.5
    stage.env.close()
    with pytest.raises(ValueError, match="writing"):
        Stage3(tiny, kp5, "reach", 0, "cpu", DistInfo(), {})
