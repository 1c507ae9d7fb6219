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


class ReconFileError(ValueError):
    """A reconstruction file (a scan's ``cloud.ply`` or ``mesh.ply``) that is not what its header says: names the
    file and what is wrong (not a PLY, truncated, fewer elements than declared, non-finite points, bad faces)."""


#: bytes of each PLY scalar type
_PLY_SIZES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2, "int16": 2, "uint16": 2,
              "int": 4, "uint": 4, "int32": 4, "uint32": 4, "float": 4, "float32": 4, "double": 8, "float64": 8}
_MAX_PLY_HEADER = 64 * 1024


def ply_header(path: str) -> dict:
    """The header of a PLY file: ``{"format", "body_offset", "elements": [(name, count, stride or None)]}`` (stride:
    bytes per element of a binary file with fixed-size properties, None for list properties or ASCII). Raises
    :class:`ReconFileError` for a file that is not a PLY or has a malformed header."""
    with open(path, "rb") as f:
        head = f.read(_MAX_PLY_HEADER)
    if not head.startswith(b"ply"):
        raise ReconFileError(f"{path}: not a PLY file (it does not start with 'ply')")
    end = head.find(b"end_header")
    if end < 0:
        raise ReconFileError(f"{path}: the PLY header has no end_header in its first {_MAX_PLY_HEADER // 1024} KiB")
    nl = head.find(b"\n", end)
    body_offset = len(head) if nl < 0 else nl + 1
    fmt: str | None = None
    elements: list[tuple[str, int, list[int | None]]] = []  # name, count, [bytes per element; None: a list]
    try:
        lines = head[:end].decode("ascii").splitlines()
    except UnicodeDecodeError:
        raise ReconFileError(f"{path}: the PLY header is not ASCII text") from None
    for ln in lines[1:]:
        w = ln.split()
        if not w or w[0] in ("comment", "obj_info"):
            continue
        if w[0] == "format" and len(w) >= 2:
            fmt = w[1]
        elif w[0] == "element" and len(w) == 3:
            try:
                n = int(w[2])
            except ValueError:
                raise ReconFileError(f"{path}: PLY element {w[1]!r} has the count {w[2]!r}, not a number") from None
            if n < 0:
                raise ReconFileError(f"{path}: PLY element {w[1]!r} has a negative count {n}")
            elements.append((w[1], n, [0]))
        elif w[0] == "property" and elements:
            stride = elements[-1][2]
            if w[1] == "list" or stride[0] is None:
                stride[0] = None
            elif w[1] in _PLY_SIZES:
                stride[0] += _PLY_SIZES[w[1]]
            else:
                raise ReconFileError(f"{path}: PLY property type {w[1]!r} is unknown")
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise ReconFileError(f"{path}: the PLY header names no known format (got {fmt!r})")
    return {"format": fmt, "body_offset": body_offset,
            "elements": [(n, c, (st[0] if fmt != "ascii" else None)) for n, c, st in elements]}


def _check_ply_body(path: str, header: dict) -> None:
    """A binary PLY whose fixed-size elements before the first list property need more bytes than the file has is
    truncated (Open3D would read what is there and say nothing)."""
    if header["format"] == "ascii":
        return
    need = 0
    for name, count, stride in header["elements"]:
        if stride is None:
            break
        need += count * stride
        have = os.path.getsize(path) - header["body_offset"]
        if have < need:
            raise ReconFileError(f"{path}: truncated: the header declares {count} {name} elements "
                                 f"({need:,} bytes of data), the file holds {max(have, 0):,}")


def _checked_header(path: str) -> dict | None:
    """The header of an existing reconstruction file, checked against the file's size when it is a PLY (None for
    other formats); FileNotFoundError or :class:`ReconFileError` otherwise."""
    if not os.path.exists(path):
        raise FileNotFoundError(path)
    if not path.lower().endswith(".ply"):
        return None
    header = ply_header(path)
    _check_ply_body(path, header)
    return header


def _count(header: dict, name: str) -> int | None:
    return next((c for n, c, _ in header["elements"] if n == name), None)


def read_point_cloud(path: str) -> tuple[np.ndarray, np.ndarray]:
    """Points (N, 3) and colours (N, 3) or (0, 3) of a .ply or .pcd cloud. A PLY is checked against its header
    (truncated, fewer points than declared) and every point must be finite: :class:`ReconFileError` otherwise."""
    import open3d as o3d

    header = _checked_header(path)
    pcd = o3d.io.read_point_cloud(Path(path))
    pts = np.asarray(pcd.points)
    cols = np.asarray(pcd.colors) if pcd.has_colors() else np.zeros((0, 3))
    want = _count(header, "vertex") if header else None
    if want is not None and len(pts) != want:
        raise ReconFileError(f"{path}: the header declares {want} points, {len(pts)} could be read (a corrupt file)")
    if len(pts) and not np.isfinite(pts).all():
        raise ReconFileError(f"{path}: {int((~np.isfinite(pts).all(axis=1)).sum())} points are not finite")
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
    """Vertices (V, 3) and triangles (F, 3) of a .ply or .obj mesh. A PLY is checked against its header (truncated,
    fewer vertices or faces than declared); vertices must be finite and faces index existing vertices:
    :class:`ReconFileError` otherwise."""
    import open3d as o3d

    header = _checked_header(path)
    m = o3d.io.read_triangle_mesh(Path(path))
    v, f = np.asarray(m.vertices), np.asarray(m.triangles)
    if header is not None:
        for name, got in (("vertex", len(v)), ("face", len(f))):
            want = _count(header, name)
            if want is not None and got != want:
                raise ReconFileError(f"{path}: the header declares {want} {name} elements, {got} could be read "
                                     "(a corrupt file)")
    if len(v) and not np.isfinite(v).all():
        raise ReconFileError(f"{path}: {int((~np.isfinite(v).all(axis=1)).sum())} vertices are not finite")
    if len(f) and (f.min() < 0 or f.max() >= len(v)):
        raise ReconFileError(f"{path}: faces index vertices outside 0 … {len(v) - 1}")
    return v, f
