"""Joint-angle error sums: signed mean and RMS per joint, pooled over episodes by their ticks."""

import numpy as np
import pytest

from anybody_studio.robot import facts as F
from trainer.eval.joint_errors import JointErrorSums, joint_error_markdown

YAW = F.JOINT_NAMES.index("left_hip_yaw_joint")


def test_mean_rms_and_worst_joints_pool_the_ticks_of_every_episode():
    a = np.zeros((3, F.NUM_JOINTS))
    a[:, YAW] = 0.6  # a steady twist
    b = np.zeros((1, F.NUM_JOINTS))
    b[0, YAW] = -0.6
    b[0, 0] = 0.2
    pooled = JointErrorSums.pooled([JointErrorSums.of_series(a), JointErrorSums.of_series(b)])
    assert pooled.ticks == 4
    assert pooled.mean()[YAW] == pytest.approx(0.3) and pooled.rms()[YAW] == pytest.approx(0.6)
    assert pooled.overall_rms() == pytest.approx(np.sqrt((4 * 0.36 + 0.04) / (4 * F.NUM_JOINTS)))
    name, mean, rms = pooled.worst()[0]
    assert (name, mean, rms) == ("left_hip_yaw_joint", pytest.approx(0.3), pytest.approx(0.6))
    assert pooled.worst()[1][0] == F.JOINT_NAMES[0]
    d = pooled.to_dict()
    assert d["ticks"] == 4 and set(d["per_joint"]) == set(F.JOINT_NAMES)
    row = joint_error_markdown([("Full Body", pooled)])[-2]
    assert row.startswith("| Full Body | ") and "left_hip_yaw +0.30 / 0.60" in row


def test_non_finite_ticks_are_skipped_and_bad_shapes_refused():
    x = np.full((2, F.NUM_JOINTS), 0.1)
    x[1, 4] = np.nan  # a diverged tick
    s = JointErrorSums.of_series(x)
    assert s.ticks == 1 and s.rms() == pytest.approx(np.full(F.NUM_JOINTS, 0.1))
    with pytest.raises(ValueError, match="joint offsets"):
        JointErrorSums.of_series(np.zeros((5, 3)))
