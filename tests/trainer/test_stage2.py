import json

import pytest
import torch

from anybody_studio.editor.mask_modes import FIXED_MASK_MODES, MASK_MODES
from anybody_studio.policy.bundle import load_bundle
from trainer.cli import main
from trainer.masking import BERNOULLI_ID, MaskCurriculum


def test_curriculum_keep_probability_by_phase():
    c = MaskCurriculum(warmup=1000, anneal=1000)
    assert c.keep_prob(0) == 1.0 and c.keep_prob(999) == 1.0
    assert c.keep_prob(1500) == pytest.approx(0.7)
    assert c.keep_prob(2000) == pytest.approx(0.4) and c.keep_prob(10_000) == pytest.approx(0.4)
    assert [c.phase(i) for i in (0, 1000, 1999, 2000)] == [1, 2, 2, 3]


def test_curriculum_mode_mix_by_phase():
    c = MaskCurriculum(warmup=10, anneal=10)
    g = torch.Generator().manual_seed(0)
    vis, mode = c.sample(4000, 0, g)
    assert vis.all() and (mode == BERNOULLI_ID).all()  # phase 1: everything visible
    vis, mode = c.sample(4000, 15, g)
    assert (mode == BERNOULLI_ID).all()
    assert vis.float().mean().item() == pytest.approx(0.7, abs=0.03)
    vis, mode = c.sample(8000, 25, g)
    counts = torch.bincount(mode, minlength=len(MASK_MODES)).float() / 8000
    assert torch.allclose(counts, torch.full_like(counts, 1 / 8), atol=0.02)
    for i, name in enumerate(MASK_MODES):
        rows = vis[mode == i]
        if name in FIXED_MASK_MODES:
            assert (rows == torch.tensor(FIXED_MASK_MODES[name])).all(), name
    assert vis.any(-1).all()  # never an all-masked command


@pytest.fixture(scope="module")
def jc_bundle(tmp_path_factory, small_corpus):
    root = tmp_path_factory.mktemp("s2")
    assert main(["stage1-teacher", "--preset", "tiny", "--motions", str(small_corpus), "--out", str(root / "t")]) == 0
    args = ["stage1-distill", "--preset", "tiny", "--motions", str(small_corpus), "--out", str(root / "jc"),
            "--teacher", str(root / "t" / "final.pt")]  # fmt: skip
    assert main(args) == 0
    return root / "jc" / "final.pt"


def test_tiny_stage2_writes_a_kp5_bundle_the_controller_runs(jc_bundle, small_corpus, tmp_path):
    out = tmp_path / "kp5"
    args = ["stage2", "--preset", "tiny", "--motions", str(small_corpus), "--out", str(out), "--jc", str(jc_bundle)]
    assert main(args) == 0
    st = json.loads((out / "status.json").read_text())
    assert st["state"] == "finished"
    assert "cos_align" in st["metrics"] and st["metrics"]["masking/phase"] == 3
    assert any(k.startswith("mode_cos/") for k in st["metrics"])
    assert "sampler/mean_failure" in st["metrics"]  # comparable across runs, unlike fail_rate
    b = load_bundle(out / "final.pt")
    assert b.stage == "kp5" and b.has("kp_encoder") and b.has("decoder")
    # the decoder is the frozen stage-1 decoder
    jc = load_bundle(jc_bundle)
    for k, v in jc.weights["decoder"].items():
        torch.testing.assert_close(b.weights["decoder"][k], v)
