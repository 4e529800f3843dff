"""The REST/WebSocket API served by a running studio: up, bound to the live session, the binding rule."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import urllib.request

import numpy as np
import pytest

from anybody_studio.robot import facts as F

from .e2e_helpers import printed_match, wait_until

pytestmark = pytest.mark.e2e
LW = F.KP5.index("left_wrist")


def get_json(url: str) -> dict:
    with urllib.request.urlopen(url, timeout=30) as r:
        assert r.status == 200
        return json.loads(r.read())


def test_the_api_is_up_with_the_studio(studio):
    assert studio.api_url.startswith("http://127.0.0.1:")
    with urllib.request.urlopen(studio.api_url + "/docs", timeout=30) as r:
        assert r.status == 200 and b"swagger" in r.read().lower()
    info = get_json(studio.api_url + "/api")
    assert all(info["services"].values()), info["services"]
    assert "sway.npz" in [m["name"] for m in get_json(studio.api_url + "/api/motions")["motions"]]
    wait_until(lambda: studio.session.ticks > 60, what="a second of ticks")
    status = get_json(studio.api_url + "/api/status")
    assert status["ticks"] > 0 and status["loop"]["tick_ms_worst"] >= status["loop"]["tick_ms"] >= 0
    assert get_json(studio.api_url + "/api/policies/current")["label"] == studio.session.controller_label


def test_a_websocket_stream_moves_a_live_target_and_bad_messages_are_answered(studio):
    from websockets.sync.client import connect

    s = studio.session
    goal = (0.25, 0.3, 1.0)
    with connect(studio.api_url.replace("http", "ws") + "/api/stream") as ws:
        assert json.loads(ws.recv())["type"] == "hello"
        ws.send(json.dumps({"targets": {"left_wrist": [0, 0, float("nan")]}}))  # NaN: refused
        assert json.loads(ws.recv())["type"] == "error"
        ws.send("not json")
        assert json.loads(ws.recv())["type"] == "error"
        ws.send(json.dumps({"targets": {"left_wrist": list(goal)}, "mask": "left-wrist", "seq": 7, "ack": True}))
        reply = json.loads(ws.recv())
        assert reply == {"type": "ok", "seq": 7, "applied": ["left_wrist"]}
        wait_until(lambda: s.mask == (False, True, False, False, False), what="the streamed mask")
        wait_until(lambda: np.allclose(s.targets.stored_world(LW, s.pose()), goal), what="the streamed target to apply")
        ticks = s.ticks
        wait_until(lambda: s.ticks > ticks + 10, what="the loop to keep ticking")
        wait_until(lambda: np.isfinite(s.commanded_w[LW]).all(), what="the target to be commanded")


def _run_cli(tmp_path, *args, timeout=120):
    return subprocess.Popen(
        [sys.executable, "-m", "anybody_studio.server.cli", "--port", "0", "--runs", str(tmp_path), *args],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def test_the_cli_prints_the_api_url_and_serves_its_docs(tmp_path):
    proc = _run_cli(tmp_path, "--api-port", "0")
    try:
        m = printed_match(proc, r"API at (http://127\.0\.0\.1:\d+)/api .*docs: (\S+)\)", "API URL")
        api = m.group(1)
        assert m.group(2) == api + "/docs"
        with urllib.request.urlopen(api + "/docs", timeout=30) as r:
            assert r.status == 200
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=120)  # a loaded machine can be slow to shut down
        assert proc.returncode == 0 and "Traceback" not in out, out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


def test_binding_the_api_beyond_loopback_needs_allow_remote_and_a_token(tmp_path):
    proc = _run_cli(tmp_path, "--api-host", "0.0.0.0", "--api-port", "0")
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 2 and "--allow-remote" in out and "Traceback" not in out, out
    proc = _run_cli(tmp_path, "--api-host", "0.0.0.0", "--api-port", "0", "--allow-remote")
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 2 and "requires a token" in out, out
