"""Batched torch rotation helpers (quaternions w,x,y,z; any leading batch shape).

The torch counterpart of :mod:`anybody_studio.motion.quat` (numpy). Observation builders, rewards and the
controller use these; keep frame conventions here so every consumer agrees:

* ``quat_apply(q, v)`` rotates ``v`` from the frame of ``q`` into the parent (world) frame;
* ``quat_apply_inverse(q, v)`` expresses a world vector in the frame of ``q``;
* the 6-D rotation representation is the first two *columns* of the rotation matrix, column-major
  ``[R00, R10, R20, R01, R11, R21]`` (Zhou et al. 2019).
"""

from __future__ import annotations

import torch


def quat_normalize(q: torch.Tensor, eps: float = 1e-9) -> torch.Tensor:
    """Unit quaternions."""
    return q / q.norm(dim=-1, keepdim=True).clamp_min(eps)


def quat_conjugate(q: torch.Tensor) -> torch.Tensor:
    """The inverse of unit quaternions."""
    return torch.cat([q[..., :1], -q[..., 1:]], dim=-1)


def quat_mul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``)."""
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        dim=-1,
    )


def quat_apply(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate vectors ``v`` (..., 3) by unit quaternions ``q`` (..., 4) (broadcast)."""
    while q.dim() < v.dim():
        q = q.unsqueeze(0)
    while v.dim() < q.dim():
        v = v.unsqueeze(0)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * torch.linalg.cross(u, v, dim=-1)
    return v + w * t + torch.linalg.cross(u, t, dim=-1)


def quat_apply_inverse(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate vectors by the inverse of ``q``: a world vector expressed in the frame of ``q``."""
    return quat_apply(quat_conjugate(q), v)


def quat_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (..., 3, 3) of unit quaternions."""
    w, x, y, z = q.unbind(-1)
    return torch.stack(
        [
            torch.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], dim=-1),
            torch.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], dim=-1),
            torch.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], dim=-1),
        ],
        dim=-2,
    )


def matrix_to_rot6d(m: torch.Tensor) -> torch.Tensor:
    """The 6-D representation (..., 6): first two columns of ``m``, column-major."""
    return torch.cat([m[..., :, 0], m[..., :, 1]], dim=-1)


def quat_to_rot6d(q: torch.Tensor) -> torch.Tensor:
    """The 6-D representation of unit quaternions."""
    return matrix_to_rot6d(quat_to_matrix(q))


def rot6d_to_matrix(r: torch.Tensor) -> torch.Tensor:
    """Rotation matrices from 6-D representations (Gram-Schmidt on the two columns)."""
    a, b = r[..., :3], r[..., 3:6]
    c0 = a / a.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    b = b - (c0 * b).sum(-1, keepdim=True) * c0
    c1 = b / b.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    c2 = torch.linalg.cross(c0, c1, dim=-1)
    return torch.stack([c0, c1, c2], dim=-1)


def quat_from_axis_angle(axis: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """Quaternions of rotations by ``angle`` (...,) about unit ``axis`` (..., 3)."""
    half = 0.5 * angle[..., None]
    return torch.cat([torch.cos(half), axis * torch.sin(half)], dim=-1)


def quat_to_axis_angle(q: torch.Tensor) -> torch.Tensor:
    """Rotation vectors (axis * angle, angle in [0, pi]) of unit quaternions."""
    q = torch.where(q[..., :1] < 0, -q, q)
    s = q[..., 1:].norm(dim=-1, keepdim=True)
    angle = 2.0 * torch.atan2(s, q[..., :1])
    scale = torch.where(s > 1e-9, angle / s.clamp_min(1e-9), torch.full_like(s, 2.0))
    return q[..., 1:] * scale


def quat_error_angle(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Angle (rad, in [0, pi]) of the rotation taking ``b`` to ``a``."""
    return quat_to_axis_angle(quat_mul(a, quat_conjugate(b))).norm(dim=-1)


def yaw_angle(q: torch.Tensor) -> torch.Tensor:
    """Heading (rad) of ``q``: the rotation about world z of its x axis."""
    w, x, y, z = q.unbind(-1)
    return torch.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def yaw_quat(q: torch.Tensor) -> torch.Tensor:
    """The heading-only (rotation about world z) part of ``q``."""
    yaw = yaw_angle(q)
    zero = torch.zeros_like(yaw)
    return torch.stack([torch.cos(yaw / 2), zero, zero, torch.sin(yaw / 2)], dim=-1)


def quat_slerp(a: torch.Tensor, b: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """Spherical interpolation from ``a`` to ``b`` by fraction ``t`` (...,)."""
    t = t[..., None]
    dot = (a * b).sum(-1, keepdim=True)
    b = torch.where(dot < 0, -b, b)
    dot = dot.abs().clamp(max=1.0)
    theta = torch.acos(dot)
    sin_theta = torch.sin(theta)
    near = sin_theta < 1e-6
    safe = torch.where(near, torch.ones_like(sin_theta), sin_theta)
    wa = torch.where(near, 1.0 - t, torch.sin((1.0 - t) * theta) / safe)
    wb = torch.where(near, t, torch.sin(t * theta) / safe)
    return quat_normalize(wa * a + wb * b)


def to_anchor_frame(anchor_pos_w: torch.Tensor, anchor_quat_w: torch.Tensor, points_w: torch.Tensor) -> torch.Tensor:
    """World points (N, ..., 3) expressed in the anchor frame given by (N, 3) position and (N, 4) orientation."""
    extra = points_w.dim() - 2
    shape = (anchor_pos_w.shape[0],) + (1,) * extra
    pos = anchor_pos_w.reshape(shape + (3,))
    quat = anchor_quat_w.reshape(shape + (4,))
    return quat_apply_inverse(quat, points_w - pos)


def relative_rot6d(frame_quat_w: torch.Tensor, quat_w: torch.Tensor) -> torch.Tensor:
    """6-D representation of orientation ``quat_w`` expressed in the frame ``frame_quat_w``."""
    return quat_to_rot6d(quat_mul(quat_conjugate(frame_quat_w), quat_w))
