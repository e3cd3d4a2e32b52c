"""The student's field of view: a 110° cone ahead of the ego, 50 m deep (DESIGN §3).

This is the one FoV test of rogctl: the featurizer, the RoG expert's FoV alignment and the
observability filter all call :func:`in_fov`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rogctl.core.geometry import box_corners, to_local


@dataclass(frozen=True)
class FieldOfView:
    """Horizontal opening and range of the student's camera-like view (paper Sec. 3.4, LEAD)."""

    fov_deg: float = 110.0
    range_m: float = 50.0


FOV = FieldOfView()


def in_fov(ego_pose: np.ndarray, boxes: np.ndarray, fov: FieldOfView = FOV) -> np.ndarray:
    """Which boxes are visible: any corner within the cone (no occlusion model).

    Args:
        ego_pose: ``(3,)`` x, y, yaw of the ego (its centre is the cone apex).
        boxes: ``(N, 5)`` actor boxes.
    Returns:
        ``(N,)`` bool.
    """
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 5)
    if len(boxes) == 0:
        return np.zeros(0, dtype=bool)
    corners = box_corners(boxes).reshape(-1, 2)
    local = to_local(corners, np.asarray(ego_pose, dtype=np.float64)[:3]).reshape(-1, 4, 2)
    dist = np.hypot(local[..., 0], local[..., 1])
    angle = np.abs(np.arctan2(local[..., 1], local[..., 0]))
    half = np.radians(fov.fov_deg) / 2
    return ((dist <= fov.range_m) & (angle <= half)).any(-1)
