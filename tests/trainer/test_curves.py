"""``anybody-train curves``: scalars read back from a run's events and drawn into a PNG."""

import numpy as np
import pytest
from torch.utils.tensorboard import SummaryWriter

from trainer.cli import main
from trainer.curves import read_scalars, smooth


@pytest.fixture
def run(tmp_path):
    writer = SummaryWriter(str(tmp_path / "run" / "events"))
    for it in range(1, 31):
        writer.add_scalar("train/episode_length", 10.0 + it, it)
        writer.add_scalar("loss/value", float("nan") if it == 5 else 1.0 / it, it)
    writer.close()
    return tmp_path / "run"


def test_read_scalars_keeps_finite_points_of_the_asked_tags(run):
    s = read_scalars(run, ("train/episode_length", "loss/value", "not/logged"))
    assert set(s) == {"train/episode_length", "loss/value"}
    np.testing.assert_array_equal(s["train/episode_length"][:3], [[1, 11], [2, 12], [3, 13]])
    assert len(s["loss/value"]) == 29  # the NaN is dropped


def test_smooth_is_a_trailing_mean():
    np.testing.assert_allclose(smooth(np.array([0.0, 2.0, 4.0, 6.0]), 2), [0.0, 1.0, 3.0, 5.0])


def test_cli_writes_a_png_and_refuses_unknown_tags(run, tmp_path, capsys):
    out = tmp_path / "c.png"
    assert main(["curves", str(run), "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["curves", str(run), "--out", str(out), "--tags", "nope/x"]) == 2
    assert "none of the tags" in capsys.readouterr().err
    assert main(["curves", str(tmp_path / "missing"), "--out", str(out)]) == 2


def test_runs_of_the_same_name_are_told_apart_by_their_parent():
    from pathlib import Path

    from trainer.curves import run_labels

    runs = [Path("a/pipeline/kp5"), Path("b/pipeline2/kp5"), Path("b/pipeline2/jc")]
    assert list(run_labels(runs).values()) == ["pipeline/kp5", "pipeline2/kp5", "jc"]
