"""Gizmo behaviour without a browser: drags become commands, a held gizmo is never moved by the view."""

import asyncio
import time
from types import SimpleNamespace

import numpy as np
import pytest
import viser

from anybody_studio.robot import facts as F
from anybody_studio.server import commands as C
from anybody_studio.server.view import keypoint_view as KV


@pytest.fixture
def view():
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    queue = C.CommandQueue()
    yield KV.KeypointView(server, queue), queue
    server.stop()


def drag(view, name, phase, pos, client=7):
    gizmo = view.gizmos[name]
    gizmo.position = pos  # what viser does with the client's pose before calling back
    event = SimpleNamespace(client_id=client, phase=phase, target=gizmo)
    asyncio.run(view._make_drag_callback(name)(event))


def apply_all(session, queue):
    for c in queue.drain():
        session.apply(c)


def test_drag_sends_commands_and_the_view_never_moves_a_held_gizmo(view, session, monkeypatch):
    kv, queue = view
    session.tick()
    kv.update(session)
    i = F.KP5.index("left_wrist")
    start = session.resolution.requested_w[i]
    np.testing.assert_allclose(kv.gizmos["left_wrist"].position, start, atol=1e-6)  # sits on its target

    drag(kv, "left_wrist", "start", start)
    grabbed = start + [0.10, 0.05, 0.10]
    drag(kv, "left_wrist", "update", grabbed)
    assert kv.is_held("left_wrist")
    # The robot moves and the target changes; the held gizmo must stay where the user has it.
    for _ in range(3):
        session.tick()
        kv.update(session)
        np.testing.assert_allclose(kv.gizmos["left_wrist"].position, grabbed)
    apply_all(session, queue)
    session.tick()
    np.testing.assert_allclose(session.live_source.get("left_wrist"), grabbed)

    dropped = start + [0.15, 0.0, 0.2]
    drag(kv, "left_wrist", "end", dropped)
    kv.update(session)  # the drop is not applied yet: no jump back to the previous target
    np.testing.assert_allclose(kv.gizmos["left_wrist"].position, dropped)
    apply_all(session, queue)
    session.tick()
    monkeypatch.setattr(time, "monotonic", lambda: 1e12)  # after the release grace
    assert not kv.is_held("left_wrist")
    kv.update(session)
    np.testing.assert_allclose(kv.gizmos["left_wrist"].position, dropped)
    np.testing.assert_allclose(kv.targets["left_wrist"].position, session.commanded_w[i])


def test_disabled_keypoint_gizmo_follows_the_robot_and_markers_hide(view, session):
    kv, queue = view
    session.apply(C.SetMaskMode("torso"))
    for _ in range(5):
        session.tick()
    kv.update(session)
    a = session.achieved_w()
    for name in ("left_wrist", "right_ankle"):
        i = F.KP5.index(name)
        np.testing.assert_allclose(kv.gizmos[name].position, a[i], atol=1e-6)
        assert kv.targets[name].visible is False
    assert kv.targets["torso"].visible is True
    pts = kv.error_lines.points
    np.testing.assert_allclose(pts[0, 1], session.commanded_w[0], atol=1e-6)  # torso: achieved -> target


def test_a_torso_drag_moves_the_gizmos_of_the_hands_it_carries(view, session):
    kv, queue = view
    session.tick()
    kv.update(session)
    before = {k: np.array(kv.gizmos[k].position) for k in ("left_wrist", "right_wrist", "left_ankle")}
    start = np.array(kv.gizmos["torso"].position)
    drag(kv, "torso", "start", start)
    drag(kv, "torso", "end", start + [0.0, 0.0, -0.15])
    apply_all(session, queue)
    session.tick()
    kv.update(session)
    for k in ("left_wrist", "right_wrist"):
        np.testing.assert_allclose(kv.gizmos[k].position, before[k] + [0.0, 0.0, -0.15], atol=1e-5)
    np.testing.assert_allclose(kv.gizmos["left_ankle"].position, before["left_ankle"], atol=1e-5)
