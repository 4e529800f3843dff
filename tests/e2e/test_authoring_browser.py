"""The keyframe editor in Chromium: three right-wrist keyframes, played through the policy, exported."""

from __future__ import annotations

import json

import numpy as np
import pytest

from anybody_studio.editor.authored_file import load_authored
from anybody_studio.motion.formats import load_motion
from anybody_studio.motion.keypoint_file import load_keypoints
from anybody_studio.robot import facts as F

from .e2e_helpers import click, fill, open_tab, press_slider, select_option, wait_until

pytestmark = pytest.mark.e2e
RW = F.KP5.index("right_wrist")
A, B, C = (0.15, -0.30, 0.95), (0.30, -0.25, 1.10), (0.20, -0.35, 0.85)


def stream_target(studio, position) -> None:
    """Move the right-wrist gizmo as an external device would (WebSocket keypoint stream)."""
    from websockets.sync.client import connect

    url = studio.api_url.replace("http", "ws") + "/api/stream"
    with connect(url) as ws:
        assert json.loads(ws.recv())["type"] == "hello"
        ws.send(json.dumps({"targets": {"right_wrist": list(position)}, "ack": True}))
        assert json.loads(ws.recv())["type"] == "ok"
    s = studio.session
    wait_until(
        lambda: np.allclose(s.targets.stored_world(RW, s.pose()), position, atol=1e-6), what="the streamed target"
    )


def rw_keys(studio):
    return studio.authoring.editor.doc.track("right_wrist").keys


def add_key_at(page, studio, slider_key: str, position, count: int) -> None:
    press_slider(page, "Playhead (s)", slider_key)
    stream_target(studio, position)
    click(page.get_by_role("button", name="Add keyframe at playhead"))
    wait_until(lambda: len(rw_keys(studio)) == count, what=f"keyframe {count}")


def test_author_three_right_wrist_keyframes_play_them_and_export(page, studio, motions_dir, tmp_path):
    open_tab(page, "Author")
    select_option(page, "Track", "right_wrist")
    fill(page, "Duration (s)", 2)
    wait_until(lambda: studio.authoring.editor.doc.duration == 2.0, what="the duration")
    add_key_at(page, studio, "Home", A, 1)
    add_key_at(page, studio, "End", B, 2)
    # the new key is selected: retime it to 1 s and nudge its height through the key editor
    fill(page, "Key time (s)", 1)
    wait_until(lambda: [k.time for k in rw_keys(studio)] == [0.0, 1.0], what="the retimed key")
    fill(page, "Key position (m)", 1.2, index=2)
    wait_until(lambda: rw_keys(studio)[1].position[2] == pytest.approx(1.2), what="the moved key")
    add_key_at(page, studio, "End", C, 3)
    keys = rw_keys(studio)
    assert [k.time for k in keys] == [0.0, 1.0, 2.0]
    np.testing.assert_allclose([k.position for k in keys], [A, (B[0], B[1], 1.2), C], atol=1e-6)
    page.get_by_text("R wrist", exact=False).first.wait_for(timeout=10_000)  # the marks line
    assert studio.authoring.editor.doc.mask == (False, False, True, False, False)

    # play through the physics policy from the start
    press_slider(page, "Playhead (s)", "Home")
    wait_until(lambda: studio.authoring.editor.timeline.time == 0.0, what="the playhead at 0")
    s = studio.session
    started = s.sim_time
    click(page.get_by_role("button", name="Play through policy"))
    wait_until(lambda: s.overridden, what="policy playback")
    wait_until(lambda: np.isfinite(s.commanded_w[RW]).all(), what="an authored target commanded")
    assert np.isnan(s.commanded_w[[0, 1, 3, 4]]).all()
    wait_until(lambda: studio.authoring.auth.mode is None, timeout=60, what="the playback to end")
    assert s.sim_time - started >= 2.0 and not s.overridden
    assert studio.authoring.editor.timeline.time == pytest.approx(2.0)
    # the live targets hold the last authored pose (set on the loop thread right after the playback ends)
    wait_until(lambda: s.mask == (False, False, True, False, False), what="the live targets to take over")

    # export the simulated robot motion into the motions folder, and the keypoints as a download
    select_option(page, "Export", "robot motion: native npz")
    click(page.get_by_role("button", name="Export to motions folder"))
    path = wait_until(lambda: studio.authoring_files.last_export, timeout=60, what="the motion export")
    clip = load_motion(path)
    assert path.parent == motions_dir / "exports" and clip.num_frames >= 100
    assert np.isfinite(clip.joint_pos).all() and clip.fps == pytest.approx(50.0)
    select_option(page, "Export", "keypoint trajectory (JSON)")
    with page.expect_download(timeout=30_000) as download:
        click(page.get_by_role("button", name="Download"))
    saved = tmp_path / download.value.suggested_filename
    download.value.save_as(saved)
    traj = load_keypoints(saved)
    assert traj.names == ("right_wrist",) and traj.duration == pytest.approx(2.0)
    doc = load_authored(saved)
    np.testing.assert_allclose(doc.sample([1.0])[RW, 0], (B[0], B[1], 1.2), atol=0.01)


def test_undo_redo_and_save_through_the_gui(page, studio):
    open_tab(page, "Author")
    n = studio.authoring.editor.doc.num_keys
    click(page.get_by_role("button", name="Delete keyframe"))
    wait_until(lambda: studio.authoring.editor.doc.num_keys == n - 1, what="the delete")
    click(page.get_by_role("button", name="Undo"))
    wait_until(lambda: studio.authoring.editor.doc.num_keys == n, what="the undo")
    click(page.get_by_role("button", name="Redo"))
    wait_until(lambda: studio.authoring.editor.doc.num_keys == n - 1, what="the redo")
    fill(page, "File name", "wave")
    click(page.get_by_role("button", name="Save", exact=True))
    path = studio.keypoints_dir / "wave.json"
    wait_until(path.is_file, what="the saved file")
    assert load_authored(path).num_keys == n - 1
