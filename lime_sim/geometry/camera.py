"""Camera conventions: the one module that converts between frames.

lime_sim uses the **OpenCV** camera frame everywhere (x right, y down, z forward) with a z-up world.
This module owns every conversion to the frames simulators expect:

* OpenGL / PyBullet camera: x right, y up, z backward → ``T_world_gl = T_world_cv @ CV_TO_GL``.
* SAPIEN camera: x forward, y left, z up → ``T_world_sapien = T_world_cv @ SAPIEN_TO_CV``.

Pixel centres: OpenCV puts pixel (u, v)'s centre at integer coordinates; OpenGL rasterises pixel i
over [i, i + 1). The projection matrix built here accounts for that half-pixel, so a world point
projected with :func:`project` lands on the same pixel the renderer draws it on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lime_sim.geometry.se3 import inv

#: Change of basis OpenCV camera → OpenGL camera (flip y and z). Its own inverse.
CV_TO_GL = np.diag([1.0, -1.0, -1.0, 1.0])
#: Columns: the SAPIEN camera axes (forward, left, up) written in OpenCV camera coordinates.
SAPIEN_TO_CV = np.array(
    [[0.0, -1.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels (OpenCV convention, pixel centres at integers)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"Intrinsics: width and height must be positive, got {self.width}×{self.height}")
        if not (self.fx > 0 and self.fy > 0):
            raise ValueError(f"Intrinsics: focal lengths must be positive, got fx={self.fx}, fy={self.fy}")

    @classmethod
    def from_focal(cls, width: int, height: int, f: float) -> Intrinsics:
        """Square pixels and a centred principal point (the benchmark camera)."""
        return cls(width, height, float(f), float(f), (width - 1) / 2.0, (height - 1) / 2.0)

    @classmethod
    def from_K(cls, K: ArrayLike, width: int, height: int) -> Intrinsics:
        K = np.asarray(K, dtype=np.float64)
        return cls(width, height, K[0, 0], K[1, 1], K[0, 2], K[1, 2])

    @property
    def K(self) -> NDArray[np.float64]:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def vfov(self) -> float:
        """Vertical field of view in radians."""
        return 2.0 * float(np.arctan(self.height / (2.0 * self.fy)))

    @property
    def hfov(self) -> float:
        return 2.0 * float(np.arctan(self.width / (2.0 * self.fx)))

    def scaled(self, width: int, height: int) -> Intrinsics:
        """The same camera at another resolution (principal point scaled about pixel edges)."""
        sx, sy = width / self.width, height / self.height
        return Intrinsics(
            width, height, self.fx * sx, self.fy * sy, (self.cx + 0.5) * sx - 0.5, (self.cy + 0.5) * sy - 0.5
        )

    def to_dict(self) -> dict[str, float]:
        return {"width": self.width, "height": self.height, "fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy}


def project(points_world: ArrayLike, K: ArrayLike, T_world_cam: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """OpenCV projection of (N, 3) world points → (N, 2) pixels (u, v) and (N,) depth z_cam."""
    p = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
    T_cam_world = inv(T_world_cam)
    pc = p @ T_cam_world[:3, :3].T + T_cam_world[:3, 3]
    z = pc[:, 2]
    Km = np.asarray(K, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = (pc[:, :2] / z[:, None]) @ Km[:2, :2].T + Km[:2, 2]
    return uv, z


def backproject(depth: ArrayLike, K: ArrayLike, T_world_cam: ArrayLike | None = None, stride: int = 1) -> np.ndarray:
    """Depth image (H, W) metres → (N, 3) points (world if ``T_world_cam`` given), skipping depth ≤ 0."""
    d = np.asarray(depth, dtype=np.float64)[::stride, ::stride]
    H, W = d.shape
    v, u = np.mgrid[0:H, 0:W]
    u = u * stride
    v = v * stride
    Kt = np.asarray(K, dtype=np.float64)
    m = np.isfinite(d) & (d > 0)
    z = d[m]
    x = (u[m] - Kt[0, 2]) / Kt[0, 0] * z
    y = (v[m] - Kt[1, 2]) / Kt[1, 1] * z
    pts = np.stack([x, y, z], axis=1)
    if T_world_cam is not None:
        T = np.asarray(T_world_cam, dtype=np.float64)
        pts = pts @ T[:3, :3].T + T[:3, 3]
    return pts



def pointer_pixel(shape: tuple[int, ...], u: float, v: float) -> tuple[int, int]:
    """The pixel ``(x, y)`` of a pointer ``(u, v)`` in [−1, 1] (x right, y down) that spans an image of ``shape``
    (H, W, ...) from the left / top pixel to the right / bottom one; clipped to the image."""
    H, W = int(shape[0]), int(shape[1])
    x = round((float(np.clip(u, -1, 1)) + 1) / 2 * (W - 1))
    y = round((float(np.clip(v, -1, 1)) + 1) / 2 * (H - 1))
    return x, y


def pointed_depth(depth: ArrayLike, u: float, v: float, window: float = 0.03) -> float:
    """Median depth (m) of the window at the pointer's pixel (:func:`pointer_pixel`); ``window``: the window's
    half-size as a fraction of the image width (at least one pixel); pixels without a return are left out; inf if
    none."""
    d = np.asarray(depth, dtype=np.float64)
    if d.ndim != 2 or not d.size or not (np.isfinite(u) and np.isfinite(v)):
        return float("inf")
    x, y = pointer_pixel(d.shape, u, v)
    h = max(1, round(window * d.shape[1]))
    win = d[max(0, y - h): y + h + 1, max(0, x - h): x + h + 1]
    ok = win[np.isfinite(win) & (win > 0)]
    return float(np.median(ok)) if ok.size else float("inf")


def pointer_point(depth_m: float, u: float, v: float, K: ArrayLike, T_world_cam: ArrayLike,
                  shape: tuple[int, ...]) -> np.ndarray | None:
    """The world point at the pointer's pixel (:func:`pointer_pixel` over an image of ``shape``) ``depth_m`` ahead
    of the camera (depth along the optical axis); None when the depth is not a finite positive number."""
    if not (np.isfinite(depth_m) and depth_m > 0 and np.isfinite(u) and np.isfinite(v)):
        return None
    x, y = pointer_pixel(shape, u, v)
    Kt = np.asarray(K, dtype=np.float64)
    pc = np.array([(x - Kt[0, 2]) / Kt[0, 0] * depth_m, (y - Kt[1, 2]) / Kt[1, 1] * depth_m, depth_m])
    T = np.asarray(T_world_cam, dtype=np.float64)
    return T[:3, :3] @ pc + T[:3, 3]


def pointed_point(depth: ArrayLike, K: ArrayLike, T_world_cam: ArrayLike, u: float, v: float,
                  window: float = 0.03) -> np.ndarray | None:
    """The world point the pointer ``(u, v)`` shows in a depth image: :func:`pointer_point` at
    :func:`pointed_depth`; None without a return there."""
    d = np.asarray(depth)
    return pointer_point(pointed_depth(d, u, v, window), u, v, K, T_world_cam, d.shape)


def cv_to_gl_pose(T_world_cv: ArrayLike) -> np.ndarray:
    """Camera pose in the OpenGL camera convention."""
    return np.asarray(T_world_cv, dtype=np.float64) @ CV_TO_GL


def gl_to_cv_pose(T_world_gl: ArrayLike) -> np.ndarray:
    return np.asarray(T_world_gl, dtype=np.float64) @ CV_TO_GL


def cv_to_sapien_pose(T_world_cv: ArrayLike) -> np.ndarray:
    """Camera pose in SAPIEN's camera convention (x forward, y left, z up)."""
    return np.asarray(T_world_cv, dtype=np.float64) @ SAPIEN_TO_CV


def sapien_to_cv_pose(T_world_sapien: ArrayLike) -> np.ndarray:
    return np.asarray(T_world_sapien, dtype=np.float64) @ inv(SAPIEN_TO_CV)


def gl_view_matrix(T_world_cam: ArrayLike) -> list[float]:
    """PyBullet/OpenGL view matrix (column-major, 16 floats) for an OpenCV camera pose."""
    view = inv(cv_to_gl_pose(T_world_cam))
    return [float(x) for x in view.flatten(order="F")]


#: Offset between an OpenCV pixel coordinate and the rasteriser's sample position, per renderer:
#: OpenGL (PyBullet's EGL plugin) samples pixel i at i + 0.5 in both axes; PyBullet's TinyRenderer
#: samples columns at i and rows at i + 1 (measured: tests/test_world.py projects a sphere and a
#: floor through both renderers and compares with the OpenCV model).
#: SAPIEN 3 (Vulkan) takes an OpenCV K whose pixel centres sit at i + 0.5, and samples there
#: (measured: tests/test_sapien.py projects a sphere and a floor through SAPIEN and compares).
PIXEL_OFFSET: dict[str, tuple[float, float]] = {"opengl": (0.5, 0.5), "tiny": (0.0, 1.0), "sapien": (0.5, 0.5)}


def sapien_intrinsics(intr: Intrinsics) -> tuple[float, float, float, float]:
    """(fx, fy, cx, cy) to hand to a SAPIEN camera so that it draws exactly the OpenCV camera ``intr``."""
    dx, dy = PIXEL_OFFSET["sapien"]
    return intr.fx, intr.fy, intr.cx + dx, intr.cy + dy


def gl_projection_matrix(
    intr: Intrinsics, near: float = 0.02, far: float = 30.0, pixel_offset: tuple[float, float] = (0.5, 0.5)
) -> list[float]:
    """PyBullet/OpenGL projection matrix (column-major) reproducing the OpenCV intrinsics exactly.

    Derived from u = fx·x/z + cx with OpenCV pixel centres at integers; ``pixel_offset`` is where
    the renderer samples pixel i (see :data:`PIXEL_OFFSET`)."""
    W, H = intr.width, intr.height
    cx_gl, cy_gl = intr.cx + pixel_offset[0], intr.cy + pixel_offset[1]
    P = np.array(
        [
            [2 * intr.fx / W, 0.0, 1 - 2 * cx_gl / W, 0.0],
            [0.0, 2 * intr.fy / H, 2 * cy_gl / H - 1, 0.0],
            [0.0, 0.0, -(far + near) / (far - near), -2 * far * near / (far - near)],
            [0.0, 0.0, -1.0, 0.0],
        ]
    )
    return [float(x) for x in P.flatten(order="F")]


def linearize_gl_depth(zbuf: ArrayLike, near: float, far: float) -> np.ndarray:
    """OpenGL depth buffer in [0, 1] → metric z-depth along the optical axis (float32, metres).

    Pixels at the far plane (nothing hit) become 0, the "no depth" value used everywhere."""
    z = np.asarray(zbuf, dtype=np.float64)
    d = far * near / (far - (far - near) * z)
    d[z >= 1.0 - 1e-7] = 0.0
    return d.astype(np.float32)


def sample_focal(rng: np.random.Generator, width: int = 640, f_range: tuple[float, float] = (260.0, 350.0)) -> float:
    """Benchmark focal length f ~ U(260, 350) px (for 640-px-wide images; scaled for other widths)."""
    return float(rng.uniform(*f_range)) * width / 640.0
