"""The studio in a real headless Chromium: connect, robot nodes move, GUI controls work, upload + replay."""

from __future__ import annotations

import numpy as np
import pytest

from anybody_studio.editor.mask_modes import mask_for_mode
from anybody_studio.robot import facts as F

from .e2e_helpers import JS_NODE_NAMES, body_positions, click, node, open_page, open_tab, select_option, wait_until

pytestmark = pytest.mark.e2e


def test_page_connects_and_shows_the_robot_and_keypoint_controls(page, studio):
    names = set(page.evaluate(JS_NODE_NAMES))
    assert any(n.startswith("/bodies/pelvis/") for n in names)
    assert any(n.startswith("/bodies/left_wrist_yaw_link/") for n in names)
    for kp in F.KP5:
        assert f"/world/keypoints/gizmo_{kp}" in names
        assert f"/world/keypoints/target_{kp}" in names
    assert "/world/ghost" in names and "/world/keypoints/error_lines" in names
    wait_until(lambda: studio.server.get_clients(), what="the page to register as a client")


def test_pause_reset_play_and_push_through_the_gui(page, studio):
    open_tab(page, "Live")
    click(page.get_by_role("button", name="Pause"))
    wait_until(lambda: not studio.session.playing, what="pause")
    before = body_positions(page)
    resets = studio.session.resets
    click(page.get_by_role("button", name="Reset", exact=True))
    wait_until(lambda: studio.session.resets == resets + 1, what="the reset to be applied")
    # Paused right after the reset: the page shows the home pose (pelvis 0.78 m above the floor; with camera
    # follow the world frame is shifted down by the pelvis height).
    wait_until(lambda: abs(node(page, "/world")["position"][2] + F.HOME_ROOT_POS[2]) < 0.01, what="home pose")
    home = body_positions(page)
    assert len(home) >= 20 and home.keys() == before.keys()
    click(page.get_by_role("button", name="Play"))
    wait_until(lambda: studio.session.playing, what="play")
    click(page.get_by_role("button", name="Push"))  # moves any policy's robot, trained or not
    wait_until(
        lambda: max(np.abs(body_positions(page)[k] - home[k]).max() for k in home) > 0.01,
        what="robot nodes to move under the policy",
    )


def test_switching_the_mask_mode_in_the_gui(page, studio):
    open_tab(page, "Keypoints")
    select_option(page, "Mask mode", "vr")
    wait_until(lambda: studio.session.mask_mode == "vr", what="the mask mode to reach the session")
    assert studio.session.mask == mask_for_mode("vr")
    wait_until(lambda: node(page, "/world/keypoints/target_left_ankle")["visible"] is False, what="ankle hidden")
    assert node(page, "/world/keypoints/target_left_wrist")["visible"] is True
    click(page.get_by_label("torso", exact=True))
    wait_until(lambda: studio.session.mask == (False, True, True, False, False), what="the torso toggle")
    wait_until(lambda: page.get_by_label("Mask mode", exact=True).input_value() == "both-wrists", what="mode sync")


def test_a_second_tab_sees_the_same_robot_and_its_edits_apply(browser, page, studio):
    other = open_page(browser, studio, viewport=(640, 480))
    try:
        assert set(other.evaluate(JS_NODE_NAMES)) >= {f"/world/keypoints/gizmo_{k}" for k in F.KP5}
        open_tab(other, "Keypoints")
        select_option(other, "Mask mode", "torso")
        wait_until(lambda: studio.session.mask_mode == "torso", what="tab 2's edit")
        wait_until(lambda: page.get_by_label("Mask mode", exact=True).input_value() == "torso", what="tab 1 to follow")
    finally:
        other.close()


def test_upload_a_motion_and_replay_it_with_a_ghost(page, studio, motions_dir, tmp_path):
    open_tab(page, "Replay")
    upload = tmp_path / "my walk.npz"
    upload.write_bytes((motions_dir / "sway.npz").read_bytes())
    page.locator("input[type=file]").set_input_files(str(upload))
    run = wait_until(lambda: studio.session.replay, what="the uploaded clip to start replaying")
    assert run.source == "uploads/my_walk.npz"
    assert (motions_dir / "uploads" / "my_walk.npz").is_file()
    wait_until(lambda: node(page, "/world/ghost")["visible"], what="the ghost to show")
    ghost0 = node(page, "/world/ghost/pelvis")["position"]
    wait_until(lambda: run.time > 0.5, what="the playhead to advance")
    assert node(page, "/world/ghost/pelvis")["position"] != ghost0
    # a pass of metrics over more than 10 ticks (the 2 s clip may have looped meanwhile and begun a new pass)
    assert len(run.metrics.series()[0]) > 10 or any(h.ticks > 10 for h in run.history)
    wait_until(lambda: "POI now" in page.get_by_text("POI now").first.inner_text(), what="live metrics text")
    click(page.get_by_role("button", name="Stop replay"))
    wait_until(lambda: studio.session.replay is None, what="the replay to stop")
    wait_until(lambda: not node(page, "/world/ghost")["visible"], what="the ghost to hide")


def test_a_bad_upload_is_told_and_the_studio_keeps_running(page, studio, tmp_path):
    open_tab(page, "Replay")
    bad = tmp_path / "broken.npz"
    bad.write_bytes(b"PK\x03\x04 this is not a motion")
    if studio.session.replay is not None:  # left by an earlier test (the tests share one studio)
        click(page.get_by_role("button", name="Stop replay"))
        wait_until(lambda: studio.session.replay is None, what="the earlier replay to stop")
    ticks = studio.session.ticks
    page.locator("input[type=file]").set_input_files(str(bad))
    page.get_by_text("Cannot replay this motion").first.wait_for(timeout=20_000)
    wait_until(lambda: studio.session.ticks > ticks + 20, what="the loop to keep ticking")
    assert studio.session.replay is None


def test_screenshot_shows_a_non_blank_scene(page, studio, artifacts):
    from io import BytesIO

    from PIL import Image

    open_tab(page, "Live")
    page.wait_for_timeout(1000)
    png = page.screenshot(path=str(artifacts / "studio.png"))
    img = np.asarray(Image.open(BytesIO(png)).convert("RGB"), dtype=float)
    scene = img[:, : int(img.shape[1] * 0.6)]  # left of the control panel
    assert scene.std() > 10.0
    assert len(np.unique(scene.reshape(-1, 3).astype(np.uint8), axis=0)) > 200
    stats = studio.loop.stats
    print(
        f"\nwith a browser connected: tick {stats.tick_ms:.2f} ms (max {stats.tick_ms_max:.2f}), "
        f"frame {stats.render_ms:.2f} ms, real-time factor {stats.realtime_factor:.2f}"
    )
    assert stats.tick_ms > 0.0 and stats.realtime_factor > 0.0
