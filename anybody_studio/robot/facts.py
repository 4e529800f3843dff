"""The G1's physical facts (shipped as ``data/g1_facts.json``) and the name tables derived from them.

Everything here is plain data: joint/body orders, keypoints, PD gains, action scales and the home
pose. The MuJoCo model is built from these facts in :mod:`anybody_studio.robot.model`.
"""

from __future__ import annotations

import json
import re
from functools import lru_cache
from pathlib import Path

import numpy as np

FACTS_PATH = Path(__file__).with_name("data") / "g1_facts.json"


@lru_cache(maxsize=1)
def load_facts() -> dict:
    """The raw facts dictionary (units m, kg, rad; quaternions w,x,y,z)."""
    with open(FACTS_PATH) as f:
        return json.load(f)


_F = load_facts()

#: The 29 actuated hinge joints in Unitree SDK order (also the MuJoCo model's order).
JOINT_NAMES: tuple[str, ...] = tuple(_F["joint_order_unitree_sdk"])
NUM_JOINTS = len(JOINT_NAMES)
#: All 30 bodies in kinematic-tree (MuJoCo) order; index 0 is the pelvis (root).
BODY_NAMES: tuple[str, ...] = tuple(b["name"] for b in _F["bodies"])
ROOT_BODY = BODY_NAMES[0]
#: The 14 tracking keypoints: keypoint name -> body name (teacher rewards, evaluation).
KEYPOINT_BODIES: dict[str, str] = dict(_F["tracking_keypoints_14"])
KEYPOINT_NAMES: tuple[str, ...] = tuple(KEYPOINT_BODIES)
#: The deployed five-point subset, in token order.
KP5: tuple[str, ...] = tuple(_F["kp5"])
KP5_BODIES: tuple[str, ...] = tuple(KEYPOINT_BODIES[k] for k in KP5)
ANCHOR_BODY: str = _F["anchor_body"]
FOOT_GEOM_PATTERN = re.compile(_F["foot_contact"]["geoms"])
#: Bodies whose contacts are allowed (not penalised as undesired contacts).
CONTACT_ALLOWED_BODIES: tuple[str, ...] = (
    "left_ankle_roll_link",
    "right_ankle_roll_link",
    "left_wrist_yaw_link",
    "right_wrist_yaw_link",
)
FEET_BODIES: tuple[str, ...] = ("left_ankle_roll_link", "right_ankle_roll_link")

_ACT = {a["joint"]: a for a in _F["actuators"]}
_JOINT = {j["name"]: j for j in _F["joints"]}

KP = np.array([_ACT[j]["kp"] for j in JOINT_NAMES])
KD = np.array([_ACT[j]["kd"] for j in JOINT_NAMES])
EFFORT_LIMIT = np.array([_ACT[j]["effort_limit"] for j in JOINT_NAMES])
VELOCITY_LIMIT = np.array([_ACT[j]["velocity_limit"] for j in JOINT_NAMES])
ARMATURE = np.array([_ACT[j]["armature"] for j in JOINT_NAMES])
JOINT_LOWER = np.array([_JOINT[j]["range"][0] for j in JOINT_NAMES])
JOINT_UPPER = np.array([_JOINT[j]["range"][1] for j in JOINT_NAMES])
#: PD-target scale per joint: target = default + ACTION_SCALE * action (0.25 x effort / kp).
ACTION_SCALE = 0.25 * EFFORT_LIMIT / KP

TOTAL_MASS: float = float(_F["total_mass"])
SIM_DT = 0.005
CONTROL_DECIMATION = 4
CONTROL_DT = SIM_DT * CONTROL_DECIMATION


def _home_joint_pos() -> np.ndarray:
    q = np.zeros(NUM_JOINTS)
    for pattern, value in _F["home_keyframe"]["joint_pos"].items():
        rx = re.compile(pattern)
        for i, name in enumerate(JOINT_NAMES):
            if rx.fullmatch(name):
                q[i] = value
    return q


#: Default (home) joint angles, the action offset.
HOME_JOINT_POS = _home_joint_pos()
HOME_ROOT_POS = np.array(_F["home_keyframe"]["root_pos"], dtype=float)


def home_qpos() -> np.ndarray:
    """Full 36-dim qpos of the home keyframe (root xyz, quat wxyz, 29 joints)."""
    return np.concatenate([HOME_ROOT_POS, [1.0, 0.0, 0.0, 0.0], HOME_JOINT_POS])


def body_index(name: str) -> int:
    """Index of a body in :data:`BODY_NAMES` (== MuJoCo body id minus one for the world)."""
    try:
        return BODY_NAMES.index(name)
    except ValueError:
        raise KeyError(f"unknown G1 body {name!r}") from None


#: Body indices of the KP5 keypoints (torso, wrists, ankles) and of the tracking keypoints, in order.
KP5_BODY_IDS: tuple[int, ...] = tuple(body_index(b) for b in KP5_BODIES)
TRACKING_BODY_IDS: tuple[int, ...] = tuple(body_index(b) for b in KEYPOINT_BODIES.values())


def mirror_joint_map() -> tuple[np.ndarray, np.ndarray]:
    """Permutation and sign flips that mirror a joint vector left<->right (about the sagittal plane).

    Roll and yaw joints change sign; pitch joints keep it.
    """
    perm = np.arange(NUM_JOINTS)
    sign = np.ones(NUM_JOINTS)
    for i, name in enumerate(JOINT_NAMES):
        other = name.replace("left_", "@").replace("right_", "left_").replace("@", "right_")
        perm[i] = JOINT_NAMES.index(other)
        if "roll" in name or "yaw" in name:
            sign[i] = -1.0
    return perm, sign
