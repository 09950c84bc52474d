r"""Geometry of the viewer's scene: work-plane poses and the meshes of the allowed sets.

Pure numpy, no meshcat: the triangles of a planar fingertip sector (EQUATIONS.md §B.3), of a
3-D cone sector (§D.4), of a flat band along a path, the pose of a hand goal lifted from the
work plane into 3-D, and the ticks an animation samples.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter

FloatArray = NDArray[np.float64]


def plane_point(plane: Any, xy: FloatArray) -> FloatArray:
    r"""Work-plane point :math:`o_w + x\,e_x + y\,e_y` in the world [m], shape ``(3,)``."""
    return plane.origin + float(xy[0]) * plane.x_axis + float(xy[1]) * plane.y_axis


def pose_in_plane(plane: Any, x: float, y: float, theta: float) -> FloatArray:
    r"""Transform ``(4, 4)``: origin at the plane point, y axis along the heading, z = e_z."""
    heading = math.cos(theta) * plane.x_axis + math.sin(theta) * plane.y_axis
    transform = np.eye(4)
    transform[:3, :3] = np.column_stack([np.cross(heading, plane.normal), heading, plane.normal])
    transform[:3, 3] = plane_point(plane, np.array([x, y]))
    return transform


def sector_mesh(
    sector: Any, plane_x: FloatArray, plane_y: FloatArray, n_arc: int = 24
) -> tuple[FloatArray, NDArray[np.uint32]]:
    r"""Triangles of a planar allowed set (§B.3) in the hand frame.

    The wedge :math:`d_{\min} \le \rho \le d_{\max}`, :math:`|\alpha - \theta_n| \le
    d_\theta`, with the point :math:`\rho(\cos\alpha\,f_x + \sin\alpha\,f_y)`.

    Returns:
        vertices ``(2 (n_arc + 1), 3)`` [m] and faces ``(2 n_arc, 3)``.
    """
    angles = np.linspace(
        sector.center - sector.half_angle, sector.center + sector.half_angle, n_arc + 1
    )
    rays = np.cos(angles)[:, None] * plane_x + np.sin(angles)[:, None] * plane_y
    vertices = np.vstack([sector.d_min * rays, sector.d_max * rays])
    k = np.arange(n_arc)
    outer = k + n_arc + 1
    faces = np.vstack(
        [np.column_stack([k, k + 1, outer + 1]), np.column_stack([k, outer + 1, outer])]
    )
    return vertices, faces.astype(np.uint32)


def cone_mesh(
    cone: Any, n_polar: int = 6, n_azimuth: int = 24
) -> tuple[FloatArray, NDArray[np.uint32]]:
    r"""Triangles of a 3-D allowed set (§D.4) in the hand frame: two caps and the cone side.

    Points :math:`\rho(\cos t\,n + \sin t(\cos p\,u + \sin p\,v))` with
    :math:`t \le d_\theta`, :math:`\rho \in \{d_{\min}, d_{\max}\}`, and the side at
    :math:`t = d_\theta`.

    Returns:
        vertices ``(N, 3)`` [m] and faces ``(M, 3)``.
    """
    n = np.asarray(cone.direction, float)
    u = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    polar = np.linspace(0.0, cone.half_angle, n_polar + 1)
    azimuth = np.linspace(0.0, 2.0 * math.pi, n_azimuth, endpoint=False)
    rays = np.cos(polar)[:, None, None] * n + np.sin(polar)[:, None, None] * (
        np.cos(azimuth)[None, :, None] * u + np.sin(azimuth)[None, :, None] * v
    )
    rays = rays.reshape(-1, 3)  # row t, column p -> index t * n_azimuth + p
    vertices = np.vstack([cone.d_min * rays, cone.d_max * rays])
    faces = []
    p = np.arange(n_azimuth)
    q = (p + 1) % n_azimuth
    for shell in (0, len(rays)):
        for t in range(n_polar):
            a, b = shell + t * n_azimuth + p, shell + (t + 1) * n_azimuth + p
            c, d = shell + t * n_azimuth + q, shell + (t + 1) * n_azimuth + q
            faces += [np.column_stack([a, b, d]), np.column_stack([a, d, c])]
    rim_in, rim_out = n_polar * n_azimuth + p, len(rays) + n_polar * n_azimuth + p
    rim_in_q, rim_out_q = n_polar * n_azimuth + q, len(rays) + n_polar * n_azimuth + q
    faces += [
        np.column_stack([rim_in, rim_out, rim_out_q]),
        np.column_stack([rim_in, rim_out_q, rim_in_q]),
    ]
    return vertices, np.vstack(faces).astype(np.uint32)


def ribbon_mesh(
    points: FloatArray, normal: FloatArray, width: float
) -> tuple[FloatArray, NDArray[np.uint32]]:
    """Triangles of a flat band of ``width`` [m] along a polyline ``(N, 3)``, normal to ``normal``.

    Returns:
        vertices ``(2N, 3)`` [m] and faces ``(2(N - 1), 3)``.
    """
    points = np.asarray(points, float)
    tangent = np.gradient(points, axis=0) if len(points) > 1 else np.zeros_like(points)
    side = np.cross(normal, tangent)
    norms = np.linalg.norm(side, axis=1, keepdims=True)
    side = np.where(norms > 1e-12, side / np.maximum(norms, 1e-12), 0.0)
    vertices = np.vstack([points - 0.5 * width * side, points + 0.5 * width * side])
    k = np.arange(len(points) - 1)
    n = len(points)
    faces = np.vstack(
        [np.column_stack([k, k + 1, k + n + 1]), np.column_stack([k, k + n + 1, k + n])]
    )
    return vertices, faces.astype(np.uint32)


def subsample_indices(times: FloatArray, fps: float) -> NDArray[np.int64]:
    """Tick indices nearest to ``k / fps`` [s], ``k = 0, 1, ...``, always with the last tick."""
    if not (math.isfinite(fps) and fps > 0):
        raise InvalidParameter(f"fps = {fps!r}: expected a positive frame rate [1/s]")
    times = np.asarray(times, float)
    if times.size == 0:
        return np.zeros(0, dtype=np.int64)
    frames = np.arange(0.0, times[-1] - times[0] + 0.5 / fps, 1.0 / fps) + times[0]
    indices = np.unique(np.clip(np.searchsorted(times, frames), 0, times.size - 1))
    return np.unique(np.append(indices, times.size - 1)).astype(np.int64)
