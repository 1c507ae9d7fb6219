"""Egocentric camera trajectories in generated apartments, like the paper's two video sources.

* ``room_tour`` (RoomTour3D-like): a smooth walk at eye height (1.4–1.8 m) through several rooms,
  door to door along a clearance-weighted shortest path, with natural head yaw and pitch.
* ``interaction`` (Nymeria-like, body scale): approach an object, crouch and look under a table,
  walk around an object, look up at a tall object, turn toward a door or a corner, step back, look down on an
  object from above, walk round to an object's back, look round the room for an object (always turning left).

A :class:`Trajectory` is a sequence of OpenCV camera poses ``T_world_cam`` (N, 4, 4) with one
intrinsics; :func:`render_trajectory` adds the frames (RGB, depth, segmentation).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from lime_sim.geometry.camera import Intrinsics, sample_focal
from lime_sim.geometry.se3 import camera_pose, look_at, wrap_angle
from lime_sim.world.assets import ASSETS
from lime_sim.world.scene import Instance, Scene

SOURCES = ("room_tour", "interaction", "external")
ACTIVITIES = ("tour", "approach", "look_under", "walk_around", "look_up", "turn_to", "step_back", "look_down",
              "walk_behind", "look_around", "walk_to", "search_to", "walk_past")
#: the activities whose clips are walks to one object (the labeller names it for every pair, in view or not): a walk
#: that asks "go to <it>" and a search that asks "find <it>" (:data:`ROUTE_KINDS`); ``walk_past`` is a walk to it that
#: starts in front of a look-alike (:func:`walk_past`)
ROUTE_KINDS = {"walk_to": "navigate", "search_to": "find", "walk_past": "navigate"}
TABLE_CATEGORIES = ("dining table", "coffee table", "desk")
TALL_CATEGORIES = ("shelf", "fridge", "floor lamp", "plant", "cabinet")


@dataclass
class Trajectory:
    """Camera poses (N, 4, 4) OpenCV ``T_world_cam`` + intrinsics; ``frames`` once rendered."""

    source: str
    activity: str
    T_world_cam: np.ndarray
    intrinsics: Intrinsics
    scene_seed: int | None = None
    target: str | None = None  # the object an interaction is about (for the record; labels only a walk_to's destination)
    frames: list = field(default_factory=list)  # lime_sim.world.backend.Frame
    name: str = ""

    def __len__(self) -> int:
        return len(self.T_world_cam)


@dataclass(frozen=True)
class TrajectoryConfig:
    """How trajectories are drawn; image size is the mined frame size (16:9 like the benchmark camera)."""

    width: int = 192  # the v3 default was mined at this size and upsampled to the 256 × 144 model input
    height: int = 108
    f_range: tuple[float, float] = (260.0, 350.0)  # at 640 px width, scaled to ``width``
    eye_height: tuple[float, float] = (1.4, 1.8)
    tours: int = 1
    tour_rooms: tuple[int, int] = (2, 4)
    tour_step: float = 0.3  # metres between tour frames
    tour_max_frames: int = 40
    interactions: int = 6  # consecutive entries of the 9-entry activity cycle (approach 3 times in it)
    #: "egocentric" (a person's head: eye height, the paper's video sources) or "hand" (robot-camera-aligned: the
    #: legged robot's hand camera, f = 300 px at 640 wide and heights its arm reaches; see :meth:`for_camera`)
    camera: str = "egocentric"
    interaction_frames: tuple[int, int] = (7, 11)
    #: the interaction activities cycled through per scene (names of :data:`INTERACTIONS`); None = the default
    #: cycle :data:`DEFAULT_CYCLE` (the v3 datasets' mix). E.g. ``("look_down", "walk_behind")`` for a
    #: supplementary dataset of views from above and from behind.
    activities: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if self.activities is not None:
            object.__setattr__(self, "activities", tuple(self.activities))
            bad = [a for a in self.activities if a not in INTERACTIONS]
            if bad or not self.activities:
                raise ValueError(f"TrajectoryConfig.activities: unknown activity {bad or '(none given)'}; "
                                 f"known: {', '.join(INTERACTIONS)}")

    @classmethod
    def for_camera(cls, camera: str, **kw) -> TrajectoryConfig:
        """The trajectory settings of a camera: ``egocentric`` (the defaults) or ``hand`` — the robot's hand camera
        (:func:`lime_sim.embodiment.base.default_camera`: f = 300 px at 640 px wide; camera heights 0.5–1.4 m, what the
        arm on the 0.30–0.66 m body reaches while looking ahead), for the paper's robot-adaptation data."""
        if camera == "egocentric":
            return cls(camera=camera, **kw)
        if camera == "hand":
            return cls(camera=camera, f_range=(300.0, 300.0), eye_height=(0.5, 1.4), **kw)
        raise ValueError(f"unknown camera {camera!r}: egocentric or hand")

    def intrinsics(self, rng: np.random.Generator) -> Intrinsics:
        f = sample_focal(rng, 640, self.f_range) * self.width / 640.0
        return Intrinsics.from_focal(self.width, self.height, f)


# ------------------------------------------------------------------------------------- navigation
class _Nav:
    """Clearance-weighted shortest paths on a 0.1 m grid derived from the scene's occupancy."""

    def __init__(self, scene: Scene, body: float = 0.3, step: int = 2) -> None:
        self.scene = scene
        occ = scene.occupancy()
        self.occ = occ
        self.step = step
        self.res = occ.resolution * step
        d = occ.distance[::step, ::step]
        self.dist = d
        self.free = d > body
        self.ny, self.nx = d.shape
        self.x0 = occ.x0 + (step / 2) * occ.resolution
        self.y0 = occ.y0 + (step / 2) * occ.resolution
        self._graph = None

    def xy(self, cells: np.ndarray) -> np.ndarray:
        c = np.asarray(cells).reshape(-1, 2)
        return np.stack([self.x0 - self.occ.resolution / 2 + (c[:, 0] + 0.5) * self.res,
                         self.y0 - self.occ.resolution / 2 + (c[:, 1] + 0.5) * self.res], axis=1)

    def cell(self, xy: np.ndarray) -> tuple[int, int]:
        ix = int(np.clip(np.floor((xy[0] - self.occ.x0) / self.res), 0, self.nx - 1))
        iy = int(np.clip(np.floor((xy[1] - self.occ.y0) / self.res), 0, self.ny - 1))
        return ix, iy

    def clearance(self, xy: np.ndarray) -> np.ndarray:
        return self.occ.clearance(np.asarray(xy).reshape(-1, 2))

    def graph(self):
        if self._graph is None:
            from scipy.sparse import coo_matrix

            idx = -np.ones(self.free.shape, dtype=np.int64)
            iy, ix = np.nonzero(self.free)
            idx[iy, ix] = np.arange(len(ix))
            rows, cols, w = [], [], []
            pen = 1.0 + 1.5 / (self.dist + 0.15)  # prefer the middle of corridors and rooms
            for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
                jy, jx = iy + dy, ix + dx
                ok = (jy >= 0) & (jy < self.ny) & (jx >= 0) & (jx < self.nx)
                ok[ok] &= self.free[jy[ok], jx[ok]]
                a, b = idx[iy[ok], ix[ok]], idx[jy[ok], jx[ok]]
                cost = np.hypot(dx, dy) * self.res * 0.5 * (pen[iy[ok], ix[ok]] + pen[jy[ok], jx[ok]])
                rows += [a, b]
                cols += [b, a]
                w += [cost, cost]
            n = len(ix)
            g = coo_matrix((np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)).tocsr()
            self._graph = (g, idx, np.stack([ix, iy], axis=1))
        return self._graph

    def path(self, a_xy: np.ndarray, b_xy: np.ndarray) -> np.ndarray | None:
        """World xy waypoints (M, 2) from a to b through free space, or None if unreachable."""
        from scipy.sparse.csgraph import dijkstra

        g, idx, cells = self.graph()
        ca, cb = self.cell(a_xy), self.cell(b_xy)
        ia, ib = idx[ca[1], ca[0]], idx[cb[1], cb[0]]
        if ia < 0 or ib < 0:
            return None
        dist, pred = dijkstra(g, indices=int(ia), return_predecessors=True)
        if not np.isfinite(dist[ib]):
            return None
        chain = [int(ib)]
        while chain[-1] != ia:
            chain.append(int(pred[chain[-1]]))
        pts = self.xy(cells[chain[::-1]])
        pts[0], pts[-1] = a_xy, b_xy
        return pts

    def random_free(self, rng: np.random.Generator, box: tuple[float, float, float, float] | None = None,
                    min_clear: float = 0.45) -> np.ndarray | None:
        iy, ix = np.nonzero(self.free & (self.dist > min_clear))
        xy = self.xy(np.stack([ix, iy], axis=1))
        if box is not None:
            x0, y0, x1, y1 = box
            m = (xy[:, 0] > x0) & (xy[:, 0] < x1) & (xy[:, 1] > y0) & (xy[:, 1] < y1)
            xy = xy[m]
        if not len(xy):
            return None
        return xy[int(rng.integers(len(xy)))]


def _resample(path: np.ndarray, step: float) -> np.ndarray:
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] < 1e-6:
        return path[:1]
    q = np.arange(0.0, s[-1] + 1e-9, step)
    return np.stack([np.interp(q, s, path[:, 0]), np.interp(q, s, path[:, 1])], axis=1)


def _smooth(path: np.ndarray, k: int = 5) -> np.ndarray:
    if len(path) <= k:
        return path
    pad = np.concatenate([np.repeat(path[:1], k // 2, 0), path, np.repeat(path[-1:], k // 2, 0)])
    ker = np.ones(k) / k
    out = np.stack([np.convolve(pad[:, 0], ker, "valid"), np.convolve(pad[:, 1], ker, "valid")], axis=1)
    out[0], out[-1] = path[0], path[-1]
    return out


def _smooth_noise(rng: np.random.Generator, n: int, amp: float, periods: tuple[float, float] = (8, 25)) -> np.ndarray:
    """A sum of two random sinusoids (natural head motion), amplitude ≈ ``amp``."""
    i = np.arange(n)
    out = np.zeros(n)
    for _ in range(2):
        p = rng.uniform(*periods)
        out += rng.uniform(0.3, 0.7) * amp * np.sin(2 * np.pi * i / p + rng.uniform(0, 2 * np.pi))
    return out


# ------------------------------------------------------------------------------------- room tours
def room_tour(scene: Scene, rng: np.random.Generator, cfg: TrajectoryConfig, nav: _Nav | None = None) -> Trajectory | None:
    """A walk through 2–4 rooms at eye height, looking roughly where it goes, head swaying."""
    nav = nav or _Nav(scene)
    rooms = list(scene.rooms)
    n_rooms = int(rng.integers(cfg.tour_rooms[0], cfg.tour_rooms[1] + 1))
    order = [rooms[int(k)] for k in rng.permutation(len(rooms))]
    while len(order) < n_rooms:
        order.append(rooms[int(rng.integers(len(rooms)))])
    pts = []
    for r in order[:n_rooms]:
        p = nav.random_free(rng, r.inner)
        if p is not None:
            pts.append(p)
    if len(pts) < 2:
        p = nav.random_free(rng)
        if p is None or not pts:
            return None
        pts.append(p)
    full = [pts[0][None]]
    for a, b in itertools.pairwise(pts):
        seg = nav.path(a, b)
        if seg is None:
            continue
        full.append(seg[1:])
    path = np.concatenate(full)
    path = _resample(_smooth(_resample(path, 0.1), 7), cfg.tour_step)
    if len(path) < 4:
        return None
    if len(path) > cfg.tour_max_frames:
        s = int(rng.integers(0, len(path) - cfg.tour_max_frames + 1))
        path = path[s : s + cfg.tour_max_frames]
    n = len(path)
    d = np.gradient(path, axis=0)
    heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    heading = np.convolve(np.pad(heading, 2, mode="edge"), np.ones(5) / 5, "valid")
    yaw = heading + _smooth_noise(rng, n, np.deg2rad(rng.uniform(15, 40)))
    pitch = np.deg2rad(rng.uniform(-14, 0)) + _smooth_noise(rng, n, np.deg2rad(8))
    h = rng.uniform(*cfg.eye_height) + 0.01 * np.sin(np.arange(n) * np.pi)
    Ts = np.stack([camera_pose([path[i, 0], path[i, 1], h[i]], yaw[i], pitch[i]) for i in range(n)])
    return Trajectory("room_tour", "tour", Ts, cfg.intrinsics(rng), scene.spec.seed, name="tour")


# ------------------------------------------------------------------------------------ interactions
def _stand_near(nav: _Nav, inst: Instance, rng: np.random.Generator, dist: tuple[float, float],
                min_clear: float = 0.3, tries: int = 60) -> np.ndarray | None:
    """A free standing point whose distance to the object's footprint lies in ``dist``."""
    lo, hi = inst.aabb
    c = (lo[:2] + hi[:2]) / 2
    half = (hi[:2] - lo[:2]) / 2
    for _ in range(tries):
        a = rng.uniform(-np.pi, np.pi)
        r = rng.uniform(*dist)
        u = np.array([np.cos(a), np.sin(a)])
        # distance to the box along u: walk out to the box edge first
        edge = min(half[0] / max(abs(u[0]), 1e-6), half[1] / max(abs(u[1]), 1e-6))
        p = c + u * (edge + r)
        if nav.clearance(p)[0] > min_clear and _same_room(nav, inst, p):
            return p
    return None


#: where a walk to an object ends (:func:`arrival`): the camera centre within this share of the task's size-adaptive
#: approach threshold of the object's box (and at least ``ARRIVE_MIN_M``), the whole box framed when it can be, the
#: eye lowered toward low objects but never below ``ARRIVE_EYE_MIN_Z`` (what the robots' cameras can hold)
ARRIVE_THRESHOLD_SHARE = 0.85
ARRIVE_MIN_M = 0.3
ARRIVE_EYE_MIN_Z = 0.9
#: half-angles (degrees) of the view cone a framed box must fit in: inside the narrowest mining camera (f ≤ 350 px at
#: 640 × 360 gives 42° × 27°), less a margin
ARRIVE_FRAME_DEG = (38.0, 23.0)


def arrival(nav: _Nav, inst: Instance, rng: np.random.Generator, eye_z: float, tries: int = 48,
            min_clear: float = 0.35) -> tuple[np.ndarray, float] | None:
    """Where a walk to ``inst`` ends: a standing point (x, y) and the eye height there, from which the task's judge
    would call the object reached — the camera centre within :data:`ARRIVE_THRESHOLD_SHARE` of the size-adaptive
    approach threshold of its box (:func:`lime_sim.tasks.navigation.target_threshold`, the benchmark's rule) — and
    from which, looking at its centre, as much of the box as possible fits the view (:data:`ARRIVE_FRAME_DEG`).

    Walks used to end 0.5–1.2 m from the footprint at the walking eye height (1.4–1.8 m): for a tv stand or a coffee
    table that is 1.3 m or more from the box, beyond the 0.8–1.2 m the judge asks for, so a policy trained on them
    stopped short (on 94 walks in 12 train scenes, 43 ended within the threshold). The eye is lowered toward low
    objects (to 0.3–0.9 m above the box's top, never below :data:`ARRIVE_EYE_MIN_Z` nor above ``eye_z``).
    Candidates are drawn at random (azimuth, distance, height); the best framed one is kept (ties: the first drawn).
    None when no free standing point in the object's room passes."""
    from lime_sim.tasks.benchmark.judges import aabb_distance
    from lime_sim.tasks.navigation import target_threshold

    lo, hi = inst.aabb
    ctr = np.asarray(inst.center, float)
    c2, half = (lo[:2] + hi[:2]) / 2, (hi[:2] - lo[:2]) / 2
    thr = target_threshold(inst)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    cone = np.deg2rad(ARRIVE_FRAME_DEG)
    best: tuple[float, np.ndarray, float] | None = None
    for _ in range(tries):
        a = rng.uniform(-np.pi, np.pi)
        u = np.array([np.cos(a), np.sin(a)])
        edge = min(half[0] / max(abs(u[0]), 1e-6), half[1] / max(abs(u[1]), 1e-6))
        p = c2 + u * (edge + rng.uniform(0.25, 0.8) * thr)
        z = float(np.clip(min(eye_z, hi[2] + rng.uniform(0.3, 0.9)), ARRIVE_EYE_MIN_Z, max(eye_z, ARRIVE_EYE_MIN_Z)))
        eye = np.array([p[0], p[1], z])
        if not ARRIVE_MIN_M <= aabb_distance(eye, (lo, hi)) <= ARRIVE_THRESHOLD_SHARE * thr:
            continue
        if nav.clearance(p)[0] <= min_clear or not _same_room(nav, inst, p):
            continue
        R = look_at(eye, ctr)[:3, :3]
        v = (corners - eye) @ R  # camera frame: x right, y down, z ahead
        ok = (v[:, 2] > 0.05) & (np.abs(np.arctan2(v[:, 0], np.maximum(v[:, 2], 1e-9))) <= cone[0]) & (
            np.abs(np.arctan2(v[:, 1], np.maximum(v[:, 2], 1e-9))) <= cone[1])
        fit = float(ok.mean())
        if best is None or fit > best[0]:
            best = (fit, p, z)
            if fit == 1.0:
                break
    return None if best is None else (best[1], best[2])


def _same_room(nav: _Nav, inst: Instance, p: np.ndarray) -> bool:
    r = nav.scene.room_of(p)
    return r is not None and r.name == inst.room


def _gaze(eye: np.ndarray, target: np.ndarray) -> tuple[float, float]:
    d = np.asarray(target, float) - np.asarray(eye, float)
    return float(np.arctan2(d[1], d[0])), float(np.arctan2(d[2], np.hypot(d[0], d[1])))


def _poses(eyes: np.ndarray, yaws: np.ndarray, pitches: np.ndarray) -> np.ndarray:
    return np.stack([camera_pose(e, y, p) for e, y, p in zip(eyes, yaws, pitches, strict=True)])


def _lerp(a, b, n: int) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n)[:, None]
    return (1 - s) * np.asarray(a, float)[None] + s * np.asarray(b, float)[None]


def _ease(n: int) -> np.ndarray:
    s = np.linspace(0, 1, n)
    return 0.5 - 0.5 * np.cos(np.pi * s)


def _walk(nav: _Nav, start: np.ndarray | None, end: np.ndarray | None, n: int) -> np.ndarray | None:
    """``n`` points (x, y) along the smoothed shortest walk from ``start`` to ``end`` (None when either is missing
    or no walk exists)."""
    if start is None or end is None:
        return None
    path = nav.path(start, end)
    if path is None:
        return None
    path = _resample(_smooth(_resample(path, 0.1), 5), 0.1)
    return path[np.linspace(0, len(path) - 1, n).round().astype(int)]


def approach(scene, nav, inst, rng, cfg, n) -> np.ndarray | None:
    start = _stand_near(nav, inst, rng, (1.5, 6.0))
    end = _stand_near(nav, inst, rng, (0.45, 0.9))
    xy = _walk(nav, start, end, n)
    if xy is None:
        return None
    h = rng.uniform(*cfg.eye_height)
    eyes = np.column_stack([xy, np.full(n, h)])
    tgt = inst.center
    yaw_t = np.array([_gaze(e, tgt)[0] for e in eyes])
    pitch_t = np.array([_gaze(e, tgt)[1] for e in eyes])
    # half the clips start with the object in view (the benchmark's approach task), half looking elsewhere
    off = np.deg2rad(rng.choice([-1, 1]) * (rng.uniform(0, 22) if rng.random() < 0.5 else rng.uniform(35, 110)))
    s = np.clip(_ease(n) * 1.6, 0, 1)
    yaw = yaw_t + (1 - s) * off
    pitch = (1 - s) * np.deg2rad(rng.uniform(-12, 0)) + s * np.clip(pitch_t, -1.1, 0.3)
    return _poses(eyes, yaw, pitch)


def look_under(scene, nav, inst, rng, cfg, n) -> np.ndarray | None:
    p = _stand_near(nav, inst, rng, (0.5, 1.2))
    if p is None:
        return None
    h0, h1 = rng.uniform(*cfg.eye_height), min(rng.uniform(0.3, 0.55), inst.top_z - 0.12)
    c = inst.center
    s = _ease(n)
    eyes = np.column_stack([np.repeat(p[None], n, 0), (1 - s) * h0 + s * h1])
    under = np.array([c[0], c[1], max(0.12, 0.35 * inst.top_z)])
    top = np.array([c[0], c[1], inst.top_z])
    tg = (1 - s)[:, None] * top + s[:, None] * under
    g = np.array([_gaze(e, t) for e, t in zip(eyes, tg, strict=True)])
    return _poses(eyes, g[:, 0], g[:, 1])


def walk_around(scene, nav, inst, rng, cfg, n) -> np.ndarray | None:
    lo, hi = inst.aabb
    c = (lo[:2] + hi[:2]) / 2
    r = float(np.linalg.norm(hi[:2] - lo[:2]) / 2 + rng.uniform(0.5, 1.1))
    a0 = rng.uniform(-np.pi, np.pi)
    sweep = rng.choice([-1, 1]) * np.deg2rad(rng.uniform(70, 170))
    angs = a0 + sweep * np.linspace(0, 1, n)
    xy = c + r * np.column_stack([np.cos(angs), np.sin(angs)])
    ok = (nav.clearance(xy) > 0.25) & np.array([_same_room(nav, inst, q) for q in xy])
    # keep the longest free run
    best, cur, bs = (0, 0), 0, 0
    for i, v in enumerate(ok):
        cur = cur + 1 if v else 0
        if cur > best[1] - best[0]:
            bs = i - cur + 1
            best = (bs, i + 1)
    a, b = best
    if b - a < 4:
        return None
    xy = xy[a:b]
    h = rng.uniform(*cfg.eye_height)
    eyes = np.column_stack([xy, np.full(len(xy), h)])
    tgt = inst.center
    g = np.array([_gaze(e, tgt) for e in eyes])
    return _poses(eyes, g[:, 0] + _smooth_noise(rng, len(xy), np.deg2rad(6)), g[:, 1])


def look_up(scene, nav, inst, rng, cfg, n) -> np.ndarray | None:
    p = _stand_near(nav, inst, rng, (0.5, 1.1))
    if p is None:
        return None
    h = rng.uniform(*cfg.eye_height)
    c = inst.center
    eyes = np.column_stack([np.repeat(p[None], n, 0), np.full(n, h)])
    s = _ease(n)
    low = np.array([c[0], c[1], 0.3 * inst.top_z])
    top = np.array([c[0], c[1], inst.top_z + 0.1])
    tg = (1 - s)[:, None] * low + s[:, None] * top
    g = np.array([_gaze(e, t) for e, t in zip(eyes, tg, strict=True)])
    return _poses(eyes, g[:, 0], g[:, 1])


def turn_to(scene, nav, inst, rng, cfg, n, room=None) -> np.ndarray | None:
    room = room or scene.rooms[int(rng.integers(len(scene.rooms)))]
    p = nav.random_free(rng, room.inner, min_clear=0.4)
    if p is None:
        return None
    doors = [d for d in scene.spec.doors if room.name in d.rooms]
    if doors and rng.random() < 0.7:
        d = doors[int(rng.integers(len(doors)))]
        tgt = np.array([d.at[0], d.at[1], 1.2])
    else:
        x0, y0, x1, y1 = room.inner
        tgt = np.array([[x0, y0], [x0, y1], [x1, y0], [x1, y1]][int(rng.integers(4))] + [1.0])
    y_end, _ = _gaze(np.array([*p, 1.6]), tgt)
    turn = rng.choice([-1, 1]) * np.deg2rad(rng.uniform(40, 140))
    s = _ease(n)
    yaw = y_end - turn * (1 - s)
    h = rng.uniform(*cfg.eye_height)
    step = np.array([np.cos(y_end), np.sin(y_end)]) * rng.uniform(0.0, 0.4)
    xy = p[None] + s[:, None] * step[None]
    if (nav.clearance(xy) < 0.25).any():
        xy = np.repeat(p[None], n, 0)
    eyes = np.column_stack([xy, np.full(n, h)])
    pitch = np.deg2rad(rng.uniform(-10, 0)) + np.zeros(n)
    return _poses(eyes, yaw, pitch)


def step_back(scene, nav, inst, rng, cfg, n) -> np.ndarray | None:
    p = _stand_near(nav, inst, rng, (0.35, 0.7))
    if p is None:
        return None
    c = inst.center
    u = p - c[:2]
    u /= max(np.linalg.norm(u), 1e-6)
    dist = rng.uniform(1.2, 2.8)
    xy = _lerp(p, p + u * dist, n)
    ok = nav.clearance(xy) > 0.25
    k = int(np.argmin(ok)) if not ok.all() else n
    if k < 4:
        return None
    xy = xy[:k]
    h = rng.uniform(*cfg.eye_height)
    eyes = np.column_stack([xy, np.full(len(xy), h)])
    room = scene.spec.room(inst.room) if inst.room else None
    g0 = np.array([_gaze(e, c) for e in eyes])
    if room is not None:  # ends looking a little more into the room
        x0, y0, x1, y1 = room.inner
        rc = np.array([(x0 + x1) / 2, (y0 + y1) / 2, 0.8])
        g1 = np.array([_gaze(e, rc) for e in eyes])
        s = _ease(len(xy))[:, None] * 0.4
        dy = wrap_angle(g1[:, 0] - g0[:, 0])
        g = np.column_stack([g0[:, 0] + s[:, 0] * dy, (1 - s[:, 0]) * g0[:, 1] + s[:, 0] * g1[:, 1]])
    else:
        g = g0
    return _poses(eyes, g[:, 0], g[:, 1])


def look_down(scene, nav, inst, rng, cfg, n) -> np.ndarray | None:
    """Walk up to a low object and look down on it from above: the camera ends over the edge of its
    footprint (leaning in by up to 0.45 m from where the person stands) at least 0.45 m above its top,
    pitched down 50–75°."""
    h = rng.uniform(*cfg.eye_height)
    if inst.top_z > h - 0.45:
        return None
    start = _stand_near(nav, inst, rng, (1.2, 3.5))
    stand = _stand_near(nav, inst, rng, (0.3, 0.6))
    xy = _walk(nav, start, stand, max(2, n - 3))
    if xy is None or stand is None:
        return None
    lo, hi = inst.aabb
    c = inst.center
    # lean over the footprint edge: the nearest footprint point to where the person stands, a little inside
    edge = np.clip(stand, lo[:2], hi[:2])
    u = edge - stand
    lean = min(float(np.linalg.norm(u)) + rng.uniform(0.0, 0.15), 0.45)
    over = stand + (u / max(np.linalg.norm(u), 1e-6)) * lean
    xy = np.vstack([xy, _lerp(stand, over, 4)[1:]])
    k = len(xy)
    eyes = np.column_stack([xy, np.full(k, h)])
    yaw_t = np.array([_gaze(e, c)[0] for e in eyes])
    pitch_look = np.array([_gaze(e, c)[1] for e in eyes])
    s = _ease(k)
    end_pitch = -np.deg2rad(rng.uniform(50, 75))
    pitch = (1 - s) * np.clip(pitch_look, -0.6, 0.1) + s * np.minimum(end_pitch, pitch_look)
    # the last view looks straight at the object's top centre when that is steeper than the drawn pitch
    yaw = yaw_t + (1 - s) * np.deg2rad(rng.uniform(-15, 15))
    return _poses(eyes, yaw, pitch)


def walk_behind(scene, nav, inst, rng, cfg, n) -> np.ndarray | None:
    """Walk around an object from in front of it (its local +x side) to behind it or to its far side, looking
    at it all the way (sweep 120–200°)."""
    lo, hi = inst.aabb
    c = (lo[:2] + hi[:2]) / 2
    front = float(np.arctan2(inst.T_world_obj[1, 0], inst.T_world_obj[0, 0]))
    r = float(np.linalg.norm(hi[:2] - lo[:2]) / 2 + rng.uniform(0.5, 1.2))
    a0 = front + np.deg2rad(rng.uniform(-40, 40))
    sweep = rng.choice([-1, 1]) * np.deg2rad(rng.uniform(120, 200))
    angs = a0 + sweep * np.linspace(0, 1, n)
    xy = c + r * np.column_stack([np.cos(angs), np.sin(angs)])
    ok = (nav.clearance(xy) > 0.25) & np.array([_same_room(nav, inst, q) for q in xy])
    if not ok[0]:
        return None
    k = int(np.argmin(ok)) if not ok.all() else n  # the free run from the front
    if k < 4:
        return None
    xy = xy[:k]
    h = rng.uniform(*cfg.eye_height)
    eyes = np.column_stack([xy, np.full(len(xy), h)])
    g = np.array([_gaze(e, inst.center) for e in eyes])
    return _poses(eyes, g[:, 0] + _smooth_noise(rng, len(xy), np.deg2rad(5)), g[:, 1])


#: the turning direction of :func:`look_around` (+1: to the left, counter-clockwise seen from above)
SEARCH_TURN_SIGN = 1.0


def look_around(scene, nav, inst, rng, cfg, n) -> np.ndarray | None:
    """Look round the room for an object: standing 1–4.5 m from it in its room with it out of view, turn on the
    spot — always to the left (:data:`SEARCH_TURN_SIGN`), by 60–140° — until it is centred, tilting the gaze
    down toward it on the way.

    One turning direction is a convention, like a person who sweeps a room one way: a start image that does not
    show the object cannot say on which side it is, and a consistent sweep is what a memoryless searcher can
    learn (a mix of left and right turns averages to standing still). Every pair of the clip turns the same way.
    """
    p = _stand_near(nav, inst, rng, (1.0, 4.5), min_clear=0.35)
    if p is None:
        return None
    h = rng.uniform(*cfg.eye_height)
    eye = np.array([p[0], p[1], h])
    yaw_end, pitch_look = _gaze(eye, inst.center)
    yaw_end += np.deg2rad(rng.uniform(-8, 8))
    turn = SEARCH_TURN_SIGN * np.deg2rad(rng.uniform(60, 140))
    s = _ease(n)
    yaw = yaw_end - turn * (1 - s)
    p0, p1 = np.deg2rad(rng.uniform(-15, 0)), float(np.clip(pitch_look, np.deg2rad(-40), np.deg2rad(5)))
    pitch = (1 - s) * p0 + s * p1
    return _poses(np.repeat(eye[None], n, 0), yaw, pitch)


#: the spacing of :func:`walk_to`'s frames (metres along the walk) and the most frames a walk keeps
WALK_TO_STEP = 0.35
WALK_TO_MAX_FRAMES = 28
#: the shortest walks (metres) :func:`walk_to` starts from: the mid distances of the navigation task
WALK_TO_RANGE = (2.5, 9.5)
#: the share of walks that start with the gaze off the way (down, or down and to a side) and the frames it
#: takes to bring it back
WALK_TO_GAZE_OFF_P = 0.5
WALK_TO_GAZE_BACK_FRAMES = 3


def _gaze_along(path: np.ndarray, inst: Instance, rng: np.random.Generator, cfg: TrajectoryConfig,
                yaw_sway_deg: tuple[float, float], pitch_sway_deg: float, beyond_m: float = 0.0,
                smooth_heading: bool = True, h: float | None = None,
                end_z: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, np.ndarray]:
    """Eyes, yaw and pitch of a walk along ``path`` (M, 2) at one eye height ``h`` (drawn from the config when None),
    looking where it goes (head swaying) and turning the gaze to ``inst`` over the last ~1.2 m (``beyond_m``: how much
    farther the walk's end is than the last frame), the eye easing to ``end_z`` there when given (:func:`arrival`);
    also the eye height and the walking pitch."""
    m = len(path)
    d = np.gradient(path, axis=0)
    heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    if smooth_heading:
        heading = np.convolve(np.pad(heading, 2, mode="edge"), np.ones(5) / 5, "valid")
    if h is None:
        h = float(rng.uniform(*cfg.eye_height))
    dist_left = np.concatenate([np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1)[::-1])[::-1], [0.0]]) + beyond_m
    s = np.clip(1.0 - dist_left / 1.2, 0.0, 1.0)
    s = 0.5 - 0.5 * np.cos(np.pi * s)
    eyes = np.column_stack([path, np.full(m, h) if end_z is None else (1 - s) * h + s * end_z])
    yaw_t = np.array([_gaze(e, inst.center)[0] for e in eyes])
    pitch_t = np.array([_gaze(e, inst.center)[1] for e in eyes])
    yaw_t = heading + wrap_angle(yaw_t - heading)
    yaw = (1 - s) * (heading + _smooth_noise(rng, m, np.deg2rad(rng.uniform(*yaw_sway_deg)))) + s * yaw_t
    p0 = np.deg2rad(rng.uniform(-12, 0)) + _smooth_noise(rng, m, np.deg2rad(pitch_sway_deg))
    pitch = (1 - s) * p0 + s * np.clip(pitch_t, np.deg2rad(-55), np.deg2rad(5))
    return eyes, yaw, pitch, h, p0


def _fade(m: int, k: int) -> np.ndarray:
    """(m,) weights easing from 1 at the first frame to 0 after ``k`` frames (fewer when the clip is shorter)."""
    k = min(k, m - 1)
    r = np.zeros(m)
    r[: k + 1] = 0.5 + 0.5 * np.cos(np.pi * np.arange(k + 1) / k)
    return r


def _walk_gaze(path: np.ndarray, inst: Instance, rng: np.random.Generator, cfg: TrajectoryConfig, h: float,
               end_z: float) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Eyes, yaw and pitch of a walk along a planned ``path`` to ``inst`` (:func:`walk_to`, :func:`walk_past`):
    smoothed, frames every :data:`WALK_TO_STEP` m spaced back from the arrival, at most :data:`WALK_TO_MAX_FRAMES`
    (the far end cut), looking where it goes and turning to the object at the end; None when under 4 frames."""
    path = _resample(_smooth(_resample(path[::-1], 0.1), 7), WALK_TO_STEP)[::-1]  # spaced back from the arrival
    if len(path) < 4:
        return None
    eyes, yaw, pitch, _, _ = _gaze_along(path[-WALK_TO_MAX_FRAMES:], inst, rng, cfg, (5, 15), 4.0, h=h, end_z=end_z)
    return eyes, yaw, pitch


def walk_to(scene, nav, inst, rng, cfg, n) -> np.ndarray | None:
    """Walk to an object from afar — from another room when one is reachable — the way a person who knows the flat
    does: along the clearance-weighted shortest walk (through doorways), looking where it goes, head swaying a
    little, and turning to the object over the last metre or so.

    The clip is the supervision of repeated "go to the <object>" steps whose object is not in view yet (the
    labeller names the clip's object for every pair, :class:`~lime_sim.data.labellers.privileged.PrivilegedLabeller`):
    what the next metre of the way to it looks like from here. Frames every :data:`WALK_TO_STEP` m (``n`` is not
    used: the walk's length sets the count, at most :data:`WALK_TO_MAX_FRAMES`, the far end cut). A share
    (:data:`WALK_TO_GAZE_OFF_P`) starts with the gaze down or to a side and brings it back to the way.
    """
    h = float(rng.uniform(*cfg.eye_height))
    end = arrival(nav, inst, rng, h)
    if end is None:
        return None
    goal, end_z = end
    best = None
    for _ in range(16):
        p = nav.random_free(rng, min_clear=0.4)
        if p is None:
            return None
        path = nav.path(p, goal)
        if path is None:
            continue
        length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
        if not WALK_TO_RANGE[0] <= length <= WALK_TO_RANGE[1]:
            continue
        if not _same_room(nav, inst, p):
            best = path
            break
        if best is None:
            best = path
    if best is None:
        return None
    walk = _walk_gaze(best, inst, rng, cfg, h, end_z)
    if walk is None:
        return None
    eyes, yaw, pitch = walk
    m = len(eyes)
    # half the walks start with the gaze elsewhere — down at the floor or a table, or off to a side — and raise
    # or turn it back to the way over the first metre: where a robot that just looked at something stands when
    # it is asked again to go to the object (without these starts, repeated steps let the gaze sink to the floor)
    if rng.random() < WALK_TO_GAZE_OFF_P:
        r = _fade(m, WALK_TO_GAZE_BACK_FRAMES)
        pitch = pitch + r * np.deg2rad(rng.uniform(-50, -15))
        if rng.random() < 0.5:
            yaw = yaw + r * np.deg2rad(rng.choice([-1, 1]) * rng.uniform(20, 60))
    return _poses(eyes, yaw, pitch)


#: how far from a look-alike's footprint (metres) a :func:`walk_past` starts, and how far the look-alike must stand
#: from the object walked to
WALK_PAST_START_M = (0.6, 2.2)
WALK_PAST_APART_M = 1.5


def look_alikes(scene: Scene, inst: Instance) -> list[Instance]:
    """The objects a pointer may take for ``inst``: of its colour, or of its category in another colour
    (never ``inst`` itself, nor the walls, floors and ceilings)."""
    return [o for o in scene.objects if o.id != inst.id and not o.is_structure
            and (o.color == inst.color or o.category == inst.category)]


def walk_past(scene, nav, inst, rng, cfg, n) -> np.ndarray | None:
    """:func:`walk_to` that starts in front of a look-alike (:func:`look_alikes`: "the black cabinet" when the walk
    goes to "the black oven"), the gaze on it for the first frames and then turned to the way: the hard negatives of
    "go to <object>". The labeller names the walk's object for every pair, so in the frames that show only the
    look-alike the pointer is taught "not in view" and the motion "walk on", not "stop here". ``n`` is not used;
    None when the object has no look-alike far enough from it or no start in front of one reaches it at a mid
    distance."""
    lures = [o for o in look_alikes(scene, inst) if np.linalg.norm(o.center[:2] - inst.center[:2]) >= WALK_PAST_APART_M]
    if not lures:
        return None
    h = float(rng.uniform(*cfg.eye_height))
    end = arrival(nav, inst, rng, h)
    if end is None:
        return None
    goal, end_z = end
    path = lure = None
    for _ in range(12):
        lure = lures[int(rng.integers(len(lures)))]
        p = _stand_near(nav, lure, rng, WALK_PAST_START_M, min_clear=0.4, tries=20)
        if p is None:
            continue
        cand = nav.path(p, goal)
        if cand is None:
            continue
        length = float(np.linalg.norm(np.diff(cand, axis=0), axis=1).sum())
        if 1.5 <= length <= WALK_TO_RANGE[1]:
            path = cand
            break
    walk = None if path is None or lure is None else _walk_gaze(path, inst, rng, cfg, h, end_z)
    if walk is None or lure is None:
        return None
    eyes, yaw, pitch = walk
    m = len(eyes)
    # the first frames look at the look-alike (its centre), then the gaze eases back to the way
    r = _fade(m, WALK_TO_GAZE_BACK_FRAMES + 1)
    ly, lp = _gaze(eyes[0], lure.center)
    ly = yaw[0] + wrap_angle(ly - yaw[0])
    yaw = (1 - r) * yaw + r * ly
    pitch = (1 - r) * pitch + r * np.clip(lp, np.deg2rad(-55), np.deg2rad(5))
    return _poses(eyes, yaw, pitch)


#: the frames over which :func:`walk_from` brings a visited gaze to the way (and its camera height to a walker's)
WALK_FROM_BLEND_FRAMES = 2
#: :func:`walk_from` turns on the spot first when the way lies more than ``TURN_DEG[0]`` from the gaze, in steps of
#: ``TURN_DEG[1]``; a way more than ``TURN_DEG[2]`` off (behind) is always turned to by the left — one convention, so
#: that left and right turns do not average to standing still under the mean of the samples
WALK_FROM_TURN_DEG = (60.0, 45.0, 135.0)


def walk_from(nav: _Nav, inst: Instance, rng: np.random.Generator, cfg: TrajectoryConfig, T_start: np.ndarray,
              base_xy: np.ndarray | None = None) -> np.ndarray | None:
    """The way to ``inst`` from a camera pose a policy visited (frame 0 is ``T_start`` exactly): what a person who
    knows the flat would do next from there. When the way lies behind or beside the gaze (more than
    :data:`WALK_FROM_TURN_DEG` ``[0]`` off), turn on the spot toward it (45° a frame; a way behind, by the left); else
    bring the gaze to the way over :data:`WALK_FROM_BLEND_FRAMES` frames. Then walk the clearance-weighted shortest
    walk like :func:`walk_to` (frames every :data:`WALK_TO_STEP` m, at most :data:`WALK_TO_MAX_FRAMES` in all, the
    far end cut), turning to the object over the last metre. The supervision of navigation rollouts
    (:mod:`lime_sim.data.rollouts`, DAgger): the states are the policy's own, the next steps the route's.

    The walk starts at the camera's floor point or, when that lies too close to furniture for the walking grid,
    at ``base_xy`` (the robot's base). None when neither reaches a standing point near the object.
    """
    T0 = np.asarray(T_start, dtype=np.float64)
    h = float(rng.uniform(*cfg.eye_height))
    end = arrival(nav, inst, rng, h)
    if end is None:
        return None
    goal, end_z = end
    start = T0[:2, 3].copy()
    path = nav.path(start, goal)
    if path is None and base_xy is not None:
        path = nav.path(np.asarray(base_xy, float)[:2], goal)
        if path is not None:
            path = np.concatenate([start[None], path])
    if path is None:
        return None
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    if length < 2 * WALK_TO_STEP:  # already near: step to the standing point while turning to the object
        path = _lerp(start, goal, 3)
    else:
        path = _resample(_smooth(_resample(path, 0.1), 7), WALK_TO_STEP)
        if len(path) <= WALK_TO_MAX_FRAMES and np.linalg.norm(path[-1] - goal) > 0.02:
            path = np.concatenate([path, goal[None]])  # an uncut walk ends at the arrival itself
        path = path[:WALK_TO_MAX_FRAMES]
        if len(path) < 3:
            path = _lerp(start, path[-1], 3)
    m = len(path)
    # a cut walk: the standing point is farther on than the last frame
    eyes, yaw, pitch, h, p0 = _gaze_along(path, inst, rng, cfg, (5, 10), 3.0, float(np.linalg.norm(goal - path[-1])),
                                          smooth_heading=m >= 5, h=h, end_z=end_z)
    f0 = T0[:3, 2]
    yaw0, pitch0 = float(np.arctan2(f0[1], f0[0])), float(np.arcsin(np.clip(f0[2], -1.0, 1.0)))
    off = float(wrap_angle(yaw[0] - yaw0))
    on, step, behind = np.deg2rad(WALK_FROM_TURN_DEG)
    if abs(off) > on:  # turn on the spot first, 45° a frame, to within one step of the way
        turn = off if abs(off) <= behind else (off if off > 0 else off + 2 * np.pi)  # behind: by the left
        n_turn = int(np.ceil(abs(turn) / step))
        ty = yaw0 + np.sign(turn) * np.minimum(np.arange(1, n_turn) * step, abs(turn))  # the in-place frames
        keep = max(0, WALK_TO_MAX_FRAMES - len(ty) - 1)
        t_eyes = np.column_stack([np.repeat(path[:1], len(ty), 0), np.full(len(ty), eyes[0, 2])])
        eyes = np.concatenate([eyes[:1], t_eyes, eyes[1 : keep + 1]])
        yaw = np.concatenate([[yaw0], ty, yaw0 + turn + wrap_angle(yaw[1 : keep + 1] - yaw[0])])
        pitch = np.concatenate([[pitch0], np.full(len(ty), p0[0]), pitch[1 : keep + 1]])
        r = _fade(len(eyes), WALK_FROM_BLEND_FRAMES)
        pitch = pitch + r * (pitch0 - pitch[0])
    else:  # from the visited gaze to the way's over the first frames
        r = _fade(m, WALK_FROM_BLEND_FRAMES)
        yaw = yaw + r * wrap_angle(yaw0 - yaw[0])
        pitch = pitch + r * (pitch0 - pitch[0])
    eyes[:, 2] = eyes[:, 2] + r * (T0[2, 3] - eyes[0, 2])
    Ts = _poses(eyes, yaw, pitch)
    Ts[0] = T0
    return Ts


INTERACTIONS: dict[str, tuple[Callable, tuple[str, ...] | None]] = {
    "approach": (approach, None),
    "look_under": (look_under, TABLE_CATEGORIES),
    "walk_around": (walk_around, None),
    "look_up": (look_up, TALL_CATEGORIES),
    "turn_to": (turn_to, ()),
    "step_back": (step_back, None),
    "look_down": (look_down, None),
    "walk_behind": (walk_behind, None),
    "look_around": (look_around, None),
    "walk_to": (walk_to, None),
    "search_to": (walk_to, None),
    "walk_past": (walk_past, None),
}
#: the default activity cycle (walking up to things is the common task); the v3 datasets were mined with it
DEFAULT_CYCLE = ("approach", "look_under", "walk_around", "look_up", "turn_to", "step_back", "approach", "approach",
                 "walk_around")


def interactions(scene: Scene, rng: np.random.Generator, cfg: TrajectoryConfig, nav: _Nav | None = None) -> list[Trajectory]:
    """``cfg.interactions`` body-scale interaction clips (activities cycled, targets drawn per clip)."""
    nav = nav or _Nav(scene)
    objs = [o for o in scene.objects if o.parent is None or o.category in ("tv", "laptop", "vase", "small plant")]
    out = []
    acts = list(cfg.activities or DEFAULT_CYCLE)
    start = int(rng.integers(len(acts)))
    for k in range(cfg.interactions):
        act = acts[(start + k) % len(acts)]
        fn, cats = INTERACTIONS[act]
        pool: list = (list(scene.objects) if act in ("approach", "look_down", "look_around") else objs) if cats is None else [
            o for o in scene.objects if o.category in cats]
        if cats == ():
            pool = [None]
        if act == "walk_to":  # the destinations of walks: furniture standing on the floor
            pool = [o for o in scene.objects if o.parent is None]
        if act == "walk_past":  # walks to floor furniture that has a look-alike elsewhere in the flat
            pool = [o for o in scene.objects if o.parent is None and look_alikes(scene, o)]
        if act == "search_to":  # what a search looks for: anything in the flat, best from another room (walk_to)
            pool = list(scene.objects)
        if act == "walk_behind":  # an object's back can only be seen when it does not stand against a wall
            pool = [o for o in objs if o.parent is None and not (o.category in ASSETS and ASSETS[o.category].wall)]
        if not pool:
            act, fn, pool = "approach", approach, objs
        if not pool:
            continue
        inst = pool[int(rng.integers(len(pool)))]
        n = int(rng.integers(cfg.interaction_frames[0], cfg.interaction_frames[1] + 1))
        Ts = fn(scene, nav, inst, rng, cfg, n)
        if Ts is None or len(Ts) < 3:
            continue
        out.append(Trajectory("interaction", act, Ts, cfg.intrinsics(rng), scene.spec.seed,
                              target=inst.name if inst is not None else None, name=f"{act}{k}"))
    return out


def scene_trajectories(scene: Scene, rng: np.random.Generator, cfg: TrajectoryConfig) -> list[Trajectory]:
    """Room tours plus interaction clips for one scene (poses only)."""
    nav = _Nav(scene)
    out = []
    for k in range(cfg.tours):
        t = room_tour(scene, rng, cfg, nav)
        if t is not None:
            t.name = f"tour{k}"
            out.append(t)
    out += interactions(scene, rng, cfg, nav)
    return out


def camera_ok(scene: Scene, T_world_cam: np.ndarray, min_clear: float = 0.12) -> bool:
    """The camera centre is inside a room and not inside or touching geometry."""
    c = np.asarray(T_world_cam)[:3, 3]
    return scene.room_of(c[:2]) is not None and float(scene.clearance(c[None])[0]) >= min_clear


def render_trajectory(backend, traj: Trajectory) -> Trajectory:
    """Render every pose of ``traj`` (fills ``traj.frames``)."""
    traj.frames = [backend.render(traj.intrinsics, T) for T in traj.T_world_cam]
    return traj


__all__ = [
    "ACTIVITIES",
    "ROUTE_KINDS",
    "SEARCH_TURN_SIGN",
    "SOURCES",
    "WALK_FROM_BLEND_FRAMES",
    "WALK_FROM_TURN_DEG",
    "WALK_TO_GAZE_BACK_FRAMES",
    "WALK_TO_GAZE_OFF_P",
    "WALK_TO_MAX_FRAMES",
    "WALK_TO_RANGE",
    "WALK_TO_STEP",
    "Trajectory",
    "TrajectoryConfig",
    "camera_ok",
    "interactions",
    "look_alikes",
    "look_at",
    "render_trajectory",
    "room_tour",
    "scene_trajectories",
    "walk_from",
    "walk_past",
    "walk_to",
]
