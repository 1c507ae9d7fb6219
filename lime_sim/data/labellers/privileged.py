"""The privileged labeller: fills the paper's schema from the simulator's segmentation, depth and registry.

What it reads and how it decides (all thresholds in :class:`PrivilegedConfig`):

* visibility of every object instance in both frames = its pixel count in the segmentation;
  **newly visible** = (almost) absent from the start frame and clearly visible in the goal frame;
  ``where_relative_to_current`` from the object's centre in the start camera (OpenCV) frame;
* **enhanced** = visible in both and (a) at least ``grow`` times larger, (b) no longer cut off by the
  image border, (c) seen from a side ≥ ``side_deg`` away, or (d) seen from below (camera under its top);
* situations that give explore / navigate intents: looking under a table, looking up at a tall
  object, turning to one side, stepping back for an overview, entering another room, revealing what a
  foreground object hid, walking up to an object, looking down on an object from above (the goal camera
  over its footprint, above its top, pitched down), walking round to an object's back (behind the side it
  faces);
* ``motion_type`` from the pose (:func:`lime_sim.data.pose.motion_type`); ``info_gain_present`` is
  false for static moves and moves that reveal nothing, and such pairs get no intentions.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from lime_sim.data.labellers.base import LABELLERS, PairContext
from lime_sim.data.pose import RelativeMotion, motion_type
from lime_sim.data.schema import EnhancedView, Intention, NewlyVisible, PairLabel
from lime_sim.geometry.se3 import inv, transform_points
from lime_sim.language.intents import Referent, display_category, make_intents, room_phrase
from lime_sim.world.assets import ASSETS

_MOTION_WORDS = {
    "stay": "barely moves", "move_forward": "moves forward", "move_backward": "steps back",
    "strafe_left": "steps to the left", "strafe_right": "steps to the right", "move_up": "rises",
    "move_down": "crouches down", "turn_left": "turns left", "turn_right": "turns right", "tilt_up": "tilts up",
    "tilt_down": "tilts down", "orbit_left": "circles to the left", "orbit_right": "circles to the right",
    "compound": "moves and turns",
}


@dataclass(frozen=True)
class PrivilegedConfig:
    visible_frac: float = 0.003  # ≥ this fraction of the pixels: visible
    absent_frac: float = 0.0004  # < this fraction: absent
    grow: float = 1.8
    side_deg: float = 45.0
    near_m: float = 1.3  # "walked up to" distance from the goal camera to the object's footprint
    above_m: float = 0.35  # "from above": the goal camera this far over the object's top,
    above_reach_m: float = 0.6  # within this horizontal distance of its footprint,
    above_pitch_deg: float = 40.0  # looking down at least this steeply
    phrasings: int = 2  # intent phrasings per kind for the primary anchor
    max_items: int = 4


def _where(c_start: np.ndarray, hfov: float, vfov: float) -> str:
    x, y, z = c_start
    bearing = np.degrees(np.arctan2(x, z))
    elev = np.degrees(np.arctan2(-y, np.hypot(x, z)))
    d = float(np.linalg.norm(c_start))
    side = "left" if bearing < 0 else "right"
    hh = np.degrees(hfov) / 2
    if abs(bearing) <= hh:
        if elev < -np.degrees(vfov) / 2:
            w = "below the current view"
        elif elev > np.degrees(vfov) / 2:
            w = "above the current view"
        else:
            w = "ahead, hidden from the current view"
    elif abs(bearing) <= 115:
        w = f"to the {side}"
    else:
        w = f"behind, to the {side}"
    return f"{w}, about {d:.1f} m away"


def _short_where(c_start: np.ndarray) -> str:
    x, y, z = c_start
    bearing = np.degrees(np.arctan2(x, z))
    elev = np.degrees(np.arctan2(-y, np.hypot(x, z)))
    if abs(bearing) > 115:
        return "behind"
    if abs(bearing) > 25:
        return "on the left" if bearing < 0 else "on the right"
    if elev < -25:
        return "below"
    return "ahead"


@LABELLERS.register("privileged")
class PrivilegedLabeller:
    """Ground-truth labeller (needs ``ctx.scene``, ``ctx.seg_*`` and ``ctx.depth_*``)."""

    name = "privileged"

    def __init__(self, config: PrivilegedConfig | None = None, **kw) -> None:
        self.config = config or PrivilegedConfig(**kw)

    # ------------------------------------------------------------------------------------ helpers
    def _referent(self, scene, inst, T_world_view: np.ndarray, rng: np.random.Generator) -> Referent:
        rel = None
        if inst.parent is not None:
            rel = f"on the {display_category(scene.by_name(inst.parent).category)}"
        else:
            others = [o for o in scene.objects if o.parent is None and o.room == inst.room and o.id != inst.id
                      and o.category != inst.category]
            if others:
                d = [np.linalg.norm(o.center[:2] - inst.center[:2]) for o in others]
                k = int(np.argmin(d))
                if d[k] < 1.8:
                    ref = others[k]
                    a, b = transform_points(inv(T_world_view), np.stack([inst.center, ref.center]))
                    if abs(a[0] - b[0]) > 0.3 and rng.random() < 0.7:
                        rel = f"{'left' if a[0] < b[0] else 'right'} of the {display_category(ref.category)}"
                    else:
                        rel = f"next to the {display_category(ref.category)}"
        if rel is None and inst.room and rng.random() < 0.5:
            rel = f"in {room_phrase(scene.spec.room(inst.room).type)}"
        return Referent(inst.name, display_category(inst.category), inst.color, rel)

    @staticmethod
    def _kind(inst) -> str:
        a = ASSETS.get(inst.category)
        return "object" if a is not None and a.small else "furniture"

    # ------------------------------------------------------------------ per-intent caption + target
    #: per (intent kind, situation): the observation gain in words, about the intent's own object and
    #: written only from what the *start* image and the intent support (no side words from the goal frame)
    CAPTIONS = {
        ("explore", "under"): "the space under {a}", ("inspect", "below"): "{a} seen from below",
        ("find", "object"): "{a} comes into view", ("explore", "behind"): "what is behind {a}",
        ("inspect", "closer"): "a closer view of {a}", ("inspect", "side"): "{a} seen from another side",
        ("inspect", "full"): "{a} fully in view", ("navigate", "object"): "{a} up close",
        ("navigate", "route"): "the way to {a}", ("find", "route"): "the way to {a}",
        ("navigate", "room"): "{r} comes into view", ("explore", "room"): "more of {r}",
        ("explore", "up"): "the upper part of {a}", ("explore", "overview"): "a wider view of {r}",
        ("explore", "side"): "what is on the {s} side",
        ("inspect", "above"): "{a} seen from above", ("explore", "back"): "the back of {a}",
    }

    def _intent_meta(self, ctx: PairContext, kind: str, situation: str, anchor: str, inst, room: str, side: str,
                     vis: float, counts: np.ndarray) -> dict:
        """One intention's caption and its target as the *start* frame sees it (training-time supervision).

        ``target``: the instance id, its centre in the start camera (OpenCV, metres), its pixel fraction in
        the start frame and the fraction of each cell of a 16 × 9 grid its pixels cover (sparse
        ``[[cell, frac], ...]``, cell = row·16 + col). A visible target's caption also says where it is in
        the start image (ahead / on the left / on the right): the start image supports that word.
        """
        cap = self.CAPTIONS.get((kind, situation), "{a}").format(a=anchor, r=room or anchor, s=side)
        meta: dict = {"kind": kind, "situation": situation, "anchor": anchor, "caption": cap, "target": None}
        if inst is None:
            return meta
        seg = ctx.seg_start
        assert seg is not None, "the privileged labeller needs the start frame's segmentation"
        H, W = seg.shape
        c = transform_points(inv(ctx.T_world_start), inst.center[None])[0]
        px = int(counts[inst.id]) if inst.id < len(counts) else 0
        t: dict = {"id": int(inst.id), "c_start": [round(float(v), 4) for v in c], "px_frac": round(px / (H * W), 6),
                   "visible": bool(px >= vis), "grid": []}
        if px > 0:
            t["grid"] = grid_fractions(seg == inst.id)
        if t["visible"] and situation not in ("side", "room", "overview"):
            bearing = np.degrees(np.arctan2(c[0], c[2]))
            where = "ahead" if abs(bearing) < 12 else ("on the left" if bearing < 0 else "on the right")
            meta["caption"] = f"{cap}, {where}"
        meta["target"] = t
        return meta

    # -------------------------------------------------------------------------------------- label
    def label(self, ctx: PairContext, rng: np.random.Generator) -> PairLabel:
        c = self.config
        scene = ctx.scene
        if scene is None or ctx.seg_start is None or ctx.seg_goal is None:
            raise ValueError("the privileged labeller needs the scene and both segmentations")
        p = _Pair.of(ctx, c)
        new, enh = self._changes(p)
        room_s, room_g = scene.room_of(p.cam_s[:2]), scene.room_of(p.cam_g[:2])
        room_changed = room_s is not None and room_g is not None and room_s.name != room_g.name
        goal_room = room_phrase(room_g.type) if room_g is not None else "the room"

        newly = [NewlyVisible(item=self._referent(scene, o, p.T_g, rng).canonical, kind=self._kind(o),
                              where_relative_to_current=_where(transform_points(inv(p.T_s), o.center[None])[0],
                                                               p.intr.hfov, p.intr.vfov)) for _, o in new]
        enhanced = [EnhancedView(item=f"the {o.color} {display_category(o.category)}", change=ch[1]) for _, o, ch in enh]
        if room_changed:
            newly.append(NewlyVisible(item=goal_room, kind="region", where_relative_to_current="through the doorway"))

        # ---------------------------------------------------------------- situations → intents
        acc = _Intents(self, ctx, p, rng, ctx.extras.get("route_target"))  # route: a walk_to clip's destination
        under, enh = self._object_intents(acc, new, enh, goal_room)
        self._motion_intents(acc, new, room_changed, goal_room)
        info = p.mt != "stay" and bool(acc.intents)
        if not info:
            acc.intents, acc.clauses = [], []
        cap_short, reason, cap_long = _captions(acc.clauses, p, info, newly, enhanced)
        q = 5
        if info:
            gpx = max([px for px, _ in new] + [p.cg[o.id] for _, o, _ in enh] + [0])
            q -= int(gpx < 3 * p.vis)
            if ctx.depth_goal is not None:
                q -= int(np.mean(ctx.depth_goal > 0) < 0.8)
            q -= int(not new and not under)
        else:
            q = 1
        ctx.extras["targets"] = dict(acc.targets) if info else {}
        ctx.extras["intent_specs"] = acc.specs if info else []
        ctx.extras["intent_meta"] = acc.metas if info else []
        return PairLabel(
            motion_type=p.mt, info_gain_present=info, reason=reason, newly_visible=newly, enhanced_views=enhanced,
            spatial_anchor=(acc.anchor_sentence + ".") if acc.anchor_sentence else f"The camera is in {goal_room}.",
            caption_long=cap_long, caption_short=cap_short, intentions=acc.intents, quality_self_score=max(1, q),
        )

    def _changes(self, p: _Pair) -> tuple[list, list]:
        """The objects newly visible in the goal frame (pixels, inst) and those seen better (ratio, inst, change),
        each list best first and at most ``max_items`` long."""
        c, ctx = self.config, p.ctx
        new, enh = [], []  # (score, inst, extra)
        for iid, o in p.objs.items():
            ps, pg = int(p.cs[iid]) if iid < len(p.cs) else 0, int(p.cg[iid]) if iid < len(p.cg) else 0
            if pg >= p.vis and ps < p.absent:
                new.append((pg, o))
            elif pg >= p.vis and ps >= p.vis:
                change = None
                b0 = np.arctan2(p.cam_s[1] - o.center[1], p.cam_s[0] - o.center[0])
                b1 = np.arctan2(p.cam_g[1] - o.center[1], p.cam_g[0] - o.center[0])
                dside = abs(np.degrees((b1 - b0 + np.pi) % (2 * np.pi) - np.pi))
                if p.cam_g[2] < o.top_z - 0.05 <= p.cam_s[2] and ASSETS.get(o.category) and ASSETS[o.category].surface:
                    change = ("below", "seen from below, revealing the space under it")
                elif pg >= c.grow * ps:
                    change = ("closer", "appears larger and closer")
                elif dside >= c.side_deg and np.linalg.norm(p.cam_g[:2] - o.center[:2]) < 4.0:
                    change = ("side", "seen from a different side")
                elif _on_border(ctx.seg_start, iid, p.H, p.W) and not _on_border(ctx.seg_goal, iid, p.H, p.W):
                    change = ("full", "no longer cut off by the image border")
                if change:
                    enh.append((pg / max(ps, 1), o, change))
        new.sort(key=lambda x: -x[0])
        enh.sort(key=lambda x: -x[0])
        return new[: c.max_items], enh[: c.max_items]

    def _above_and_back(self, p: _Pair) -> tuple:
        """The object the goal camera newly looks down on from above, and the one it newly sees from behind
        (of several candidates, the one the goal camera looks at)."""
        c = self.config
        above = [(int(p.cg[iid]), o) for iid, o in p.objs.items() if iid < len(p.cg) and p.cg[iid] >= 3 * p.vis
                 and _over(c, p.T_g, o) and not _over(c, p.T_s, o)]
        above_obj = min(above, key=lambda x: _off_axis(p.T_g, x[1]))[1] if above else None
        backs = [(int(p.cg[iid]), o) for iid, o in p.objs.items() if iid < len(p.cg) and p.cg[iid] >= 3 * p.vis
                 and o.parent is None and _at_back(p.T_g, o) and not _at_back(p.T_s, o)]
        back_obj = min(backs, key=lambda x: _off_axis(p.T_g, x[1]))[1] if backs else None
        return above_obj, back_obj

    def _object_intents(self, acc: _Intents, new: list, enh: list, goal_room: str) -> tuple[list, list]:
        """Intents about one object: seen from above, from behind, under it, newly found (and what hid it),
        seen better. Returns the "seen from below" changes and the others left (the one seen from above dropped)."""
        p, rng, scene = acc.p, acc.rng, acc.ctx.scene
        above_obj, back_obj = self._above_and_back(p)
        if above_obj is not None:
            enh = [e for e in enh if e[1].id != above_obj.id]
        under = [(s, o, ch) for s, o, ch in enh if ch[0] == "below"]
        if above_obj is not None:
            ref = self._referent(scene, above_obj, p.T_g, rng)
            acc.add("inspect", "above", ref=ref, anchor=ref.canonical, category=above_obj.category, inst=above_obj)
            acc.clauses.append(f"{ref.canonical} seen from above")
        if back_obj is not None:
            ref = self._referent(scene, back_obj, p.T_g, rng)
            acc.add("explore", "back", ref=ref, anchor=ref.canonical, category=back_obj.category, inst=back_obj)
            acc.clauses.append(f"the back of {ref.canonical}")
        if under:
            _, o, _ = under[0]
            ref = self._referent(scene, o, p.T_g, rng)
            acc.add("explore", "under", ref=ref, anchor=ref.canonical, category=o.category, inst=o)
            acc.add("inspect", "below", ref=ref, anchor=ref.canonical, category=o.category, inst=o)
            acc.clauses.append(f"the space under {ref.canonical} comes into view")
        if new:
            self._find_intents(acc, new, goal_room, back_obj)
        if enh and not under and above_obj is None:
            _, o, ch = enh[0]
            ref = self._referent(scene, o, p.T_g, rng)
            acc.add("inspect", ch[0], ref=ref, anchor=ref.canonical, category=o.category, inst=o)
            short = {"closer": f"a closer view of {ref.canonical}", "side": f"{ref.canonical} seen from another side",
                     "full": f"{ref.canonical} fully in view"}[ch[0]]
            acc.clauses.append(short)
            if not acc.anchor_sentence:
                acc.anchor_sentence = f"{ref.canonical} is {ref.relation or 'in ' + goal_room}"
        return under, enh

    def _find_intents(self, acc: _Intents, new: list, goal_room: str, back_obj) -> None:
        """"Find" the best newly visible object (and maybe the second), and "explore behind" what hid it."""
        p, rng, scene, ctx = acc.p, acc.rng, acc.ctx.scene, acc.ctx
        seg_start = ctx.seg_start
        assert seg_start is not None  # checked by label()
        _, o = new[0]
        ref = self._referent(scene, o, p.T_g, rng)
        c_s = transform_points(inv(p.T_s), o.center[None])[0]
        acc.add("find", "object", ref=ref, anchor=ref.canonical, category=o.category, inst=o)
        acc.clauses.append(f"{ref.canonical} {ref.relation + ' ' if ref.relation else ''}comes into view {_short_where(c_s)}")
        acc.anchor_sentence = f"{ref.canonical} is {ref.relation or 'in ' + goal_room}"
        if len(new) > 1 and rng.random() < 0.6:
            _, o2 = new[1]
            ref2 = self._referent(scene, o2, p.T_g, rng)
            acc.add("find", "object", ref=ref2, anchor=ref2.canonical, category=o2.category, n=1, inst=o2)
        # what hid it: the start frame's pixel at its projected centre
        pc = transform_points(inv(p.T_s), o.center[None])[0]
        if pc[2] > 0.2:
            u = p.intr.fx * pc[0] / pc[2] + p.intr.cx
            v = p.intr.fy * pc[1] / pc[2] + p.intr.cy
            if 0 <= u < p.W and 0 <= v < p.H:
                hid = int(seg_start[int(v), int(u)])
                if (hid in p.objs and hid != o.id and ctx.depth_start is not None
                        and ctx.depth_start[int(v), int(u)] < pc[2] - 0.3
                        and (back_obj is None or hid != back_obj.id)):
                    h = p.objs[hid]
                    href = self._referent(scene, h, p.T_s, rng)
                    acc.add("explore", "behind", ref=href, anchor=href.canonical, category=h.category, inst=h)

    def _motion_intents(self, acc: _Intents, new: list, room_changed: bool, goal_room: str) -> None:
        """Intents of the move itself: walked up to an object, another room, looking up at a tall object, an
        overview, a turn to one side, more of the room, a step of the way to the clip's destination."""
        c, p, rng, scene = self.config, acc.p, acc.rng, acc.ctx.scene
        cg, cam_s, cam_g, m = p.cg, p.cam_s, p.cam_g, p.m
        # walked up to an object
        best_near = None
        for iid, o in p.objs.items():
            if cg[iid] < p.vis or o.parent is not None:
                continue
            lo, hi = o.aabb
            dg = np.linalg.norm(np.maximum(0, np.maximum(lo[:2] - cam_g[:2], cam_g[:2] - hi[:2])))
            ds = np.linalg.norm(np.maximum(0, np.maximum(lo[:2] - cam_s[:2], cam_s[:2] - hi[:2])))
            if dg < c.near_m and ds > dg + 0.5 and (best_near is None or cg[iid] > best_near[0]):
                best_near = (int(cg[iid]), o)
        if best_near is not None:
            o = best_near[1]
            ref = self._referent(scene, o, p.T_g, rng)
            acc.add("navigate", "object", ref=ref, anchor=ref.canonical, category=o.category, inst=o)
            if not acc.clauses:
                acc.clauses.append(f"{ref.canonical} up close")
        if room_changed:
            acc.add("navigate", "room", room=goal_room, anchor=goal_room)
            acc.add("explore", "room", room=goal_room, anchor=goal_room)
            acc.clauses.insert(0, f"{goal_room} comes into view through the door")
        # looking up at a tall object
        if np.degrees(m.pitch) >= 12 and p.T_g[2, 2] > np.sin(np.radians(5)):  # tilted up, and looking above horizontal
            tall = [(cg[o.id], o) for o in p.objs.values() if cg[o.id] >= p.vis and o.top_z > cam_g[2] - 0.4]
            if tall:
                o = max(tall, key=lambda x: x[0])[1]
                ref = self._referent(scene, o, p.T_g, rng)
                acc.add("explore", "up", ref=ref, anchor=ref.canonical, category=o.category, inst=o)
                acc.clauses.append(f"the upper part of {ref.canonical}")
        if len(new) >= 3 and m.t[2] < -0.5:
            acc.add("explore", "overview", room=goal_room, anchor=goal_room)
            acc.clauses.append(f"a wider view of {goal_room}")
        elif abs(np.degrees(m.yaw)) >= 40 and new:
            side = "right" if m.yaw > 0 else "left"
            acc.add("explore", "side", side=side, anchor=f"the {side} side")
        elif len(new) >= 2 and not room_changed:
            acc.add("explore", "room", room=goal_room, anchor=goal_room)

        route = acc.route
        if route is None:
            return
        if acc.ctx.extras.get("route_kind", "navigate") == "find":
            # a step of a search that knows where the object is (search_to clips, exploration rollouts): "find <it>"
            # asks for this next view until it comes into view (then the find intent above names it already)
            if not any(mt["kind"] == "find" and (mt.get("target") or {}).get("id") == route.id for mt in acc.metas):
                ref = self._referent(scene, route, p.T_g, rng)
                acc.add("find", "route", ref=ref, anchor=ref.canonical, category=route.category, inst=route)
                acc.clauses.append(f"the way to {ref.canonical}")
        elif not any(sp["kind"] == "navigate" for sp in acc.specs):
            # a step of the way to an object, in view or not: "go to <it>" asks for this next view
            ref = self._referent(scene, route, p.T_g, rng)
            acc.add("navigate", "route", ref=ref, anchor=ref.canonical, category=route.category, inst=route)
            acc.clauses.append(f"the way to {ref.canonical}")


@dataclass
class _Pair:
    """What every stage of :meth:`PrivilegedLabeller.label` reads about one start–goal pair."""

    ctx: PairContext
    objs: dict
    cs: np.ndarray  # pixels per instance id, start frame
    cg: np.ndarray  # … and goal frame
    vis: float  # visible: at least this many pixels
    absent: float  # absent: fewer
    H: int
    W: int
    T_s: np.ndarray
    T_g: np.ndarray
    m: RelativeMotion
    mt: str
    intr: Any
    cam_s: np.ndarray
    cam_g: np.ndarray

    @classmethod
    def of(cls, ctx: PairContext, c: PrivilegedConfig) -> _Pair:
        assert ctx.scene is not None and ctx.seg_start is not None and ctx.seg_goal is not None
        H, W = ctx.seg_start.shape
        npx = H * W
        vis, absent = max(12, c.visible_frac * npx), max(2, c.absent_frac * npx)
        objs = {o.id: o for o in ctx.scene.objects}
        n = max(max(objs, default=0), int(ctx.seg_start.max()), int(ctx.seg_goal.max())) + 2
        cs = np.bincount((ctx.seg_start.ravel() + 1), minlength=n)[1:]
        cg = np.bincount((ctx.seg_goal.ravel() + 1), minlength=n)[1:]
        T_s, T_g = ctx.T_world_start, ctx.T_world_goal
        T_sg = ctx.T_start_goal
        return cls(ctx, objs, cs, cg, vis, absent, H, W, T_s, T_g, RelativeMotion.of(T_sg), motion_type(T_sg),
                   ctx.intrinsics, T_s[:3, 3], T_g[:3, 3])


class _Intents:
    """The intentions of one pair as the situations add them, with their specs, targets, metadata and the
    clauses of the captions."""

    def __init__(self, labeller: PrivilegedLabeller, ctx: PairContext, p: _Pair, rng: np.random.Generator,
                 route) -> None:
        self.labeller, self.ctx, self.p, self.rng, self.route = labeller, ctx, p, rng, route
        self.intents: list[Intention] = []
        self.targets: dict[str, str] = {}
        self.clauses: list[str] = []
        self.anchor_sentence = ""
        self.specs: list[dict] = []
        self.metas: list[dict] = []

    def add(self, kind, situation, ref=None, room="", side="", anchor="", category=None, n=None, inst=None) -> None:
        if self.route is not None and kind == "navigate" and inst is not self.route:
            return
        n = self.labeller.config.phrasings if n is None else n
        for t in make_intents(kind, situation, self.rng, n, ref=ref, room=room, side=side):
            self.intents.append(Intention(text=t, kind=kind, anchor=anchor))
        self.specs.append({"kind": kind, "situation": situation, "ref": ref, "room": room, "side": side,
                           "anchor": anchor, "category": category})
        if category:
            self.targets[anchor] = category
        self.metas.append(self.labeller._intent_meta(self.ctx, kind, situation, anchor, inst, room, side, self.p.vis,
                                                     self.p.cs))


def _on_border(seg, iid, H: int, W: int) -> bool:
    ys, xs = np.nonzero(seg == iid)
    return bool(len(xs)) and (xs.min() == 0 or ys.min() == 0 or xs.max() == W - 1 or ys.max() == H - 1)


def _over(c: PrivilegedConfig, T, o) -> bool:
    """The camera of T looks down on o from above."""
    p, f = T[:3, 3], T[:3, 2]
    lo, hi = o.aabb
    dxy = float(np.linalg.norm(np.maximum(0, np.maximum(lo[:2] - p[:2], p[:2] - hi[:2]))))
    return bool(p[2] > o.top_z + c.above_m and dxy <= c.above_reach_m
                and f[2] < -np.sin(np.radians(c.above_pitch_deg)))


def _at_back(T, o) -> bool:
    """The camera of T is behind o (objects face their local +x)."""
    back = -o.T_world_obj[:3, 0]
    return bool((T[:3, 3] - o.T_world_obj[:3, 3]) @ back > (o.aabb[1] - o.aabb[0])[:2].max() / 2 + 0.1)


def _off_axis(T_g, o) -> float:
    """The angle between the goal camera's axis and the object's centre."""
    d = o.center - T_g[:3, 3]
    return float(np.arccos(np.clip(T_g[:3, 2] @ d / max(np.linalg.norm(d), 1e-6), -1.0, 1.0)))


def _captions(clauses: list[str], p: _Pair, info: bool, newly: list, enhanced: list) -> tuple[str, str, str]:
    """(caption_short, reason, caption_long) of a pair from its clauses."""
    cap_short = ", and ".join(clauses[:2]) if clauses else "nothing new comes into view"
    words = cap_short.split()
    if len(words) > 20:
        cap_short = clauses[0] if len(clauses[0].split()) <= 20 else " ".join(clauses[0].split()[:20])
    mw = _MOTION_WORDS[p.mt]
    m = p.m
    if info:
        reason = f"The camera {mw} ({m.distance:.1f} m, {np.degrees(m.angle):.0f}°), so that " + (
            ("; ".join(clauses)) + "."
        )
        detail = []
        if newly:
            detail.append("newly visible: " + ", ".join(f"{v.item} ({v.where_relative_to_current})" for v in newly))
        if enhanced:
            detail.append("seen better: " + ", ".join(f"{e.item} ({e.change})" for e in enhanced))
        cap_long = f"After the camera {mw}, the next view reveals {'; '.join(clauses)}. " + ". ".join(detail).capitalize() + "."
    else:
        reason = f"The camera {mw}; no object enters the view or is seen clearly better."
        cap_long = "The next view shows nothing that was not already visible."
    return cap_short, reason, cap_long


def heldout_intentions(specs: list[dict], rng: np.random.Generator, n: int = 1) -> list[dict]:
    """Held-out phrasings (:data:`~lime_sim.language.intents.HELDOUT_TEMPLATES`) of the same intents."""
    out = []
    for s in specs:
        for t in make_intents(s["kind"], s["situation"], rng, n, ref=s["ref"], room=s["room"], side=s["side"], heldout=True):
            out.append({"text": t, "kind": s["kind"], "anchor": s["anchor"]})
    return out


GRID_W, GRID_H = 16, 9  # the target-mask grid of the mined records (the 256 × 144 model's patch grid)


def grid_fractions(mask: np.ndarray, gw: int = GRID_W, gh: int = GRID_H) -> list[list]:
    """Sparse ``[[cell, fraction], ...]`` of a boolean (H, W) mask over a ``gw × gh`` grid (cell = row·gw + col)."""
    H, W = mask.shape
    ys = np.arange(H) * gh // H
    xs = np.arange(W) * gw // W
    cell = np.zeros((gh, gw), np.float64)
    np.add.at(cell, (np.broadcast_to(ys[:, None], (H, W)), np.broadcast_to(xs[None, :], (H, W))), mask.astype(np.float64))
    area = np.bincount(ys, minlength=gh)[:, None] * np.bincount(xs, minlength=gw)[None, :]
    frac = cell / np.maximum(area, 1)
    return [[int(i), round(float(frac.flat[i]), 4)] for i in np.flatnonzero(frac > 0)]


def grid_dense(sparse: list, gw: int = GRID_W, gh: int = GRID_H) -> np.ndarray:
    """The dense (gh, gw) float32 grid of :func:`grid_fractions`' output."""
    out = np.zeros(gh * gw, np.float32)
    for i, f in sparse:
        out[int(i)] = float(f)
    return out.reshape(gh, gw)
