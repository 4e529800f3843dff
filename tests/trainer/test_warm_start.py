"""``--init`` / ``pipeline --init-from``: every stage can start from an earlier bundle of its own stage."""

import pytest
import torch

from anybody_studio.policy.bundle import load_bundle
from trainer.cli import main
from trainer.config import train_config
from trainer.corpus import load_corpus
from trainer.distributed import DistInfo
from trainer.motion_library import MotionLibrary
from trainer.pipeline import STAGE_DIRS, init_bundle


def _same_weights(module: torch.nn.Module, weights: dict[str, torch.Tensor]) -> None:
    for k, v in module.state_dict().items():
        torch.testing.assert_close(v, weights[k], rtol=0, atol=0, msg=k)


@pytest.fixture(scope="module")
def library(small_corpus):
    return MotionLibrary(load_corpus([small_corpus]))


def test_distill_starts_from_the_init_students_weights(pipeline_run, library):
    from trainer.stage1_distill import DistillStage

    teacher, jc = load_bundle(pipeline_run / "teacher" / "final.pt"), load_bundle(pipeline_run / "jc" / "final.pt")
    stage = DistillStage(train_config("tiny"), library, teacher, 3, "cpu", DistInfo(), {}, init=jc)
    _same_weights(stage.encoder, jc.weights["jc_encoder"])
    _same_weights(stage.decoder, jc.weights["decoder"])
    assert stage.final_bundle().metadata["init_iteration"] == jc.iteration
    stage.close()


def test_stage2_starts_from_the_init_encoder_on_the_final_mask_mix(pipeline_run, library):
    from trainer.stage2 import KeypointStage

    jc, kp5 = load_bundle(pipeline_run / "jc" / "final.pt"), load_bundle(pipeline_run / "kp5" / "final.pt")
    stage = KeypointStage(train_config("tiny"), library, jc, 3, "cpu", DistInfo(), {}, init=kp5)
    _same_weights(stage.kp_encoder, kp5.weights["kp_encoder"])
    _same_weights(stage.decoder, jc.weights["decoder"])  # the decoder still comes from the JC bundle
    metrics = stage.iterate()
    assert metrics["masking/phase"] == 3  # the curriculum is not repeated
    assert metrics["distill/teacher_mix"] == 0.0  # nor the DAgger anneal: the student acts from the start
    stage.close()


def test_stage3_starts_from_the_init_corrector(pipeline_run):
    from trainer.stage3 import Stage3

    kp5 = load_bundle(pipeline_run / "kp5" / "final.pt")
    init = load_bundle(pipeline_run / "stage3-reach" / "final.pt")
    stage = Stage3(train_config("tiny"), kp5, "reach", 3, "cpu", DistInfo(), {}, init=init)
    assert any(v.abs().sum() > 0 for v in init.weights["corrector"].values())
    _same_weights(stage.corrector, init.weights["corrector"])
    with pytest.raises(ValueError, match="task 'writing'"):
        Stage3(train_config("tiny"), kp5, "writing", 3, "cpu", DistInfo(), {}, init=init)
    stage.close()


def test_init_of_another_stage_is_refused_with_a_clear_error(pipeline_run, small_corpus, tmp_path, capsys):
    args = ["stage2", "--preset", "tiny", "--motions", str(small_corpus), "--out", str(tmp_path / "kp5"),
            "--jc", str(pipeline_run / "jc" / "final.pt"), "--init", str(pipeline_run / "jc" / "final.pt")]  # fmt: skip
    assert main(args) == 2
    assert "--init needs a 'kp5' bundle, got stage 'jc'" in capsys.readouterr().err
    assert not (tmp_path / "kp5" / "final.pt").exists()


def test_pipeline_init_from_warm_starts_every_stage(pipeline_run, small_corpus, tmp_path):
    out = tmp_path / "pipe2"
    args = ["pipeline", "--preset", "tiny", "--motions", str(small_corpus), "--out", str(out),
            "--stage-iterations", "1", "1", "1", "1", "--init-from", str(pipeline_run)]  # fmt: skip
    assert main(args) == 0
    for name in STAGE_DIRS:
        before, after = load_bundle(pipeline_run / name / "final.pt"), load_bundle(out / name / "final.pt")
        assert after.iteration == 1 and after.metadata["init_iteration"] == before.iteration, name


def test_init_bundle_finds_shipped_and_pipeline_layouts(tmp_path):
    (tmp_path / "jc.pt").write_bytes(b"x")
    (tmp_path / "kp5").mkdir()
    (tmp_path / "kp5" / "final.pt").write_bytes(b"x")
    assert init_bundle(tmp_path, "jc") == tmp_path / "jc.pt"
    assert init_bundle(tmp_path, "kp5") == tmp_path / "kp5" / "final.pt"
    assert init_bundle(tmp_path, "teacher") is None
    with pytest.raises(FileNotFoundError, match="no such folder"):
        init_bundle(tmp_path / "missing", "jc")


def test_a_resumed_warm_start_keeps_its_chain_and_metrics(pipeline_run, small_corpus, tmp_path):
    init = pipeline_run / "teacher" / "final.pt"
    args = ["stage1-teacher", "--preset", "tiny", "--motions", str(small_corpus), "--out", str(tmp_path / "t"),
            "--iterations", "2"]  # fmt: skip
    assert main([*args, "--init", str(init)]) == 0
    # Finalising again from the checkpoint (no --init, nothing left to train) ships the same facts.
    assert main([*args, "--resume"]) == 0
    final = load_bundle(tmp_path / "t" / "final.pt")
    assert final.iteration == 2 and final.metadata["init_iteration"] == load_bundle(init).iteration
    assert "error/body_pos" in final.metrics
