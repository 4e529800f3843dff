"""``anybody-train ship``: a pipeline's final bundles land, inference-only, beside a manifest; the studio's
default is the shipped KP5 bundle."""

import json

import pytest

from anybody_studio.policy.bundle import BundleError, load_bundle, save_bundle
from anybody_studio.server.bundle_catalog import default_bundle
from trainer.cli import main
from trainer.ship import ship


def test_ship_copies_every_stage_with_a_manifest(pipeline_run, small_corpus, tmp_path):
    out = tmp_path / "default"
    assert main(["ship", str(pipeline_run), "--out", str(out)]) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    files = {e["file"]: e for e in manifest["bundles"]}
    expected = {"teacher.pt", "jc.pt", "kp5.pt", "stage3-locomotion.pt", "stage3-writing.pt", "stage3-reach.pt"}
    assert set(files) == expected
    assert files["kp5.pt"]["stage"] == "kp5" and files["kp5.pt"]["iteration"] == 5
    assert files["stage3-reach.pt"]["task"] == "reach" and files["stage3-reach.pt"]["iteration"] == 2
    assert files["teacher.pt"]["corpus"][0]["path"] == str(small_corpus)
    for name in expected:
        b = load_bundle(out / name)
        assert not b.extra_state and b.metadata["preset"] == "tiny"
    assert default_bundle(out) == out / "kp5.pt"


def test_ship_refuses_checkpoints_and_empty_folders(pipeline_run, tmp_path):
    with pytest.raises(FileNotFoundError, match="no finished stage"):
        ship(tmp_path, tmp_path / "out")
    fake = tmp_path / "fake"
    save_bundle(load_bundle(pipeline_run / "teacher" / "checkpoints" / "latest.pt"), fake / "teacher" / "final.pt")
    with pytest.raises(BundleError, match="training state"):
        ship(fake, tmp_path / "out")


def test_ship_picks_a_checkpoint_and_drops_its_training_state(pipeline_run, tmp_path):
    ckpt = sorted((pipeline_run / "kp5" / "checkpoints").glob("ckpt_*.pt"))[0]
    picked = load_bundle(ckpt)
    assert picked.extra_state  # a checkpoint, resumable
    out = tmp_path / "default"
    assert main(["ship", str(pipeline_run), "--out", str(out), "--pick", f"kp5={ckpt}"]) == 0
    shipped = load_bundle(out / "kp5.pt")
    assert not shipped.extra_state and shipped.iteration == picked.iteration
    for name, tensor in picked.weights["kp_encoder"].items():
        assert (shipped.weights["kp_encoder"][name] == tensor).all()
    files = {e["file"]: e for e in json.loads((out / "manifest.json").read_text())["bundles"]}
    assert files["kp5.pt"]["source"] == str(ckpt)
    assert files["jc.pt"]["source"] == str(pipeline_run / "jc" / "final.pt")  # the other stages as before


def test_ship_refuses_a_pick_of_another_stage_and_writes_nothing(pipeline_run, tmp_path):
    out = tmp_path / "default"
    jc_ckpt = pipeline_run / "jc" / "checkpoints" / "latest.pt"
    with pytest.raises(BundleError, match="a jc bundle"):
        ship(pipeline_run, out, {"kp5": jc_ckpt})
    with pytest.raises(ValueError, match="unknown stage"):
        ship(pipeline_run, out, {"kp6": jc_ckpt})
    with pytest.raises(FileNotFoundError, match="no such file"):
        ship(pipeline_run, out, {"kp5": tmp_path / "missing.pt"})
    with pytest.raises(SystemExit, match="STAGE=CHECKPOINT"):
        main(["ship", str(pipeline_run), "--out", str(out), "--pick", "kp5"])
    assert not out.exists()
