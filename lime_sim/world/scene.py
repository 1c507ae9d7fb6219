"""Built scenes: a validated :class:`SceneSpec` resolved into world-frame geometry.

:func:`build_scene` places every object (floor / wall / on another object), cuts door openings
into the walls, checks that everything fits, and assigns instance ids. The resulting
:class:`Scene` is the single source of geometry for the backends (what they render), the
semantic registry (names, categories, colours, AABBs, ground-truth meshes), the scene point cloud
(collision-aware success) and the occupancy grid (base planning).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import cast

import numpy as np
import trimesh

from lime_sim.geometry.se3 import make_T, rot_z
from lime_sim.registry import did_you_mean
from lime_sim.world.assets import COLORS, Part, asset, build_parts, color_rgb
from lime_sim.world.occupancy import OccupancyGrid
from lime_sim.world.spec import WALL_THICKNESS, ObjectSpec, RobotSpawn, RoomSpec, SceneError, SceneSpec

STRUCTURE_CATEGORIES = ("floor", "wall", "ceiling")
#: Instance ids of robots start here (scene objects and structure use 1 … ROBOT_ID_BASE-1).
ROBOT_ID_BASE = 10_000
#: what :func:`footprint_blockers` names for cells outside every room
OUTSIDE_ROOMS = "the outside of every room"


@functools.lru_cache(maxsize=16)
def load_mesh_asset(path: str) -> trimesh.Trimesh:
    """A normalised mesh asset (z-up, base at z = 0, 1 m tall), cached."""
    m = trimesh.load(path, force="mesh", process=True)
    if not isinstance(m, trimesh.Trimesh) or len(m.faces) == 0:
        raise SceneError(f"{path}: mesh asset could not be loaded")
    return m


def part_mesh(part: Part) -> trimesh.Trimesh:
    """Triangle mesh of a part in its own (part-centre) frame."""
    if part.kind == "box":
        return trimesh.creation.box(extents=part.size)
    if part.kind == "cylinder":
        return trimesh.creation.cylinder(radius=part.size[0] / 2, height=part.size[2], sections=24)
    if part.kind == "sphere":
        return trimesh.creation.icosphere(subdivisions=2, radius=part.size[0] / 2)
    if part.kind == "mesh":
        m = load_mesh_asset(part.mesh_path).copy()
        m.apply_scale(part.size[2])
        return m
    raise ValueError(f"unknown part kind {part.kind!r}")


def part_local_bounds(part: Part) -> np.ndarray:
    """(8, 3) corners of the part's box in its own frame (meshes: their scaled bounds)."""
    if part.kind == "mesh":
        lo, hi = load_mesh_asset(part.mesh_path).bounds * part.size[2]
    else:
        half = np.asarray(part.size) / 2
        lo, hi = -half, half
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


@dataclass
class Instance:
    """One semantic instance: an object, a wall piece, a floor or a ceiling."""

    id: int
    name: str
    category: str
    color: str
    room: str | None
    T_world_obj: np.ndarray
    size: tuple[float, float, float]
    parts: list[tuple[Part, np.ndarray]]  # (part, T_world_part)
    parent: str | None = None
    placement: str = "floor"

    @property
    def is_structure(self) -> bool:
        return self.category in STRUCTURE_CATEGORIES

    @functools.cached_property
    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        pts = np.concatenate([c @ T[:3, :3].T + T[:3, 3] for p, T in self.parts for c in [part_local_bounds(p)]])
        return pts.min(axis=0), pts.max(axis=0)

    @property
    def center(self) -> np.ndarray:
        lo, hi = self.aabb
        return (lo + hi) / 2

    @property
    def top_z(self) -> float:
        return float(self.aabb[1][2])

    def mesh(self) -> trimesh.Trimesh:
        """Ground-truth surface mesh in world coordinates (what the renderer draws)."""
        ms = []
        for p, T in self.parts:
            m = part_mesh(p)
            m.apply_transform(T)
            ms.append(m)
        return cast(trimesh.Trimesh, trimesh.util.concatenate(ms))

    def rgb(self) -> tuple[float, float, float]:
        return COLORS.get(self.color, COLORS["grey"])

    def describe(self) -> str:
        return f"{self.name} ({self.category})"


@dataclass
class Scene:
    """A built scene: rooms, instances and derived geometry."""

    spec: SceneSpec
    instances: list[Instance]
    wall_height: float
    _cache: dict = field(default_factory=dict, repr=False)

    # ----- semantic registry ---------------------------------------------------------------
    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def rooms(self) -> list[RoomSpec]:
        return self.spec.rooms

    def by_id(self, iid: int) -> Instance:
        for inst in self.instances:
            if inst.id == iid:
                return inst
        raise KeyError(f"no instance with id {iid} in scene {self.name!r}")

    def by_name(self, name: str) -> Instance:
        for inst in self.instances:
            if inst.name == name:
                return inst

        hint = did_you_mean(name, [i.name for i in self.objects], cutoff=0.6)
        raise KeyError(f"no object named {name!r} in scene {self.name!r}{hint}")

    def resolve_name(self, words: str) -> str:
        """The name of the one object that ``words`` name, as a user types a target: the exact name; else the same
        words without case, extra spaces or a leading article ("The Steel Fridge", "the steel fridge"); else the
        one object whose name ends with the words ("fridge" → "steel fridge"), or whose category (or one of its
        synonyms), alone or after its colour, they are ("couch", "blue bed"). KeyError when no object or more than
        one object fits, naming the candidates; the scene is not changed."""
        names = [o.name for o in self.objects]
        if words in names:
            return words
        norm = _plain(words)
        if not norm:
            raise KeyError(f"an empty target name for scene {self.name!r}")
        exact = sorted({n for n in names if _plain(n) == norm})
        if len(exact) == 1:
            return exact[0]
        fits = sorted({o.name for o in self.objects if _names(norm, o)})
        if len(fits) == 1:
            return fits[0]
        if len(fits) > 1 or len(exact) > 1:
            both = exact or fits
            raise KeyError(f"{words!r} names {len(both)} objects in scene {self.name!r}: {', '.join(both)}; "
                           "give the full name")
        hint = did_you_mean(words, names, cutoff=0.6)
        raise KeyError(f"no object named {words!r} in scene {self.name!r}{hint}")

    @property
    def objects(self) -> list[Instance]:
        """Non-structural instances (furniture and small objects)."""
        return [i for i in self.instances if not i.is_structure]

    def spawn(self, index: int) -> RobotSpawn:
        """The robot spawn ``robots[index]`` (a run config's ``robot_index``); out of range: a :class:`SceneError`
        naming the scene, the index and the spawns there are (never the nearest one silently)."""
        n = len(self.spec.robots)
        if isinstance(index, bool) or not isinstance(index, int | np.integer) or not 0 <= index < n:
            have = (f"has {n} robot spawn{'s' if n != 1 else ''} (robots[0]" + (f" … robots[{n - 1}]" if n > 1 else "")
                    + f": {', '.join(repr(r.name) for r in self.spec.robots[:5])}{', …' if n > 5 else ''}); give 0"
                    + (f" … {n - 1}" if n > 1 else "")) if n else "has no robot spawn (a `robots:` entry); give a start pose"
            raise SceneError(f"robot_index {index!r}: scene {self.name!r} {have}")
        return self.spec.robots[int(index)]

    def room_of(self, xy: np.ndarray) -> RoomSpec | None:
        x, y = float(xy[0]), float(xy[1])
        for r in self.rooms:
            x0, y0, x1, y1 = r.footprint
            if x0 <= x <= x1 and y0 <= y <= y1:
                return r
        return None

    def children_of(self, name: str) -> list[Instance]:
        return [i for i in self.instances if i.parent == name]

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        fp = np.array([r.footprint for r in self.rooms])
        lo = np.array([fp[:, 0].min(), fp[:, 1].min(), 0.0])
        hi = np.array([fp[:, 2].max(), fp[:, 3].max(), self.wall_height])
        return lo, hi

    # ----- derived geometry ----------------------------------------------------------------
    def point_cloud(self, density: float = 400.0, seed: int = 0) -> np.ndarray:
        """Points sampled on every surface (≈ ``density`` per m²), cached; for clearance checks."""
        key = ("pc", density, seed)
        if key not in self._cache:
            rng = np.random.default_rng(seed)
            pts = []
            for inst in self.instances:
                m = inst.mesh()
                n = max(8, int(m.area * density))
                # uniform over area, seeded
                tri = m.triangles
                areas = m.area_faces
                idx = rng.choice(len(tri), size=n, p=areas / areas.sum())
                r1, r2 = rng.random(n), rng.random(n)
                s = np.sqrt(r1)
                a, b, c = tri[idx, 0], tri[idx, 1], tri[idx, 2]
                pts.append(a * (1 - s)[:, None] + b * (s * (1 - r2))[:, None] + c * (s * r2)[:, None])
            self._cache[key] = np.concatenate(pts).astype(np.float64)
        return self._cache[key]

    def kdtree(self):
        if "kd" not in self._cache:
            from scipy.spatial import cKDTree

            self._cache["kd"] = cKDTree(self.point_cloud())
        return self._cache["kd"]

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Distance (m) from each (N, 3) point to the scene point cloud."""
        d, _ = self.kdtree().query(np.asarray(points, dtype=np.float64).reshape(-1, 3))
        return d

    def occupancy(self, resolution: float = 0.05, band: tuple[float, float] = (0.05, 1.0), conservative: bool = False) -> OccupancyGrid:
        """Occupancy grid of everything intersecting the height ``band`` (cached).

        The default (cell centres inside a footprint, band 0.05–1.0 m) is the grid the scene generator
        accepts scenes with and the benchmark draws from; it can miss thin parts (a lamp's pole) and
        low ones (its base). ``conservative=True`` marks every cell a footprint touches
        (:func:`lime_sim.world.footprints.conservative_grid`): the grid to plan a body on, with
        ``band`` the heights it sweeps (:data:`~lime_sim.world.footprints.BODY_BAND`).
        """
        key = ("occ", resolution, tuple(band), conservative)
        if key not in self._cache:
            if conservative:
                from lime_sim.world.footprints import conservative_grid

                self._cache[key] = conservative_grid(self, self.floor_shapes(band), resolution)
            else:
                self._cache[key] = _rasterize(self, resolution, band)
        return self._cache[key]

    def floor_shapes(self, band: tuple[float, float] | None = None):
        """Exact footprints of the parts meeting ``band`` (default :data:`~lime_sim.world.footprints.BODY_BAND`;
        :class:`~lime_sim.world.footprints.FloorShapes`, cached)."""
        from lime_sim.world.footprints import BODY_BAND, floor_shapes

        band = BODY_BAND if band is None else band
        key = ("shapes", tuple(band))
        if key not in self._cache:
            self._cache[key] = floor_shapes(self, (float(band[0]), float(band[1])))
        return self._cache[key]


def grid_frame(scene: Scene, res: float) -> tuple[float, float, np.ndarray, np.ndarray, np.ndarray]:
    """The occupancy grids' common frame: origin (x0, y0) 0.2 m outside the scene bounds, an all-occupied
    (ny, nx) array and the cell-centre coordinates X, Y."""
    lo, hi = scene.bounds
    x0, y0 = lo[0] - 0.2, lo[1] - 0.2
    nx = int(np.ceil((hi[0] + 0.2 - x0) / res))
    ny = int(np.ceil((hi[1] + 0.2 - y0) / res))
    X, Y = np.meshgrid(x0 + (np.arange(nx) + 0.5) * res, y0 + (np.arange(ny) + 0.5) * res)
    return x0, y0, np.ones((ny, nx), dtype=bool), X, Y


def _rasterize(scene: Scene, res: float, band: tuple[float, float]) -> OccupancyGrid:
    x0, y0, _, X, Y = grid_frame(scene, res)
    return OccupancyGrid(x0, y0, res, _blocked(scene, X, Y, band), band)


def _blocked(scene: Scene, X: np.ndarray, Y: np.ndarray, band: tuple[float, float],
             who: list[str] | None = None) -> np.ndarray:
    """The default grid's verdict at cell centres (X, Y): outside every room, or inside the footprint of a part that
    meets ``band`` (walls included). ``who`` collects the names of the instances that block some cell."""
    occ = np.ones(X.shape, dtype=bool)
    if X.size == 0:
        return occ
    for r in scene.rooms:  # room interiors are free …
        a, b, c, d = r.footprint
        occ[(a <= X) & (c >= X) & (b <= Y) & (d >= Y)] = False
    xlo, xhi, ylo, yhi = X.min(), X.max(), Y.min(), Y.max()
    for inst in scene.instances:  # … except where something stands in the band (walls included)
        if inst.category in ("floor", "ceiling"):
            continue
        for p, T in inst.parts:
            corners = part_local_bounds(p) @ T[:3, :3].T + T[:3, 3]
            if corners[:, 2].max() < band[0] or corners[:, 2].min() > band[1]:
                continue
            if p.kind in ("cylinder", "sphere"):
                r_ = p.size[0] / 2
                if T[0, 3] + r_ < xlo or T[0, 3] - r_ > xhi or T[1, 3] + r_ < ylo or T[1, 3] - r_ > yhi:
                    continue  # the disc it marks misses these cells
                hit = (X - T[0, 3]) ** 2 + (Y - T[1, 3]) ** 2 <= r_**2
            else:  # oriented box footprint (meshes: their bounding box)
                if corners[:, 0].max() < xlo or corners[:, 0].min() > xhi or corners[:, 1].max() < ylo or corners[:, 1].min() > yhi:
                    continue  # the box it marks lies inside its corners' bounds, which miss these cells
                loc = part_local_bounds(p)
                plo, phi = loc.min(axis=0), loc.max(axis=0)
                R = T[:3, :3]
                dx, dy = X - T[0, 3], Y - T[1, 3]
                # local coordinates (z-rotation assumed for footprints; tilted parts use their AABB)
                if abs(R[2, 2]) > 0.999:
                    u = R[0, 0] * dx + R[1, 0] * dy
                    v = R[0, 1] * dx + R[1, 1] * dy
                    hit = (u >= plo[0]) & (u <= phi[0]) & (v >= plo[1]) & (v <= phi[1])
                else:
                    hit = (corners[:, 0].min() <= X) & (corners[:, 0].max() >= X) & (corners[:, 1].min() <= Y) & (corners[:, 1].max() >= Y)
            occ |= hit
            if who is not None and hit.any() and inst.name not in who:
                who.append(inst.name)
    return occ


def footprint_blockers(scene: Scene, x: float, y: float, yaw: float, length: float, width: float,
                       resolution: float = 0.05, band: tuple[float, float] = (0.05, 1.0)) -> list[str]:
    """What blocks a robot's rotated ``length`` × ``width`` footprint at (x, y, yaw) on the scene's default occupancy
    grid (:meth:`Scene.occupancy`, the grid the generator places spawns on): the names of the walls and objects
    under it, and :data:`OUTSIDE_ROOMS`; empty when ``scene.occupancy().footprint_free(...)`` holds.

    Only the cells under the footprint are rasterised (the same cells and the same test as the whole grid), so a
    scene is checked without building its grid."""
    lo, hi = scene.bounds
    x0, y0 = lo[0] - 0.2, lo[1] - 0.2  # grid_frame's origin
    nx = int(np.ceil((hi[0] + 0.2 - x0) / resolution))
    ny = int(np.ceil((hi[1] + 0.2 - y0) / resolution))
    probe = OccupancyGrid(x0, y0, resolution, np.zeros((0, 0), dtype=bool), band)
    cells = np.unique(probe.world_to_cell(probe.footprint_points(x, y, yaw, length, width)), axis=0)
    on = (cells[:, 0] >= 0) & (cells[:, 0] < nx) & (cells[:, 1] >= 0) & (cells[:, 1] < ny)
    ix, iy = cells[on, 0].astype(np.float64), cells[on, 1].astype(np.float64)
    X, Y = x0 + (ix + 0.5) * resolution, y0 + (iy + 0.5) * resolution
    who: list[str] = []
    _blocked(scene, X, Y, band, who)
    if not on.all() or _outside_rooms(scene, X, Y).any():
        who.append(OUTSIDE_ROOMS)
    return who


def _outside_rooms(scene: Scene, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    out = np.ones(X.shape, dtype=bool)
    for r in scene.rooms:
        a, b, c, d = r.footprint
        out &= ~((a <= X) & (c >= X) & (b <= Y) & (d >= Y))
    return out


# ----------------------------------------------------------------------------------------------
# building
# ----------------------------------------------------------------------------------------------

def _footprint(size: tuple[float, float, float], x: float, y: float, yaw: float) -> np.ndarray:
    sx, sy = size[0] / 2, size[1] / 2
    c, s = np.cos(yaw), np.sin(yaw)
    loc = np.array([[-sx, -sy], [sx, -sy], [sx, sy], [-sx, sy]])
    return loc @ np.array([[c, s], [-s, c]]) + [x, y]


def _rects_overlap(a: np.ndarray, b: np.ndarray, tol: float = 0.01) -> bool:
    """Separating-axis test for two convex quads (4, 2); touching within ``tol`` is allowed."""
    for poly in (a, b):
        for i in range(4):
            e = poly[(i + 1) % 4] - poly[i]
            n = np.array([-e[1], e[0]])
            n /= np.linalg.norm(n)
            pa, pb = a @ n, b @ n
            if pa.max() <= pb.min() + tol or pb.max() <= pa.min() + tol:
                return False
    return True


def _actual_size(o: ObjectSpec) -> tuple[float, float, float]:
    a = asset(o.category)
    if o.size is not None:
        return tuple(float(v) for v in o.size)  # type: ignore[return-value]
    return a.size


def _wall_segments(spec: SceneSpec, source: str):
    """Axis-aligned wall pieces (with door openings cut) as (axis, c, a, b, z0, z1, height)."""
    lines: dict[tuple[str, float], list[tuple[float, float, float]]] = {}
    for r in spec.rooms:
        x0, y0, x1, y1 = r.footprint
        for key, a, b in [(("h", y0), x0, x1), (("h", y1), x0, x1), (("v", x0), y0, y1), (("v", x1), y0, y1)]:
            lines.setdefault((key[0], round(key[1], 4)), []).append((a, b, r.height))
    # merge intervals on each line
    merged: dict[tuple[str, float], list[list[float]]] = {}
    for key, ivs in lines.items():
        ivs = sorted(ivs)
        out: list[list[float]] = []
        for a, b, h in ivs:
            if out and a <= out[-1][1] + 1e-6:
                out[-1][1] = max(out[-1][1], b)
                out[-1][2] = max(out[-1][2], h)
            else:
                out.append([a, b, h])
        merged[key] = out
    doors_on: dict[tuple[str, float], list[tuple[float, float, float]]] = {}
    for i, d in enumerate(spec.doors):
        ra, rb = spec.room(d.rooms[0]), spec.room(d.rooms[1])
        found = None
        for (axis, c), _ in merged.items():
            coord, along = (d.at[1], d.at[0]) if axis == "h" else (d.at[0], d.at[1])
            if abs(coord - c) > 0.06:
                continue
            on_a = _on_edge(ra, axis, c, along)
            on_b = _on_edge(rb, axis, c, along)
            if on_a and on_b:
                found = (axis, c, along)
                break
        if found is None:
            raise SceneError(
                f"{source}: doors[{i}]: point {list(d.at)} is not on a wall shared by rooms {d.rooms[0]!r} and {d.rooms[1]!r}"
            )
        axis, c, along = found
        doors_on.setdefault((axis, c), []).append((along - d.width / 2, along + d.width / 2, d.height))
    segs = []
    for (axis, c), line_ivs in merged.items():
        for a, b, h in line_ivs:
            cuts = sorted(x for x in doors_on.get((axis, c), []) if a < x[0] + x[1] and (x[0] + x[1]) / 2 < b)
            cur = a
            ext_lo = True
            for da, db, dh in cuts:
                if da > cur:
                    segs.append((axis, c, cur, da, 0.0, h, ext_lo, False))
                segs.append((axis, c, da, db, dh, h, False, False))  # lintel
                cur = db
                ext_lo = False
            if b > cur:
                segs.append((axis, c, cur, b, 0.0, h, ext_lo, True))
    return segs


def _on_edge(r: RoomSpec, axis: str, c: float, along: float) -> bool:
    x0, y0, x1, y1 = r.footprint
    if axis == "h":
        return (abs(y0 - c) < 0.06 or abs(y1 - c) < 0.06) and x0 < along < x1
    return (abs(x0 - c) < 0.06 or abs(x1 - c) < 0.06) and y0 < along < y1


def build_scene(spec: SceneSpec, source: str | None = None) -> Scene:
    """Resolve placements, check fit and overlap, assign ids, and create the structure."""
    source = source or f"scene {spec.name!r}"
    instances: list[Instance] = []
    by_name: dict[str, Instance] = {}
    floor_rects: list[tuple[str, np.ndarray, tuple[float, float, float, float]]] = []
    next_id = 1
    for i, o in enumerate(spec.objects):
        inst = _place_object(spec, o, f"{source}: objects[{i}] ({o.name!r})", next_id, by_name, floor_rects)
        next_id += 1
        instances.append(inst)
        by_name[o.name] = inst
    # structure: floors, ceilings, walls
    wall_h = max(r.height for r in spec.rooms)
    instances.extend(_room_shells(spec, next_id))
    next_id += 2 * len(spec.rooms)
    walls = _walls(spec, source, next_id)
    instances.extend(walls)
    next_id += len(walls)
    if next_id >= ROBOT_ID_BASE:
        raise SceneError(f"{source}: too many instances ({next_id})")
    scene = Scene(spec, instances, wall_h)
    for i, sp in enumerate(spec.robots):
        _check_spawn(scene, i, sp, source)
    return scene


def _place_object(spec: SceneSpec, o: ObjectSpec, where: str, inst_id: int, by_name: dict[str, Instance],
                  floor_rects: list[tuple[str, np.ndarray, tuple[float, float, float, float]]]) -> Instance:
    """One object of the spec as instance ``inst_id``: its asset and colour checked, its size resolved, placed on
    its parent's top (``by_name``: the objects placed so far) or on the floor (``floor_rects`` grows by it)."""
    try:
        asset(o.category)
        color_rgb(o.color)
    except KeyError as e:
        raise SceneError(f"{where}: {e}") from None
    size = _actual_size(o)
    parts = build_parts(o.category, size)
    if parts[0].kind == "mesh":  # uniform scale: the footprint follows the mesh's shape
        lo, hi = load_mesh_asset(parts[0].mesh_path).bounds * size[2]
        size = (float(hi[0] - lo[0]), float(hi[1] - lo[1]), float(size[2]))
    parent = None
    if o.placement == "top":
        parent = by_name[o.support]  # type: ignore[index]
        T = _place_on_top(o, where, size, parent, by_name)
        room = parent.room
    else:
        T, room = _place_on_floor(spec, o, where, size, floor_rects)
    inst = Instance(
        id=inst_id, name=o.name, category=o.category, color=o.color, room=room, T_world_obj=T, size=size,
        parts=[(p, T @ p.T) for p in parts], parent=parent.name if parent else None, placement=o.placement,
    )
    if o.placement == "top":
        z_top = inst.top_z
        room_h = spec.room(room).height if room else 3.0
        if z_top > room_h - 0.02:
            raise SceneError(f"{where}: reaches {z_top:.2f} m, above the ceiling of room {room!r}")
    return inst


def _place_on_top(o: ObjectSpec, where: str, size: tuple[float, float, float], parent: Instance,
                  by_name: dict[str, Instance]) -> np.ndarray:
    """The pose of an object standing on ``parent``'s top: it fits there and overlaps none of its siblings."""
    if not asset(parent.category).surface:
        raise SceneError(f"{where}: cannot stand on {parent.name!r}: a {parent.category} has no usable top surface")
    dx, dy = o.position or (0.0, 0.0)
    yaw_rel = np.deg2rad(o.yaw)
    psx, psy, psz = parent.size
    fp = _footprint(size, dx, dy, yaw_rel)
    if (np.abs(fp[:, 0]) > psx / 2 + 1e-6).any() or (np.abs(fp[:, 1]) > psy / 2 + 1e-6).any():
        raise SceneError(
            f"{where}: does not fit on {parent.name!r}: its footprint {size[0]:.2f}×{size[1]:.2f} m at offset "
            f"({dx:.2f}, {dy:.2f}) leaves the parent's top ({psx:.2f}×{psy:.2f} m)"
        )
    T = parent.T_world_obj @ make_T(rot_z(yaw_rel), [dx, dy, psz])
    for sib in by_name.values():
        if sib.parent == parent.name:
            sfp = _footprint(sib.size, *_xy_yaw_in(parent.T_world_obj, sib.T_world_obj))
            if _rects_overlap(fp, sfp, tol=0.0):
                raise SceneError(f"{where}: overlaps {sib.name!r} on {parent.name!r}")
    return T


def _place_on_floor(spec: SceneSpec, o: ObjectSpec, where: str, size: tuple[float, float, float],
                    floor_rects: list[tuple[str, np.ndarray, tuple[float, float, float, float]]]) -> tuple[np.ndarray, str]:
    """The pose and room of an object on the floor (against a wall or at a position): it fits in its room, under
    the ceiling, and overlaps no object already on the floor; ``floor_rects`` grows by its footprint."""
    if o.placement == "wall":
        r = spec.room(o.room)  # type: ignore[arg-type]
        x0, y0, x1, y1 = r.inner
        d = size[0] / 2 + 0.005
        al = float(o.along)  # type: ignore[arg-type]
        x, y, yaw = {
            "north": (r.footprint[0] + al, y1 - d, -np.pi / 2),
            "south": (r.footprint[0] + al, y0 + d, np.pi / 2),
            "east": (x1 - d, r.footprint[1] + al, np.pi),
            "west": (x0 + d, r.footprint[1] + al, 0.0),
        }[o.wall]  # type: ignore[index]
    else:
        x, y = o.position  # type: ignore[misc]
        yaw = np.deg2rad(o.yaw)
    fp = _footprint(size, x, y, yaw)
    room_spec = spec.room(o.room) if o.room else _room_containing(spec, (x, y))
    if room_spec is None:
        raise SceneError(f"{where}: position ({x:.2f}, {y:.2f}) lies outside every room")
    ix0, iy0, ix1, iy1 = room_spec.inner
    if (fp[:, 0] < ix0 - 1e-6).any() or (fp[:, 0] > ix1 + 1e-6).any() or (fp[:, 1] < iy0 - 1e-6).any() or (fp[:, 1] > iy1 + 1e-6).any():
        raise SceneError(
            f"{where}: does not fit in room {room_spec.name!r}: its footprint {size[0]:.2f}×{size[1]:.2f} m at "
            f"({x:.2f}, {y:.2f}) leaves the room's interior {[round(v, 2) for v in room_spec.inner]}"
        )
    if size[2] > room_spec.height - 0.05:
        raise SceneError(f"{where}: is {size[2]:.2f} m tall, taller than room {room_spec.name!r} ({room_spec.height} m)")
    # bounding boxes strictly apart cannot overlap: skip the exact test (same verdicts, no quadratic
    # numpy work for a scene with many objects)
    bx0, by0 = fp.min(axis=0)
    bx1, by1 = fp.max(axis=0)
    for other_name, ofp, (ox0, oy0, ox1, oy1) in floor_rects:
        if bx1 < ox0 or ox1 < bx0 or by1 < oy0 or oy1 < by0:
            continue
        if _rects_overlap(fp, ofp):
            raise SceneError(f"{where}: overlaps {other_name!r} on the floor")
    floor_rects.append((o.name, fp, (float(bx0), float(by0), float(bx1), float(by1))))
    return make_T(rot_z(yaw), [x, y, 0.0]), room_spec.name


def _room_shells(spec: SceneSpec, next_id: int) -> list[Instance]:
    """Each room's floor and ceiling slabs, ids from ``next_id`` on (two a room, in the spec's order)."""
    out: list[Instance] = []
    for r in spec.rooms:
        x0, y0, x1, y1 = r.footprint
        cx, cy, sx, sy = (x0 + x1) / 2, (y0 + y1) / 2, x1 - x0, y1 - y0
        for cat, z, col in (("floor", -0.025, r.floor_color), ("ceiling", r.height + 0.025, "white")):
            T = make_T(t=[cx, cy, z])
            p = Part("box", (sx, sy, 0.05), np.eye(4))
            out.append(Instance(next_id, f"{r.name} {cat}", cat, col, r.name, T, (sx, sy, 0.05), [(p, T)], placement="structure"))
            next_id += 1
    return out


def _walls(spec: SceneSpec, source: str, next_id: int) -> list[Instance]:
    """The wall boxes (cut at the doors, a lintel over each), ids from ``next_id`` on."""
    t = WALL_THICKNESS
    out: list[Instance] = []
    for k, (axis, c, a, b, z0, z1, ext_lo, ext_hi) in enumerate(_wall_segments(spec, source)):
        lo = a - (t / 2 if ext_lo else 0.0)
        hi = b + (t / 2 if ext_hi else 0.0)
        length, mid = hi - lo, (lo + hi) / 2
        if length < 1e-3 or z1 - z0 < 1e-3:
            continue
        if axis == "h":
            T, size = make_T(t=[mid, c, (z0 + z1) / 2]), (length, t, z1 - z0)
        else:
            T, size = make_T(t=[c, mid, (z0 + z1) / 2]), (t, length, z1 - z0)
        p = Part("box", size, np.eye(4))
        wall_room = _room_containing(spec, (T[0, 3], T[1, 3]))
        col = wall_room.wall_color if wall_room else "cream"
        out.append(Instance(next_id, f"wall {k}", "wall", col, wall_room.name if wall_room else None, T, size, [(p, T)],
                            placement="structure"))
        next_id += 1
    return out


def _check_spawn(scene: Scene, i: int, sp: RobotSpawn, source: str) -> None:
    """A spawn's robot stands clear: its footprint at the spawn free on the scene's occupancy grid (the grid the
    generator places spawns on: no wall, no furniture, not outside the rooms)."""
    from lime_sim.registry import RegistryError, lookup

    try:
        body = lookup("robot body", sp.robot)  # robots live above the world (lime_sim.embodiment)
    except RegistryError as e:
        raise SceneError(f"{source}: robots[{i}].robot: {e}") from None
    x, y, yaw = sp.pose
    length, width = body.footprint
    hits = footprint_blockers(scene, x, y, np.deg2rad(yaw), length, width)
    if hits:
        more = f" and {len(hits) - 3} more" if len(hits) > 3 else ""
        raise SceneError(f"{source}: robots[{i}].pose: the {sp.robot} robot's footprint {length:g} × {width:g} m at "
                         f"({x:g}, {y:g}, {yaw:g}°) overlaps {', '.join(h if h == OUTSIDE_ROOMS else repr(h) for h in hits[:3])}{more}; a spawn "
                         f"stands clear of walls and furniture")


def _xy_yaw_in(T_world_parent: np.ndarray, T_world_child: np.ndarray) -> tuple[float, float, float]:
    T = np.linalg.inv(T_world_parent) @ T_world_child
    return float(T[0, 3]), float(T[1, 3]), float(np.arctan2(T[1, 0], T[0, 0]))


def _room_containing(spec: SceneSpec, xy: tuple[float, float]) -> RoomSpec | None:
    for r in spec.rooms:
        x0, y0, x1, y1 = r.footprint
        if x0 <= xy[0] <= x1 and y0 <= xy[1] <= y1:
            return r
    return None


_ARTICLES = ("the ", "a ", "an ")


def _plain(words: str) -> str:
    """Lower case, single spaces, no leading article: how two spellings of one name are compared."""
    w = " ".join(str(words).lower().split())
    for a in _ARTICLES:
        if w.startswith(a):
            return w[len(a):]
    return w


def _names(norm: str, o: Instance) -> bool:
    """Whether the plain words ``norm`` name ``o``: the last words of its name, or its category (or a synonym of
    it) alone or after its colour."""
    name = _plain(o.name)
    if name.endswith(" " + norm):
        return True
    try:
        cats = (o.category, *asset(o.category).synonyms)
    except KeyError:  # a category outside the asset library names only itself
        cats = (o.category,)
    color = _plain(o.color)
    return any(norm in (_plain(c), f"{color} {_plain(c)}") for c in cats)

