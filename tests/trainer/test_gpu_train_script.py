"""scripts/gpu_train.sh, the prepared GPU training run, checked on its CPU path (DEVICE=cpu): the deadline stops
the trainer cleanly and the run comes back finalised."""

import json
import os
import subprocess
from pathlib import Path

from anybody_studio.policy.bundle import load_bundle

ROOT = Path(__file__).resolve().parents[2]


def test_gpu_train_script_stops_at_its_deadline_and_finalises_the_run(tmp_path):
    env = {**os.environ, "OUT": str(tmp_path / "out"), "DEVICE": "cpu", "SKIP_GPU_INSTALL": "1", "PRESET": "tiny",
           "NUM_ENVS": "4", "TRAIN_SECONDS": "25", "INIT": ""}  # fmt: skip
    proc = subprocess.run(["bash", "scripts/gpu_train.sh"], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    run = tmp_path / "out" / "teacher"
    status = json.loads((run / "status.json").read_text())
    assert status["state"] == "finished" and status["iteration"] == status["total"] >= 1
    bundle = load_bundle(run / "final.pt")
    assert bundle.stage == "teacher" and bundle.iteration == status["iteration"] and not bundle.extra_state
    assert (run / "checkpoints" / "latest.pt").is_file() and (tmp_path / "out" / "teacher_curves.png").is_file()
    assert f"final.pt at iteration {status['iteration']}" in proc.stdout
    # the default TRAIN_ARGS: the shipped teacher's recipe
    config = json.loads((run / "config.json").read_text())["config"]
    assert config["env"]["sampling_power"] == 3.0 and config["env"]["rewards"]["joint_pos"] == [10.0, 1.0]
