"""Export and load reconstructions: .ply / .pcd point clouds, .ply / .obj meshes."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

POINT_FORMATS = ("ply", "pcd")
MESH_FORMATS = ("ply", "obj")
#: ``lime-sim export --format``: point clouds as .ply / .pcd, the mesh as .ply (or .obj by the path)
EXPORT_FORMATS = ("ply", "pcd", "mesh")


class ExportPathError(ValueError):
    """An export format and output path that do not go together."""


def export_path(fmt: str, out: str | None, default_dir: str) -> str:
    """The file an export of ``fmt`` writes: ``out`` (its extension must match the format; none: added)
    or a default next to the reconstruction. Raises :class:`ExportPathError` on a mismatch."""
    if fmt not in EXPORT_FORMATS:
        raise ExportPathError(f"unknown format {fmt!r} (known: {', '.join(EXPORT_FORMATS)})")
    allowed = MESH_FORMATS if fmt == "mesh" else (fmt,)
    if out is None:
        return os.path.join(default_dir, "export_mesh.ply" if fmt == "mesh" else f"export.{fmt}")
    ext = os.path.splitext(out)[1].lstrip(".").lower()
    if not ext:
        return f"{out}.{allowed[0]}"
    if ext not in allowed:
        what = "a mesh is written as .ply or .obj" if fmt == "mesh" else f"--format {fmt} writes a .{fmt} file"
        other = {"ply": " (or --format ply)", "pcd": " (or --format pcd)", "obj": " (or --format mesh)"}.get(ext, "")
        raise ExportPathError(f"{what}, but {out!r} ends in .{ext}: change the extension{other}")
    return out


def write_point_cloud(path: str, points: np.ndarray, colors: np.ndarray | None = None) -> str:
    import open3d as o3d

    ext = os.path.splitext(path)[1].lstrip(".").lower()
    if ext not in POINT_FORMATS:
        raise ValueError(f"point clouds are written as {'/'.join(POINT_FORMATS)}, not {ext!r} ({path})")
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    if len(points) == 0:  # Open3D refuses to write an empty cloud; an empty scan is still a valid result
        with open(path, "w") as f:
            if ext == "ply":
                f.write("ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n")
            else:
                f.write("VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 0\nHEIGHT 1\n"
                        "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 0\nDATA ascii\n")
        return path
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, dtype=np.float64)))
    if colors is not None and len(colors):
        pcd.colors = o3d.utility.Vector3dVector(np.asarray(colors, dtype=np.float64))
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    if not o3d.io.write_point_cloud(Path(path), pcd, write_ascii=False):
        raise OSError(f"could not write {path}")
    return path


def read_point_cloud(path: str) -> tuple[np.ndarray, np.ndarray]:
    import open3d as o3d

    if not os.path.exists(path):
        raise FileNotFoundError(path)
    pcd = o3d.io.read_point_cloud(Path(path))
    pts = np.asarray(pcd.points)
    cols = np.asarray(pcd.colors) if pcd.has_colors() else np.zeros((0, 3))
    return pts, cols


def write_mesh(path: str, vertices: np.ndarray, faces: np.ndarray, colors: np.ndarray | None = None) -> str:
    import open3d as o3d

    ext = os.path.splitext(path)[1].lstrip(".").lower()
    if ext not in MESH_FORMATS:
        raise ValueError(f"meshes are written as {'/'.join(MESH_FORMATS)}, not {ext!r} ({path})")
    m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.asarray(vertices, dtype=np.float64)),
                                  o3d.utility.Vector3iVector(np.asarray(faces, dtype=np.int32)))
    if colors is not None and len(colors):
        m.vertex_colors = o3d.utility.Vector3dVector(np.asarray(colors, dtype=np.float64))
    m.compute_vertex_normals()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    if not o3d.io.write_triangle_mesh(Path(path), m):
        raise OSError(f"could not write {path}")
    return path


def read_mesh(path: str) -> tuple[np.ndarray, np.ndarray]:
    import open3d as o3d

    m = o3d.io.read_triangle_mesh(Path(path))
    return np.asarray(m.vertices), np.asarray(m.triangles)
