"""Seeded procedural apartments: 1–4 rooms joined by doors, furnished by room type (``apartment-varied``: hallways
with rooms off them, L-shaped lounges joined by wide openings, crowded rooms).

``generate_apartment(seed, preset)`` returns a :class:`SceneSpec` (the same type a scene file gives),
so generated scenes can be saved as YAML, edited, and loaded like hand-written ones. Same seed,
same scene. Every scene is validated by :func:`build_scene` and checked for a connected walkway
wide enough for the robot between all rooms; failing layouts are re-drawn from the same seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from lime_sim.registry import did_you_mean
from lime_sim.world.assets import ASSETS, asset
from lime_sim.world.scene import Scene, build_scene
from lime_sim.world.spec import DoorSpec, ObjectSpec, RobotSpawn, RoomSpec, SceneError, SceneSpec


@dataclass(frozen=True)
class Preset:
    name: str
    n_rooms: tuple[int, ...]
    description: str


PRESETS: dict[str, Preset] = {
    p.name: p
    for p in [
        Preset("apartment-1", (1,), "one furnished room (a studio)"),
        Preset("apartment-2", (2,), "two rooms joined by a door"),
        Preset("apartment-3", (3,), "three rooms (a row or an L)"),
        Preset("apartment-4", (4,), "four rooms on a 2×2 grid"),
        Preset("apartment", (1, 2, 3, 4), "1 to 4 rooms, drawn from the seed (the default)"),
        Preset("apartment-varied", (1, 2, 3, 4, 5), "layouts beyond the grid, drawn from the seed: a long hallway with "
               "rooms off it, an L-shaped lounge whose arms a wide opening joins, or rooms crowded with floor lamps "
               "and chairs"),
    ]
}
#: the layouts of the ``apartment-varied`` preset (:func:`_varied_layout`)
VARIED_LAYOUTS = ("hallway", "lshape", "crowded")
DEFAULT_PRESET = "apartment"
ROBOT_CLEARANCE = 0.38  # half the robot's width plus margin: walkways must be at least twice this

FLOOR_COLORS = {"living_room": ("wood", "beige", "light grey"), "kitchen": ("light grey", "white", "beige"),
                "bedroom": ("beige", "wood", "cream"), "office": ("light grey", "wood", "beige"),
                "studio": ("wood", "beige"), "hallway": ("wood", "light grey", "beige")}
WALL_COLORS = ("cream", "white", "beige", "light grey")
SMALL = [c for c, a in ASSETS.items() if a.small and a.generated and c not in ("tv",)]
SCANNED = ["teddy bear", "rubber duck", "bunny", "scanned mug"]


class _Builder:
    def __init__(self, rng: np.random.Generator, rooms: list[RoomSpec], doors: list[DoorSpec]) -> None:
        self.rng = rng
        self.rooms = rooms
        self.doors = doors
        self.objects: list[ObjectSpec] = []
        self.names: set[str] = set()
        self.floor_rects: list[np.ndarray] = []

    def name(self, color: str, category: str) -> str:
        base = f"{color} {category}"
        n, k = base, 2
        while n in self.names:
            n, k = f"{base} {k}", k + 1
        self.names.add(n)
        return n

    def color(self, category: str, avoid: str | None = None) -> str:
        cols = [c for c in asset(category).colors if c != avoid] or list(asset(category).colors)
        return str(self.rng.choice(cols))

    def _door_clear(self, room: RoomSpec, fp: np.ndarray) -> bool:
        for d in self.doors:
            if room.name not in d.rooms:
                continue
            cx, cy = d.at
            # keep a 1.1 m deep, door-wide + 0.3 m corridor free in front of every door
            hw = d.width / 2 + 0.3
            lo = np.array([cx - hw, cy - 1.1])
            hi = np.array([cx + hw, cy + 1.1])
            x0, _y0, x1, _y1 = room.footprint
            if abs(cx - x0) < 0.06 or abs(cx - x1) < 0.06:
                lo, hi = np.array([cx - 1.1, cy - hw]), np.array([cx + 1.1, cy + hw])
            if not (fp[:, 0].max() < lo[0] or fp[:, 0].min() > hi[0] or fp[:, 1].max() < lo[1] or fp[:, 1].min() > hi[1]):
                return False
        return True

    def _fits(self, room: RoomSpec, fp: np.ndarray, gap: float = 0.05) -> bool:
        from lime_sim.world.scene import _rects_overlap

        x0, y0, x1, y1 = room.inner
        if fp[:, 0].min() < x0 or fp[:, 0].max() > x1 or fp[:, 1].min() < y0 or fp[:, 1].max() > y1:
            return False
        if not self._door_clear(room, fp):
            return False
        grown = fp + np.sign(fp - fp.mean(axis=0)) * gap
        return not any(_rects_overlap(grown, o) for o in self.floor_rects)

    def add_floor(self, room: RoomSpec, category: str, x: float, y: float, yaw: float, color: str | None = None,
                  gap: float = 0.05) -> ObjectSpec | None:
        from lime_sim.world.scene import _footprint

        size = asset(category).size
        fp = _footprint(size, x, y, yaw)
        if not self._fits(room, fp, gap):
            return None
        color = color or self.color(category, room.floor_color)
        o = ObjectSpec(name=self.name(color, category), category=category, color=color, placement="floor",
                       room=room.name, position=(float(x), float(y)), yaw=float(np.rad2deg(yaw)))
        self.objects.append(o)
        self.floor_rects.append(fp)
        return o

    def add_wall(self, room: RoomSpec, category: str, tries: int = 12, walls: tuple[str, ...] | None = None) -> ObjectSpec | None:
        sx, sy, _ = asset(category).size
        x0, y0, x1, y1 = room.inner
        for _ in range(tries):
            wall = str(self.rng.choice(walls or ("north", "south", "east", "west")))
            span = (x1 - x0) if wall in ("north", "south") else (y1 - y0)
            if span < sy + 0.2:
                continue
            along_inner = float(self.rng.uniform(sy / 2 + 0.05, span - sy / 2 - 0.05))
            d = sx / 2 + 0.005
            x, y, yaw = {
                "north": (x0 + along_inner, y1 - d, -np.pi / 2), "south": (x0 + along_inner, y0 + d, np.pi / 2),
                "east": (x1 - d, y0 + along_inner, np.pi), "west": (x0 + d, y0 + along_inner, 0.0),
            }[wall]
            o = self.add_floor(room, category, x, y, yaw)
            if o is not None:
                return o
        return None

    def add_on(self, parent: ObjectSpec, category: str, tries: int = 10) -> ObjectSpec | None:
        from lime_sim.world.scene import _footprint, _rects_overlap

        psx, psy, _ = asset(parent.category).size
        size = asset(category).size
        if size[0] > psx - 0.04 or size[1] > psy - 0.04:
            return None
        sibs = [o for o in self.objects if o.support == parent.name]
        for _ in range(tries):
            yaw = float(self.rng.uniform(-np.pi, np.pi)) if category not in ("tv", "laptop") else 0.0
            r = max(size[0], size[1]) / 2 * (1.0 if category in ("tv", "laptop") else 1.42)
            if category in ("tv", "laptop"):
                r = 0.0
            dx = float(self.rng.uniform(-psx / 2 + max(r, size[0] / 2) + 0.02, psx / 2 - max(r, size[0] / 2) - 0.02)) if psx / 2 - max(r, size[0] / 2) - 0.02 > -psx / 2 + max(r, size[0] / 2) + 0.02 else 0.0
            lim_y = psy / 2 - max(r, size[1] / 2) - 0.02
            dy = float(self.rng.uniform(-lim_y, lim_y)) if lim_y > 0 else 0.0
            fp = _footprint(size, dx, dy, yaw)
            if (np.abs(fp[:, 0]) > psx / 2).any() or (np.abs(fp[:, 1]) > psy / 2).any():
                continue
            clash = False
            for s in sibs:
                sfp = _footprint(asset(s.category).size, s.position[0], s.position[1], np.deg2rad(s.yaw))  # type: ignore[index]
                if _rects_overlap(fp * 1.0, sfp, tol=-0.02):
                    clash = True
                    break
            if clash:
                continue
            color = self.color(category, parent.color)
            o = ObjectSpec(name=self.name(color, category), category=category, color=color, placement="top",
                           support=parent.name, position=(dx, dy), yaw=float(np.rad2deg(yaw)))
            self.objects.append(o)
            return o
        return None


def _layout(rng: np.random.Generator, n: int) -> tuple[list[tuple[float, float, float, float]], list[tuple[int, int]]]:
    """Room rectangles on a grid and the pairs of rooms that share a wall."""
    if n == 1:
        w, d = rng.uniform(5.0, 7.5), rng.uniform(4.2, 6.0)
        return [(0.0, 0.0, w, d)], []
    if n == 2:
        w0, w1, d = rng.uniform(4.0, 6.5), rng.uniform(3.8, 5.5), rng.uniform(4.0, 5.5)
        return [(0, 0, w0, d), (w0, 0, w0 + w1, d)], [(0, 1)]
    if n == 3:
        if rng.random() < 0.5:  # row
            ws = rng.uniform(3.8, 5.5, size=3)
            d = rng.uniform(4.0, 5.5)
            xs = np.concatenate([[0], np.cumsum(ws)])
            return [(xs[i], 0, xs[i + 1], d) for i in range(3)], [(0, 1), (1, 2)]
        w0, w1 = rng.uniform(4.0, 6.0), rng.uniform(3.8, 5.0)
        d0, d1 = rng.uniform(4.0, 5.5), rng.uniform(3.8, 5.0)
        return [(0, 0, w0, d0), (w0, 0, w0 + w1, d0), (0, d0, w0, d0 + d1)], [(0, 1), (0, 2)]
    w0, w1 = rng.uniform(4.0, 6.0), rng.uniform(3.8, 5.5)
    d0, d1 = rng.uniform(4.0, 5.5), rng.uniform(3.8, 5.0)
    rects = [(0, 0, w0, d0), (w0, 0, w0 + w1, d0), (0, d0, w0, d0 + d1), (w0, d0, w0 + w1, d0 + d1)]
    return rects, [(0, 1), (0, 2), (1, 3), (2, 3)]


def _varied_layout(rng: np.random.Generator, kind: str) -> tuple[list, list, list[str], set[int]]:
    """Room rectangles, the pairs that share a wall, the room types and the pairs (indices into the second list)
    joined by a wide opening rather than a door, of one ``apartment-varied`` layout.

    * ``hallway``: a hallway 1.8–2.4 m wide and 7–10 m long with two or three rooms along one side and up to two
      along the other, each reached from the hallway only;
    * ``lshape``: a lounge in two arms (a living room and a kitchen-diner round its corner) that a 2–3 m opening
      joins, and a bedroom off the living arm by a door in three layouts of five;
    * ``crowded``: a row of one to three rooms (furnished, then crowded by :func:`_crowd`).
    """
    if kind == "hallway":
        hw, length = rng.uniform(1.8, 2.4), rng.uniform(7.0, 10.0)
        rects, types = [(0.0, 0.0, length, hw)], ["hallway"]
        pool = list(rng.permutation(["living_room", "kitchen", "bedroom", "office"]))
        n_south = int(rng.integers(2, 4))
        n_north = int(rng.integers(0, min(2, 4 - n_south) + 1))
        for side, k in (("south", n_south), ("north", n_north)):
            if k == 0:
                continue
            cuts = np.sort(rng.uniform(0.15, 0.85, size=k - 1)) * length if k > 1 else np.array([])
            xs = np.concatenate([[0.0], cuts, [length]])
            if np.diff(xs).min() < 3.0:  # rooms at least 3 m wide: equal shares instead
                xs = np.linspace(0.0, length, k + 1)
            d = rng.uniform(3.8, 5.0)
            for i in range(k):
                y0, y1 = (-d, 0.0) if side == "south" else (hw, hw + d)
                rects.append((float(xs[i]), float(y0), float(xs[i + 1]), float(y1)))
                types.append(str(pool.pop()))
        adj = [(0, i) for i in range(1, len(rects))]
        return rects, adj, types, set()
    if kind == "lshape":
        wa, da = rng.uniform(4.8, 6.5), rng.uniform(3.6, 4.8)
        wb, db = rng.uniform(3.4, min(4.4, wa - 1.2)), rng.uniform(3.5, 5.0)
        rects = [(0.0, 0.0, wa, da), (0.0, da, wb, da + db)]
        types, adj = ["living_room", "kitchen"], [(0, 1)]
        if rng.random() < 0.6:
            rects.append((wa, 0.0, wa + rng.uniform(3.6, 4.8), da))
            types.append("bedroom")
            adj.append((0, 2))
        return rects, adj, types, {0}
    if kind == "crowded":
        n = int(rng.integers(1, 4))
        rects, adj = _layout(rng, n)
        types = ["living_room"] if n == 1 else ["living_room", *rng.permutation(["bedroom", "office", "kitchen"])[: n - 1]]
        return rects, adj, [str(t) for t in types], set()
    raise ValueError(f"unknown varied layout {kind!r} (known: {', '.join(VARIED_LAYOUTS)})")


def _wide_opening(rng, a, b) -> tuple[tuple[float, float], float] | None:
    """The centre and width (2–3 m, leaving 0.3 m of wall at each end) of a wide opening in the wall that rooms
    ``a`` and ``b`` share; None when the shared wall is shorter than 2.6 m."""
    ax0, ay0, ax1, ay1 = a
    bx0, by0, bx1, by1 = b
    if abs(ax1 - bx0) < 1e-6 or abs(bx1 - ax0) < 1e-6:
        x = ax1 if abs(ax1 - bx0) < 1e-6 else ax0
        lo, hi = max(ay0, by0), min(ay1, by1)
        w = min(3.0, hi - lo - 0.6, float(rng.uniform(2.0, 3.0)))
        return (((x, (lo + hi) / 2), w) if w >= 2.0 else None)
    y = ay1 if abs(ay1 - by0) < 1e-6 else ay0
    lo, hi = max(ax0, bx0), min(ax1, bx1)
    w = min(3.0, hi - lo - 0.6, float(rng.uniform(2.0, 3.0)))
    return (((lo + hi) / 2, y), w) if w >= 2.0 else None


def _crowd(b: _Builder, room: RoomSpec) -> None:
    """Crowd a furnished room: two to three floor lamps, one or two chairs and maybe an armchair scattered over its
    floor (0.35 m apart; the walkway check re-draws layouts they block)."""
    rng = b.rng
    cats = ["floor lamp"] * int(rng.integers(2, 4)) + ["chair"] * int(rng.integers(1, 3))
    if rng.random() < 0.5:
        cats.append("armchair")
    for cat in cats:
        x0, y0, x1, y1 = room.inner
        sx, sy, _ = asset(cat).size
        r = np.hypot(sx, sy) / 2
        for _ in range(15):
            x = float(rng.uniform(x0 + r, x1 - r)) if x1 - x0 > 2 * r else (x0 + x1) / 2
            y = float(rng.uniform(y0 + r, y1 - r)) if y1 - y0 > 2 * r else (y0 + y1) / 2
            if b.add_floor(room, cat, x, y, float(rng.uniform(-np.pi, np.pi)), gap=0.35) is not None:
                break


def _door_between(rng, a, b) -> tuple[float, float] | None:
    ax0, ay0, ax1, ay1 = a
    bx0, by0, bx1, by1 = b
    if abs(ax1 - bx0) < 1e-6 or abs(bx1 - ax0) < 1e-6:  # vertical shared wall
        x = ax1 if abs(ax1 - bx0) < 1e-6 else ax0
        lo, hi = max(ay0, by0) + 0.8, min(ay1, by1) - 0.8
        return (x, float(rng.uniform(lo, hi))) if hi > lo else None
    y = ay1 if abs(ay1 - by0) < 1e-6 else ay0
    lo, hi = max(ax0, bx0) + 0.8, min(ax1, bx1) - 0.8
    return (float(rng.uniform(lo, hi)), y) if hi > lo else None


def _furnish(b: _Builder, room: RoomSpec, scanned_p: float) -> None:
    rng = b.rng
    x0, y0, x1, y1 = room.inner
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    t = room.type
    surfaces: list[ObjectSpec] = []

    def keep(o):
        if o is not None and asset(o.category).surface:
            surfaces.append(o)
        return o

    if t in ("living_room", "studio"):
        sofa = keep(b.add_wall(room, "sofa"))
        if sofa is not None:
            # coffee table in front of the sofa
            yaw = np.deg2rad(sofa.yaw)
            fx, fy = np.cos(yaw), np.sin(yaw)
            d = asset("sofa").size[0] / 2 + 0.45 + asset("coffee table").size[0] / 2
            keep(b.add_floor(room, "coffee table", sofa.position[0] + fx * d, sofa.position[1] + fy * d, yaw))  # type: ignore[index]
        stand = keep(b.add_wall(room, "tv stand"))
        if stand is not None:
            b.add_on(stand, "tv")
        keep(b.add_wall(room, "shelf"))
        for cat in ("armchair", "floor lamp", "plant"):
            if rng.random() < 0.7:
                _scatter(b, room, cat)
        if t == "studio":
            keep(b.add_wall(room, "bed"))
            _dining(b, room, keep)
    elif t == "kitchen":
        keep(b.add_wall(room, "counter"))
        if rng.random() < 0.6:
            keep(b.add_wall(room, "counter"))
        b.add_wall(room, "fridge")
        keep(b.add_wall(room, "oven"))
        _dining(b, room, keep)
    elif t == "bedroom":
        keep(b.add_wall(room, "bed"))
        keep(b.add_wall(room, "cabinet"))
        if rng.random() < 0.6:
            keep(b.add_wall(room, "shelf"))
        if rng.random() < 0.5:
            desk = keep(b.add_wall(room, "desk"))
            _chair_at(b, room, desk)
        if rng.random() < 0.6:
            _scatter(b, room, "plant")
    elif t == "hallway":  # a narrow room: things against its walls only
        keep(b.add_wall(room, str(rng.choice(["cabinet", "shelf"]))))
        for cat in ("plant", "floor lamp"):
            if rng.random() < 0.6:
                b.add_wall(room, cat)
    elif t == "office":
        desk = keep(b.add_wall(room, "desk"))
        _chair_at(b, room, desk)
        keep(b.add_wall(room, "shelf"))
        keep(b.add_wall(room, "cabinet"))
        if rng.random() < 0.5:
            _scatter(b, room, "armchair")
        if rng.random() < 0.6:
            _scatter(b, room, "plant")
    # small objects on the surfaces
    for s in surfaces:
        n = int(rng.integers(1, 4)) if s.category != "tv stand" else int(rng.integers(0, 2))
        for _ in range(n):
            pool = SCANNED if rng.random() < scanned_p else SMALL
            b.add_on(s, str(rng.choice(pool)))
    _ = (cx, cy)


def _scatter(b: _Builder, room: RoomSpec, cat: str, tries: int = 15) -> ObjectSpec | None:
    x0, y0, x1, y1 = room.inner
    sx, sy, _ = asset(cat).size
    r = np.hypot(sx, sy) / 2
    for _ in range(tries):
        x = float(b.rng.uniform(x0 + r, x1 - r)) if x1 - x0 > 2 * r else (x0 + x1) / 2
        y = float(b.rng.uniform(y0 + r, y1 - r)) if y1 - y0 > 2 * r else (y0 + y1) / 2
        o = b.add_floor(room, cat, x, y, float(b.rng.uniform(-np.pi, np.pi)), gap=0.5)
        if o is not None:
            return o
    return None


def _dining(b: _Builder, room: RoomSpec, keep) -> None:
    x0, y0, x1, y1 = room.inner
    for _ in range(10):
        yaw = float(b.rng.choice([0.0, np.pi / 2]))
        x = float(b.rng.uniform(x0 + 1.5, x1 - 1.5)) if x1 - x0 > 3.0 else (x0 + x1) / 2
        y = float(b.rng.uniform(y0 + 1.5, y1 - 1.5)) if y1 - y0 > 3.0 else (y0 + y1) / 2
        t = b.add_floor(room, "dining table", x, y, yaw, gap=0.6)
        if t is None:
            continue
        keep(t)
        tx, _ty, _ = asset("dining table").size
        for side in (1, -1):  # chairs on the long sides, facing the table
            if b.rng.random() < 0.8:
                d = tx / 2 + 0.3
                ca = yaw + (np.pi if side > 0 else 0.0)
                px, py = x + side * d * np.cos(yaw), y + side * d * np.sin(yaw)
                b.add_floor(room, "chair", px, py, ca, color=b.color("chair"), gap=0.0)
        return


def _chair_at(b: _Builder, room: RoomSpec, desk: ObjectSpec | None) -> None:
    if desk is None:
        return
    yaw = np.deg2rad(desk.yaw)
    d = asset("desk").size[0] / 2 + 0.3
    b.add_floor(room, "chair", desk.position[0] + d * np.cos(yaw), desk.position[1] + d * np.sin(yaw), yaw + np.pi, gap=0.0)  # type: ignore[index]


def walkway_ok(scene: Scene, clearance: float = ROBOT_CLEARANCE) -> bool:
    """Every room has free floor for the robot, and all of it is one connected walkway."""
    occ = scene.occupancy()
    free = occ.distance > clearance
    lab, n = ndimage.label(free)
    if n == 0:
        return False
    comps = set()
    for r in scene.rooms:
        x0, y0, x1, y1 = r.footprint
        ix0, iy0 = occ.world_to_cell(np.array([[x0, y0]]))[0]
        ix1, iy1 = occ.world_to_cell(np.array([[x1, y1]]))[0]
        sub = lab[iy0:iy1, ix0:ix1]
        vals, counts = np.unique(sub[sub > 0], return_counts=True)
        if len(vals) == 0:
            return False
        comps.add(int(vals[np.argmax(counts)]))
    return len(comps) == 1


def spawn_pose(scene: Scene, rng: np.random.Generator, room: str | None = None, clearance: float = 0.75) -> tuple[float, float, float]:
    """A free robot pose (x, y, yaw) in ``room`` (default: the first), facing into the room."""
    occ = scene.occupancy()
    r = scene.spec.room(room) if room else scene.rooms[0]
    x0, y0, x1, y1 = r.inner
    cells = occ.free_cells()
    xy = occ.cell_centers(cells)
    m = (xy[:, 0] > x0) & (xy[:, 0] < x1) & (xy[:, 1] > y0) & (xy[:, 1] < y1)
    d = occ.distance[cells[:, 1], cells[:, 0]]
    for c in (clearance, 0.6, 0.5, 0.42):
        ok = np.nonzero(m & (d > c))[0]
        if len(ok):
            break
    else:
        raise SceneError(f"scene {scene.name!r}: no free spot for a robot in room {r.name!r}")
    k = ok[int(rng.integers(len(ok)))]
    x, y = xy[k]
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    yaw = float(np.arctan2(cy - y, cx - x)) if np.hypot(cy - y, cx - x) > 0.3 else float(rng.uniform(-np.pi, np.pi))
    return float(x), float(y), yaw


def generate_apartment(seed: int, preset: str = DEFAULT_PRESET, n_robots: int = 1, scanned_p: float = 0.12) -> SceneSpec:
    """A furnished apartment drawn from ``seed`` (same seed, same scene)."""
    if preset not in PRESETS:

        hint = did_you_mean(preset, PRESETS, n=1, cutoff=0.6)
        raise SceneError(f"unknown preset {preset!r}" + (hint or f" (known: {', '.join(PRESETS)})"))
    root = np.random.default_rng([seed, 7919])
    n = int(root.choice(PRESETS[preset].n_rooms))
    varied = str(root.choice(VARIED_LAYOUTS)) if preset == "apartment-varied" else None
    for attempt in range(30):
        rng = np.random.default_rng([seed, attempt, n])
        wide: set[int] = set()
        if varied is not None:
            rects, adj, types, wide = _varied_layout(rng, varied)
            n = len(rects)
        else:
            rects, adj = _layout(rng, n)
            types = ["studio"] if n == 1 else ["living_room", *rng.permutation(["kitchen", "bedroom", "office"])[: n - 1]]
        rooms = []
        for i, (rect, t) in enumerate(zip(rects, types, strict=True)):
            name = t.replace("_", " ")
            rooms.append(RoomSpec(name=name, type=t, footprint=tuple(float(v) for v in rect), height=float(rng.choice([2.6, 2.7, 2.8])),
                                  floor_color=str(rng.choice(FLOOR_COLORS[t])), wall_color=str(rng.choice(WALL_COLORS))))
            _ = i
        # a spanning tree over shared walls, plus each extra shared wall with probability 0.3
        order = rng.permutation(len(adj))
        parent = list(range(n))

        def find(a, parent=parent):
            while parent[a] != a:
                a = parent[a]
            return a

        doors = []
        for k in order:
            a, bb = adj[k]
            joined = find(a) != find(bb)
            if joined or rng.random() < 0.3:
                if int(k) in wide:
                    op = _wide_opening(rng, rects[a], rects[bb])
                    if op is None:
                        continue
                    at, width = op
                else:
                    door = _door_between(rng, rects[a], rects[bb])
                    if door is None:
                        continue
                    at, width = door, float(rng.uniform(0.9, 1.2))  # drawn after the door's place, as it always was
                parent[find(a)] = find(bb)
                doors.append(DoorSpec(rooms=(rooms[a].name, rooms[bb].name), at=at, width=width))
        if len({find(i) for i in range(n)}) != 1:
            continue
        b = _Builder(rng, rooms, doors)
        for room in rooms:
            _furnish(b, room, scanned_p)
            if varied == "crowded" and room.type != "kitchen":
                _crowd(b, room)
        spec = SceneSpec(name=f"{preset}-seed{seed}", seed=seed, rooms=rooms, doors=doors, objects=b.objects)
        try:
            scene = build_scene(spec)
        except SceneError:
            continue
        if not walkway_ok(scene):
            continue
        spawns = []
        srng = np.random.default_rng([seed, 31337])
        for k in range(n_robots):
            x, y, yaw = spawn_pose(scene, srng, rooms[k % n].name)
            spawns.append(RobotSpawn(name=f"robot{k}", robot="legged_arm", pose=(round(x, 3), round(y, 3), round(float(np.rad2deg(yaw)), 2))))
        spec.robots = spawns
        return spec
    raise SceneError(f"could not generate a valid {preset!r} apartment for seed {seed} in 30 attempts")
