import numpy as np
import torch

from anybody_studio.motion import quat as Q
from anybody_studio.policy import rotations as R


def _quats(n, seed=0):
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_quaternion_ops_match_the_numpy_motion_helpers():
    a, b = _quats(64, 1), _quats(64, 2)
    v = np.random.default_rng(3).normal(size=(64, 3))
    ta, tb, tv = (torch.as_tensor(x) for x in (a, b, v))
    np.testing.assert_allclose(R.quat_mul(ta, tb).numpy(), Q.multiply(a, b), atol=1e-12)
    np.testing.assert_allclose(R.quat_apply(ta, tv).numpy(), Q.rotate(a, v), atol=1e-12)
    np.testing.assert_allclose(R.quat_to_matrix(ta).numpy(), Q.to_matrix(a), atol=1e-12)
    np.testing.assert_allclose(R.quat_to_axis_angle(ta).numpy(), Q.log(a), atol=1e-9)


def test_inverse_rotation_and_anchor_frame():
    q = torch.as_tensor(_quats(8))
    v = torch.randn(8, 3, dtype=torch.float64)
    torch.testing.assert_close(R.quat_apply_inverse(q, R.quat_apply(q, v)), v)
    pos = torch.randn(8, 3, dtype=torch.float64)
    pts = torch.randn(8, 5, 7, 3, dtype=torch.float64)
    local = R.to_anchor_frame(pos, q, pts)
    back = R.quat_apply(q[:, None, None], local) + pos[:, None, None]
    torch.testing.assert_close(back, pts)
    assert torch.allclose(R.to_anchor_frame(pos, q, pos[:, None]), torch.zeros(8, 1, 3, dtype=torch.float64))


def test_rot6d_is_the_first_two_columns_and_round_trips():
    q = torch.as_tensor(_quats(16))
    m = R.quat_to_matrix(q)
    r6 = R.quat_to_rot6d(q)
    torch.testing.assert_close(r6[:, :3], m[:, :, 0])
    torch.testing.assert_close(r6[:, 3:], m[:, :, 1])
    torch.testing.assert_close(R.rot6d_to_matrix(r6), m)
    # identity relative rotation
    torch.testing.assert_close(
        R.relative_rot6d(q, q), torch.tensor([1.0, 0, 0, 0, 1, 0], dtype=torch.float64).expand(16, 6)
    )


def test_yaw_and_slerp():
    yaw = torch.tensor([0.3, -2.0, 3.0], dtype=torch.float64)
    qz = R.quat_from_axis_angle(torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64).expand(3, 3), yaw)
    torch.testing.assert_close(R.yaw_quat(qz), qz)
    # a pitched body keeps its heading: the yaw of its x axis, not the pitch
    pitch = R.quat_from_axis_angle(torch.tensor([0.0, 1.0, 0.0], dtype=torch.float64).expand(3, 3), yaw / 4)
    torch.testing.assert_close(R.yaw_angle(R.quat_mul(qz, pitch)), yaw)
    a, b = torch.as_tensor(_quats(5, 4)), torch.as_tensor(_quats(5, 5))
    t = torch.full((5,), 0.3, dtype=torch.float64)
    np.testing.assert_allclose(R.quat_slerp(a, b, t).numpy(), Q.slerp(a.numpy(), b.numpy(), t.numpy()), atol=1e-9)
    assert torch.allclose(R.quat_error_angle(a, a), torch.zeros(5, dtype=torch.float64), atol=1e-6)
