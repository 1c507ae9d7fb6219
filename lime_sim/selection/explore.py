"""``explore_then_mean``: navigation without a map, from what the robot has seen only.

The paper navigates by repeating one target-directed intent and executing the mean of LIME's
samples. Without a memory that walks in circles when the target is out of view: every step's mean
points back to where the robot already looked. This strategy adds the smallest memory there is —
the camera poses the robot has visited (``SelectionContext.visited``, its own trajectory):

* **target not in view**: LIME's samples ordered by how far they lead from every visited place
  (the horizontal distance from the sample's camera centre to the nearest visited one; ties: the
  sample farther from the current camera), then their mean;
* **target in view**: the paper's mean (then the samples nearest it), as in :class:`~.strategies.Mean`; with
  ``keep_m`` (navigation gives 1.0 m, ``NAV_KEEP_M`` in :mod:`lime_sim.tasks.navigation`) every such pose that would
  end nearer than ``keep_m`` to the surface point the pointer shows (the robot's own depth at the pointer) is held
  back along its walk to ``keep_m`` from it — the overshoot guard, which reads the robot's depth image, intrinsics and
  camera pose besides the pointer.

``explore_then_approach`` explores the same way and, with the target in view, walks to what LIME's pointer points
at: the pointer's pixel back-projected at the robot's own depth there (``SelectionContext.depth``, the median of a
small window) is the object's surface point; the candidate is the camera ``standoff_m`` (0.6 m) short of that point
on the floor, ``above_m`` (0.45 m) above it (never higher than the camera is now), looking at it; then the paper's
mean and the samples. Near enough already (within ``standoff_m + 0.2`` m on the floor), without a return at the
pointer, or when the pointed point is the floor (below ``floor_m``), it is the paper's mean.

``frontier_then_mean`` (and ``frontier_then_approach``) explore toward a frontier of a floor map the robot builds from
its own depth frames (:mod:`lime_sim.selection.frontier`): the frontier with the most unseen edge per metre of walk,
at least ``frontier_min_m`` from every place the camera has been, as a pose of its own (at the current height,
looking onward); ``frontier_steer_then_mean`` only orders LIME's samples by how near they end to that frontier.

Measured on the first 30 val navigation episodes (``--split val --split-offset 600 --seed 7``, v12, every episode run
to the step limit with ``--stop look``; own-stop SR / SR ever within / SPL with the v11-era stop rule, "ever within
12 steps" last): ``explore_then_mean`` 0.467 / 0.567 / 0.261, 0.600; ``frontier_then_mean`` 0.433 / 0.533 / 0.243,
0.567 (17 of 30 episodes ended by the budget, against 1: walking to frontiers costs); ``frontier_steer_then_mean``
0.500 / 0.600 / 0.292, 0.600; ``frontier_then_approach`` 0.333 / 0.433 / 0.240, 0.533 (25 budget stops); and
``explore_then_approach`` on the first 26 episodes (the run was stopped there) ever within 12 steps 0.423 against
0.538 for ``explore_then_mean`` on the same 26 (it walks after the pointer's false sightings: another object of the
named colour, mostly). None of them became the default.

``level_then_mean`` keeps no memory: with the target out of view it takes the paper's mean of the samples whose
gaze stays within ``level_deg`` (25°) of the horizon. A far object is found by looking ahead; without the rule,
repeated steps each tilting the camera a little down left the robot staring at the floor (on 30 val episodes the
camera looked a median 43° down from the fourth step on, and the samples then moved 0.4 m).

``look_then_mean`` is the same rule with a different memory for the "not in view" case: the sample whose
*heading* (the horizontal direction the camera looks) is farthest from every heading the robot has already
looked in (ties: the shorter move), i.e. look somewhere new before walking somewhere new — what a person does
when asked to find something in a room.

``sweep_then_mean`` looks around before it searches, as a person asked to find something in a room does: with the
target out of view it turns by 0.8 of the camera's horizontal field of view, always the same way (the side LIME's
samples turn to), walking toward where the samples lead as far as the turn's own motion cost allows, until every
heading has been looked in; then the paper's mean, and a second sweep once the first is done (``sweeps``).
``sweep_then_explore`` does one sweep, then ``explore_then_mean``'s search. ``sweep_then_frontier`` looks around
the same way (once; also where the pointer has only doubted for ``begin_after`` = 3 steps running), and where the
pointer is still sure the target is out of view it walks out of what it has seen: each step at
most ``frontier_step_m`` (1 m) toward the frontier of a floor map built from the robot's own depth frames
(:mod:`lime_sim.selection.frontier`; a doorway's floor seen through the door is such a frontier), looking where it
walks; with the target in view, the paper's mean. A policy without a pointer gets the paper's mean from them.
``sweep_then_frontier`` is the benchmark's strategy for ``lime`` (chosen on lime-bench-v2-val:
``docs/results/leave-the-room-v12.md``; ``sweep_then_mean`` before it, ``docs/results/look-around-v12.md``).

When the own stop offers its framing step (``SelectionContext.extras["arrival_framing"]``, computed from the
robot's own depth image and LIME's pointer, :mod:`lime_sim.selection.framing`), every strategy here tries it
first, then its own ranking.

In a team run with ``share_sightings`` (a team mission's walks), a robot that stopped itself publishes where its
pointer and depth put the target (``SelectionContext.extras["team_sighting"]``); while their own pointer does not see
the target, the other robots first walk there (1 m short of the point, looking at it), then search as before. That is
a team-mate's perception, not the target's pose.

With ``min_verified`` (off in navigation: ``docs/results/verifier-v12.md``), a sighting whose pointer carries the
category verifier's doubt (``pointer["verified"]`` below it, :mod:`lime_sim.policy.verifier`) counts as out of view
(within ``doubt_within_m`` of the robot's own depth at the pointer, when that is set); so does any sighting right
after the own stop's verifier held a stop back (``SelectionContext.extras["doubted_sighting"]``).

"In view" is the policy's own belief: LIME's target pointer (``SelectionContext.policy_info
["pointer"]["not_in_view"]`` below ``in_view_below``). A policy without a pointer is judged by its
samples' agreement instead: samples whose camera centres lie within ``agree_m`` of their mean (on
average) count as a policy that sees where to go. Nothing privileged is read: no target pose, mesh,
segmentation or map — only LIME's samples, what LIME said about its input image, and where the robot
has been.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from lime_sim.geometry.camera import pointed_depth, pointed_point
from lime_sim.geometry.se3 import (
    COST_ROTATION_RAD,
    COST_TRANSLATION_M,
    camera_pose,
    look_at,
    mean_pose,
    motion_cost,
)
from lime_sim.selection.framing import FRAMING_KEY, FRAMING_REASON
from lime_sim.selection.frontier import FloorMap
from lime_sim.selection.strategies import STRATEGIES, Choice, Mean, SelectionContext

#: how an approach step's chosen reason begins (what ``lime-sim stop-sweep`` recognises an approach by)
APPROACH_REASON = "approaching the pointed object"
#: ``SelectionContext.extras`` key of a team-mate's sighting (``{"point": [x, y, z], "robot": k}``: where the team-mate
#: that stopped itself saw the target, from its own pointer and depth; published by a team run with
#: ``share_sightings``)
TEAM_SIGHTING_KEY = "team_sighting"
TEAM_REASON = "to the team's sighting"
#: ``SelectionContext.extras`` key the own stop sets when its category verifier held a stop back (the pointer saw the
#: named object near, the verifier doubted it): the next selection searches on instead of walking to the look-alike
DOUBTED_KEY = "doubted_sighting"


@STRATEGIES.register("explore_then_mean")
@dataclass
class ExploreThenMean:
    """LIME's samples leading away from visited places until the target is in view, then their mean."""

    name: str = "explore_then_mean"
    #: it takes the own stop's framing step first when one is offered (:mod:`lime_sim.selection.framing`)
    takes_framing: ClassVar[bool] = True
    in_view_below: float = 0.5  # the pointer's not_in_view probability under which the target counts as in view
    agree_m: float = 0.35  # without a pointer: mean distance of the samples' camera centres to their mean
    s_t: float = 0.5
    s_theta: float = float(np.pi / 4)
    #: memory of the "not in view" case: "place" (camera centres visited), "heading" (directions looked in) or
    #: "level" (no memory: the samples whose gaze stays within ``level_deg`` of the horizon)
    away: str = "place"
    level_deg: float = 25.0
    #: the "in view" case: "mean" (the paper's mean of the samples) or "pointer" (walk to the pointed point, then the
    #: mean); ``standoff_m``: how far short of the pointed surface point (on the floor) the approach stops
    approach: str = "mean"
    standoff_m: float = 0.6
    #: the "in view" case's overshoot guard: a chosen pose that would bring the camera nearer than ``keep_m`` to the
    #: pointed surface point (the robot's own depth at LIME's pointer) is moved back along its walk to ``keep_m`` from
    #: it (its rotation kept); a camera already that near is left alone; None: no guard
    keep_m: float | None = None
    above_m: float = 0.45  # the approach's camera height above the pointed point (never above the current height)
    floor_m: float = 0.05  # a pointed point lower than this is the floor (z up, the floor at 0): no approach
    #: the search's last resort when no sample can be reached: turning on the spot by these angles (degrees, left +)
    turn_deg: tuple[float, ...] = (90.0, -90.0, 180.0)
    back_m: float = 0.5  # ... or stepping back this far, then turning
    team_standoff_m: float = 1.0  # how far short of a team-mate's sighting (on the floor) the walk to it ends
    #: when set, a sighting whose pointer carries the category verifier's probability (``pointer["verified"]``,
    #: :mod:`lime_sim.policy.verifier`) below this counts as "not in view" when the robot's own depth at the pointer is
    #: at most ``doubt_within_m`` (None: at any depth): the robot searches on instead of standing at a look-alike;
    #: None: the pointer alone decides
    min_verified: float | None = None
    doubt_within_m: float | None = None
    #: the search's walk stretched to the budget: with ``(budget, steps)`` of the episode set, the sample chosen to
    #: explore is tried first with its walk lengthened (its rotation kept) until its motion cost is the budget left per
    #: step left (the visited poses give both), at most ``stretch_max`` × its length; then as sampled. None: as sampled
    stretch: tuple[float, int] | None = None
    stretch_max: float = 2.0

    #: ``away="frontier"``: frontiers nearer than ``frontier_min_m`` are ignored (the floor the camera cannot see at
    #: the robot's feet), and the goal cell keeps ``frontier_margin_m`` from every obstacle seen
    frontier_min_m: float = 1.5
    frontier_goal: bool = True  # False: the frontier only orders LIME's samples (nearest it first), no pose of its own
    frontier_margin_m: float = 0.3
    floor_map: FloorMap | None = field(default=None, repr=False, compare=False)
    _mapped_at: int = field(default=-1, repr=False, compare=False)  # the step whose view the map took last

    def __post_init__(self) -> None:
        if self.away == "frontier" and self.floor_map is None:
            self.floor_map = FloorMap()
        if self.approach not in ("mean", "pointer"):
            raise ValueError(f"{self.name}: approach must be 'mean' or 'pointer', got {self.approach!r}")
        if not (np.isfinite(self.standoff_m) and self.standoff_m > 0):
            raise ValueError(f"{self.name}: standoff_m must be > 0, got {self.standoff_m}")
        if self.away not in ("place", "heading", "level", "frontier"):
            raise ValueError(f"{self.name}: away must be 'place', 'heading', 'level' or 'frontier', got {self.away!r}")
        if not (np.isfinite(self.level_deg) and 0 < self.level_deg <= 90):
            raise ValueError(f"{self.name}: level_deg must be in (0, 90], got {self.level_deg}")
        if not 0.0 <= self.in_view_below <= 1.0:
            raise ValueError(f"explore_then_mean: in_view_below must be in [0, 1], got {self.in_view_below}")
        if not (np.isfinite(self.agree_m) and self.agree_m >= 0):
            raise ValueError(f"explore_then_mean: agree_m must be ≥ 0, got {self.agree_m}")
        if self.keep_m is not None and not (np.isfinite(self.keep_m) and self.keep_m > 0):
            raise ValueError(f"{self.name}: keep_m must be > 0 or None, got {self.keep_m}")
        if self.stretch is not None:
            if len(self.stretch) != 2 or not (np.isfinite(self.stretch[0]) and self.stretch[0] > 0 and int(self.stretch[1]) >= 1):
                raise ValueError(f"{self.name}: stretch must be (budget > 0, steps ≥ 1) or None, got {self.stretch}")
            if not (np.isfinite(self.stretch_max) and self.stretch_max >= 1.0):
                raise ValueError(f"{self.name}: stretch_max must be ≥ 1, got {self.stretch_max}")

    def _integrate(self, ctx: SelectionContext) -> None:
        """Add the current view to the robot's floor map (once per step; the map exists only where a rule reads it)."""
        if self.floor_map is None or ctx.depth is None or ctx.intrinsics is None:
            return
        key = len(ctx.visited)
        if self._mapped_at == key:
            return
        self._mapped_at = key
        self.floor_map.integrate(ctx.depth, ctx.intrinsics.K, ctx.T_world_cam)

    def target_in_view(self, T_world_samples: np.ndarray, ctx: SelectionContext) -> tuple[bool, str]:
        """The policy's belief that the target is in view, and what it was read from (a sighting the own stop's
        verifier just doubted, :data:`DOUBTED_KEY`, is out of view)."""
        seen, why = self._belief(T_world_samples, ctx)
        doubt = ctx.extras.get(DOUBTED_KEY) if isinstance(ctx.extras, dict) else None
        if seen and isinstance(doubt, dict):
            return False, f"{why}; the own stop's verifier doubted it ({float(doubt.get('verified', 0.0)):.2f})"
        return seen, why

    def _belief(self, T_world_samples: np.ndarray, ctx: SelectionContext) -> tuple[bool, str]:
        ptr = ctx.policy_info.get("pointer") if isinstance(ctx.policy_info, dict) else None
        if isinstance(ptr, dict) and "not_in_view" in ptr:
            p = float(ptr["not_in_view"])
            ver = ptr.get("verified")
            if p < self.in_view_below and self.min_verified is not None and ver is not None and ver < self.min_verified:
                within = self.doubt_within_m
                near = within is None
                if within is not None and ctx.depth is not None and {"u", "v"} <= set(ptr):
                    near = pointed_depth(ctx.depth, float(ptr["u"]), float(ptr["v"])) <= within
                if near:
                    return False, f"pointer not-in-view {p:.2f}, but the verifier {float(ver):.2f}"
            return p < self.in_view_below, f"pointer not-in-view {p:.2f}"
        P = np.asarray(T_world_samples)[:, :3, 3]
        spread = float(np.linalg.norm(P - P.mean(axis=0), axis=1).mean())
        return spread <= self.agree_m, f"sample spread {spread:.2f} m"

    def rank(self, T_world_samples: np.ndarray, ctx: SelectionContext) -> list[Choice]:
        fr = ctx.extras.get(FRAMING_KEY) if isinstance(ctx.extras, dict) else None
        out = self._rank(T_world_samples, ctx)
        if isinstance(fr, dict) and "T_world_goal" in fr:  # the own stop asks for one framing step (its arrival)
            reason = fr.get("reason") or (f"{FRAMING_REASON}: {fr.get('stand_m', 0):.2f} m from it (seen "
                                          f"{fr.get('near3d_m', 0):.2f} m away, {fr.get('size_m', 0):.2f} m across)")
            goal = Choice(np.asarray(fr["T_world_goal"], dtype=np.float64), None, str(reason), 0.0)
            return [goal, *out]
        return out

    def _rank(self, T_world_samples: np.ndarray, ctx: SelectionContext) -> list[Choice]:
        self._integrate(ctx)
        seen, why = self.target_in_view(T_world_samples, ctx)
        team = self.team_poses(ctx, why) if not seen else []
        if seen:
            out = Mean(s_t=self.s_t, s_theta=self.s_theta).rank(T_world_samples, ctx)
            for c in out:
                c.reason = f"target in view ({why}): {c.reason}"
            goal = self.approach_pose(ctx) if self.approach == "pointer" else None
            if self.keep_m is not None:
                out = self._keep_off(out, ctx)
            return ([goal] if goal is not None else []) + out
        if self.away == "level":
            return team + self._level(np.asarray(T_world_samples), why)
        goal = self.frontier_pose(ctx, why) if self.away == "frontier" else None
        P = np.asarray(T_world_samples)[:, :3, 3]
        ahead = np.linalg.norm(P[:, :2] - np.asarray(ctx.T_world_cam)[:2, 3], axis=1)
        if self.away == "heading":
            Vh = [np.asarray(v) for v in ctx.visited] or [np.asarray(ctx.T_world_cam)]
            hv = np.array([_heading(v) for v in Vh])
            hs = np.array([_heading(T) for T in np.asarray(T_world_samples)])
            away = np.abs((hs[:, None] - hv[None, :] + np.pi) % (2 * np.pi) - np.pi).min(axis=1)
            order = sorted(range(len(P)), key=lambda i: (-round(float(away[i]), 6), float(ahead[i]), i))
            what = [f"{np.degrees(a):.0f}° from every heading looked in" for a in away]
        else:
            visited = [np.asarray(v)[:3, 3] for v in ctx.visited] or [np.asarray(ctx.T_world_cam)[:3, 3]]
            V = np.stack(visited)
            away = np.linalg.norm(P[:, None, :2] - V[None, :, :2], axis=-1).min(axis=1)
            order = sorted(range(len(P)), key=lambda i: (-round(float(away[i]), 6), -float(ahead[i]), i))
            what = [f"{a:.2f} m from visited places" for a in away]
        if goal is not None and not self.frontier_goal:  # LIME's samples, nearest the frontier first
            near = np.linalg.norm(P[:, :2] - goal.T_world_target[:2, 3], axis=1)
            order = sorted(range(len(P)), key=lambda i: (round(float(near[i]), 6), i))
            what = [f"{near[i]:.2f} m from {goal.reason.split(': ', 1)[1]}" for i in range(len(P))]
            goal = None
        out = [Choice(T_world_samples[i].copy(), i, f"exploring ({why}): {what[i]}"
                      + ("" if k == 0 else f" (fallback #{k})"), float(away[i])) for k, i in enumerate(order)]
        longer = self.stretched(out[0], ctx) if out and self.stretch is not None else None
        if longer is not None:
            out.insert(0, longer)
        out.append(Choice(mean_pose(T_world_samples), None, f"exploring ({why}): fallback mean of {len(P)} samples", 0.0))
        out += self._turns(ctx, why)
        return team + ([goal] if goal is not None else []) + out

    def stretched(self, c: Choice, ctx: SelectionContext) -> Choice | None:
        """``c`` with its walk (the camera's translation from where it stands) lengthened so that its motion cost is
        the budget left per step left (``stretch``), at most ``stretch_max`` × as long, its rotation kept; None when
        it already costs that much, walks less than 5 cm, or nothing is left."""
        assert self.stretch is not None
        budget, steps = self.stretch
        V = [np.asarray(v, dtype=np.float64) for v in ctx.visited] or [np.asarray(ctx.T_world_cam, dtype=np.float64)]
        spent = sum(motion_cost(a, b) for a, b in itertools.pairwise(V))
        left = steps - (len(V) - 1)
        if left < 1 or budget - spent <= 0:
            return None
        share = (budget - spent) / left
        T = np.asarray(ctx.T_world_cam, dtype=np.float64)
        walk = c.T_world_target[:3, 3] - T[:3, 3]
        d = float(np.linalg.norm(walk))
        cost = motion_cost(T, c.T_world_target)
        if d < 0.05 or cost >= share:
            return None
        k = min(self.stretch_max, share * COST_TRANSLATION_M / d)
        if k <= 1.0 + 1e-6:
            return None
        Tn = c.T_world_target.copy()
        Tn[:3, 3] = T[:3, 3] + k * walk
        return Choice(Tn, c.index, f"{c.reason}, its walk ×{k:.2f} ({d:.2f} → {k * d:.2f} m: {budget - spent:.0f} of "
                                   f"the budget left for {left} steps)", c.score)

    def team_poses(self, ctx: SelectionContext, why: str) -> list[Choice]:
        """With a team-mate's sighting published (:data:`TEAM_SIGHTING_KEY`) and the target out of view: the camera
        ``team_standoff_m`` from that point on the floor, at the current height, looking at it — from the robot's side
        first, then from directions ever farther round it (±30°, ±60°, ±90°, ±135°, 180°), for the feasibility filter
        to choose a reachable one; when nearer already, a turn on the spot to look at it if the camera looks more
        than 30° away from it; else none (the robot's own pointer and stop decide from there)."""
        ts = ctx.extras.get(TEAM_SIGHTING_KEY) if isinstance(ctx.extras, dict) else None
        if not (isinstance(ts, dict) and ts.get("point") is not None):
            return []
        p = np.asarray(ts["point"], dtype=np.float64)
        T = np.asarray(ctx.T_world_cam, dtype=np.float64)
        h = T[:2, 3] - p[:2]
        dist = float(np.linalg.norm(h))
        who = f"robot {ts.get('robot', '?')}'s stop at {np.round(p, 2).tolist()}"
        if dist > self.team_standoff_m + 0.2:
            a0 = float(np.arctan2(h[1], h[0]))
            out = []
            for d in (0, 30, -30, 60, -60, 90, -90, 135, -135, 180):
                a = a0 + np.radians(d)
                eye = np.array([p[0] + self.team_standoff_m * np.cos(a), p[1] + self.team_standoff_m * np.sin(a), T[2, 3]])
                out.append(Choice(look_at(eye, p), None, f"{TEAM_REASON} ({why}; {who}, {dist:.2f} m away on the floor)"
                                  + ("" if d == 0 else f", from {d:+d}° round it"), dist))
            return out
        off = abs((float(np.arctan2(-h[1], -h[0])) - _heading(T) + np.pi) % (2 * np.pi) - np.pi)
        if dist < 0.2 or off < np.radians(30.0):
            return []
        return [Choice(look_at(T[:3, 3], p), None, f"{TEAM_REASON} ({why}; {who}): turning to it, {dist:.2f} m away", dist)]

    def _turns(self, ctx: SelectionContext, why: str) -> list[Choice]:
        """The last resort of a search: turn on the spot, left, right or round (``turn_deg``), the gaze level, or step
        back ``back_m`` and turn; tried only when none of LIME's samples (nor their mean) can be reached or planned,
        where the robot would otherwise take the nearest reachable pose — facing a wall, that is no move at all."""
        T = np.asarray(ctx.T_world_cam, dtype=np.float64)
        yaw = _heading(T)
        back = T[:3, 3] - self.back_m * np.array([np.cos(yaw), np.sin(yaw), 0.0])  # a step back first, then turn
        return [Choice(camera_pose(eye, yaw + np.radians(d), 0.0), None,
                       f"exploring ({why}): no sample reachable, {'turning on the spot' if k == 0 else f'stepping back {self.back_m:.1f} m and turning'} by {d:+.0f}°", 0.0)
                for k, eye in enumerate((T[:3, 3], back)) for d in self.turn_deg]

    def frontier_pose(self, ctx: SelectionContext, why: str, lead_yaw: float | None = None, lead: float = 0.0) -> Choice | None:
        """The camera at the frontier of the robot's floor map with the most cells per metre of walk (cells / (1 + d),
        d the distance to its nearest cell at least ``frontier_min_m`` from every place the camera has been and clear of seen obstacles by
        ``frontier_margin_m`` where such a cell exists; the goal is that cell), at the current height, looking onward
        (the direction from the robot to it), its gaze tilted as now but within 20° below the horizon; None
        without a map or a frontier. With ``lead`` > 0 a frontier's utility is also weighed by how near its direction
        lies to ``lead_yaw`` (where LIME's samples look): × exp(lead · (cos Δ − 1))."""
        fm = self.floor_map
        if fm is None or fm.origin is None:
            return None
        T = np.asarray(ctx.T_world_cam, dtype=np.float64)
        c = T[:2, 3]
        best: tuple[float, np.ndarray, int, float] | None = None
        V = np.array([np.asarray(v)[:2, 3] for v in ctx.visited] + [c])  # where the camera has been
        clear_grid = fm.clear(self.frontier_margin_m)
        for cells in fm.frontiers():
            xy = fm.centre(cells[:, 0], cells[:, 1])
            dist = np.linalg.norm(xy - c, axis=1)
            # the floor the camera could not see at the robot's feet, here or where it has stood, is not a frontier
            far = np.linalg.norm(xy[:, None, :] - V[None, :, :], axis=-1).min(axis=1) >= self.frontier_min_m
            if not far.any():
                continue
            clear = clear_grid[cells[:, 0], cells[:, 1]] & far
            pick = clear if clear.any() else far
            k = int(np.flatnonzero(pick)[np.argmin(dist[pick])])
            utility = len(cells) / (1.0 + float(dist[k]))  # much unseen floor edge, not far
            if lead > 0.0 and lead_yaw is not None and dist[k] > 1e-9:
                off = float(np.arctan2(xy[k, 1] - c[1], xy[k, 0] - c[0])) - lead_yaw
                utility *= float(np.exp(lead * (np.cos(off) - 1.0)))
            if best is None or utility > best[0]:
                best = (utility, xy[k], len(cells), float(dist[k]))
        if best is None:
            return None
        _, xy, size, dist = best
        yaw = float(np.arctan2(xy[1] - c[1], xy[0] - c[0]))
        pitch = float(np.clip(_pitch(T), -np.radians(20.0), 0.0))
        return Choice(camera_pose([xy[0], xy[1], T[2, 3]], yaw, pitch), None, f"exploring ({why}): a frontier of the "
                      f"robot's floor map ({size} cells), {dist:.2f} m away", dist)


    def _pointed(self, ctx: SelectionContext) -> np.ndarray | None:
        """The world point LIME's pointer shows at the robot's own depth; None without a pointer, without the robot's
        depth, without a return at the pointer, or on the floor (a pointer slid off the object onto the floor in front
        of the robot)."""
        ptr = ctx.policy_info.get("pointer") if isinstance(ctx.policy_info, dict) else None
        if not (isinstance(ptr, dict) and {"u", "v"} <= set(ptr)) or ctx.depth is None or ctx.intrinsics is None:
            return None
        p = pointed_point(ctx.depth, ctx.intrinsics.K, np.asarray(ctx.T_world_cam, dtype=np.float64), float(ptr["u"]),
                          float(ptr["v"]))
        return None if p is None or p[2] < self.floor_m else p

    def approach_pose(self, ctx: SelectionContext) -> Choice | None:
        """The camera ``standoff_m`` short of the pointed surface point on the floor, at the current height, looking
        at it; None without a pointer, without the robot's depth, without a return at the pointer, or when the robot
        is near enough already."""
        p = self._pointed(ctx)
        if p is None:
            return None
        T = np.asarray(ctx.T_world_cam, dtype=np.float64)
        h = p[:2] - T[:2, 3]
        dist = float(np.linalg.norm(h))
        if dist <= self.standoff_m + 0.2:
            return None
        eye = np.array([*(p[:2] - h / dist * self.standoff_m), min(T[2, 3], p[2] + self.above_m)])
        return Choice(look_at(eye, p), None, f"{APPROACH_REASON} ({dist:.2f} m away on the floor, point "
                      f"{np.round(p, 2).tolist()}): {self.standoff_m:.2f} m short of it", dist)

    def _keep_off(self, out: list[Choice], ctx: SelectionContext) -> list[Choice]:
        """``out`` with every pose that would end nearer than ``keep_m`` to the pointed surface point moved back along
        the straight walk from the camera to it, to ``keep_m`` from the point; unchanged without a pointer, the robot's
        depth, a return at the pointer (or one on the floor), or when the camera is that near already."""
        p = self._pointed(ctx)
        keep = float(self.keep_m or 0.0)
        c0 = np.asarray(ctx.T_world_cam, dtype=np.float64)[:3, 3]
        if p is None or np.linalg.norm(c0 - p) <= keep:
            return out
        kept = []
        for c in out:
            G = np.asarray(c.T_world_target, dtype=np.float64)
            if np.linalg.norm(G[:3, 3] - p) >= keep:
                kept.append(c)
                continue
            # the largest s in [0, 1] with |c0 + s (g - c0) - p| = keep (|c0 - p| > keep, |g - p| < keep: one root)
            d, w = G[:3, 3] - c0, c0 - p
            a, b, cc = float(d @ d), 2.0 * float(d @ w), float(w @ w) - keep**2
            t = (-b - np.sqrt(max(b * b - 4 * a * cc, 0.0))) / (2 * a) if a > 1e-12 else 0.0
            G = G.copy()
            G[:3, 3] = c0 + float(np.clip(t, 0.0, 1.0)) * d
            kept.append(Choice(G, None, f"{c.reason} (held {keep:.2f} m off the pointed point)", c.score))
        return kept

    def _level(self, T_world_samples: np.ndarray, why: str) -> list[Choice]:
        """Target out of view: the mean of the samples whose gaze stays within ``level_deg`` of the horizon (a
        far object is found by looking ahead, not at the floor; repeated steps otherwise let the gaze sink), then
        those samples nearest it; none level: the samples, most level first."""
        tilt = np.degrees(np.abs([_pitch(T) for T in T_world_samples]))
        level = [i for i in range(len(tilt)) if tilt[i] <= self.level_deg]
        if not level:
            order = sorted(range(len(tilt)), key=lambda i: (round(float(tilt[i]), 6), i))
            return [Choice(T_world_samples[i].copy(), i, f"exploring ({why}): no sample within {self.level_deg:.0f}° of "
                           f"level; gaze {tilt[i]:.0f}° off" + ("" if k == 0 else f" (fallback #{k})"), -float(tilt[i]))
                    for k, i in enumerate(order)]
        out = Mean(s_t=self.s_t, s_theta=self.s_theta).rank(T_world_samples[level], SelectionContext(np.eye(4)))
        for c in out:
            c.index = None if c.index is None else level[c.index]
            c.reason = f"exploring ({why}): {len(level)} of {len(tilt)} samples within {self.level_deg:.0f}° of level: {c.reason}"
        rest = sorted((i for i in range(len(tilt)) if i not in level), key=lambda i: (round(float(tilt[i]), 6), i))
        out += [Choice(T_world_samples[i].copy(), i, f"exploring ({why}): gaze {tilt[i]:.0f}° off level (fallback)",
                       -float(tilt[i])) for i in rest]
        return out


def _pitch(T_world_cam: np.ndarray) -> float:
    """Elevation of the camera's optical axis above the floor plane (z up; negative: looking down)."""
    return float(np.arcsin(np.clip(np.asarray(T_world_cam)[2, 2], -1.0, 1.0)))


def _step_toward(T_world_cam: np.ndarray, goal_xy: np.ndarray, max_m: float) -> tuple[np.ndarray, float, float]:
    """The camera centre moved on the floor toward ``goal_xy`` by at most ``max_m`` (its height kept), the metres it
    moved, and the goal's distance on the floor."""
    T = np.asarray(T_world_cam, dtype=np.float64)
    h = np.asarray(goal_xy, dtype=np.float64) - T[:2, 3]
    dist = float(np.linalg.norm(h))
    go = min(max_m, dist)
    eye = T[:3, 3].copy()
    if go > 1e-9:
        eye[:2] += h / dist * go
    return eye, go, dist


def _heading(T_world_cam: np.ndarray) -> float:
    """World yaw of the camera's optical axis projected on the floor (z up)."""
    f = np.asarray(T_world_cam)[:3, 2]
    return float(np.arctan2(f[1], f[0]))


@STRATEGIES.register("look_then_mean")
@dataclass
class LookThenMean(ExploreThenMean):
    """LIME's samples looking in directions not looked in yet until the target is in view, then their mean."""

    name: str = "look_then_mean"
    away: str = "heading"


@STRATEGIES.register("level_then_mean")
@dataclass
class LevelThenMean(ExploreThenMean):
    """The mean of LIME's level-gazing samples until the target is in view, then the mean of all."""

    name: str = "level_then_mean"
    away: str = "level"


@STRATEGIES.register("frontier_then_mean")
@dataclass
class FrontierThenMean(ExploreThenMean):
    """To the nearest frontier of the robot's own floor map until the target is in view, then LIME's mean."""

    name: str = "frontier_then_mean"
    away: str = "frontier"


@STRATEGIES.register("frontier_steer_then_mean")
@dataclass
class FrontierSteerThenMean(ExploreThenMean):
    """LIME's samples nearest the frontier of the robot's own floor map until the target is in view, then their mean."""

    name: str = "frontier_steer_then_mean"
    away: str = "frontier"
    frontier_goal: bool = False


@STRATEGIES.register("frontier_then_approach")
@dataclass
class FrontierThenApproach(ExploreThenMean):
    """To the nearest frontier of the robot's own floor map until the target is in view, then to the pointed object."""

    name: str = "frontier_then_approach"
    away: str = "frontier"
    approach: str = "pointer"


@STRATEGIES.register("explore_then_approach")
@dataclass
class ExploreThenApproach(ExploreThenMean):
    """LIME's samples leading away from visited places until the target is in view, then to what its pointer points at."""

    name: str = "explore_then_approach"
    approach: str = "pointer"




#: how a look-around turn's chosen reason begins
SWEEP_REASON = "looking around"


@STRATEGIES.register("sweep_then_mean")
@dataclass
class SweepThenMean(ExploreThenMean):
    """Look around before searching: with the target out of view, turn by most of the camera's field of view, always
    the same way, until every heading has been looked in; then take the paper's mean (``after="mean"``) or search as
    ``explore_then_mean`` (``after="explore"``, the strategy ``sweep_then_explore``); with the target in view, the
    paper's mean.

    The turn's direction is the side LIME's samples turn to at the sweep's first step (their mean heading against the
    camera's; left when they keep it within 5°), kept for the whole sweep. Each turn also walks toward where LIME's
    samples lead (their mean position on the floor, the height kept), as far as the turn's own motion cost allows
    (a turn of 70° costs what 0.7 m of walking costs, the budget's rule), or at most ``sweep_walk_m``; 0: on the spot.
    The sweep ends when the next turn would look within half a turn of a heading it already looked in; it pauses while
    the target is in view. ``sweeps``: how many sweeps an episode may begin (one after the other). The gaze stays as it
    is, within ``sweep_pitch_deg`` of the horizon. A policy without a target pointer (``random``, the oracles) gets the
    paper's mean: the look-around acts on the policy's own belief that the target is out of view.

    Reads LIME's samples and pointer, the camera intrinsics (the turn's size) and the camera's own pose; nothing of
    the target.
    """

    name: str = "sweep_then_mean"
    in_view_below: float = 0.5
    #: the turn per step; None: ``sweep_fov_frac`` of the camera's horizontal field of view (75° without intrinsics)
    sweep_deg: float | None = None
    sweep_fov_frac: float = 0.8
    #: the most a turn walks toward LIME's samples; None: what the turn's motion cost allows
    sweep_walk_m: float | None = None
    sweeps: int = 2
    sweep_pitch_deg: tuple[float, float] = (-20.0, 0.0)
    #: what the search does once the look-around is done: "mean" (the paper's), "explore" (``explore_then_mean``'s) or
    #: "frontier" (a walk of at most ``frontier_step_m`` toward the frontier of the robot's own floor map, the
    #: strategy ``sweep_then_frontier``)
    after: str = "mean"
    #: ``after="frontier"``: the longest walk of one step toward the frontier (metres)
    frontier_step_m: float = 1.0
    #: ``after="frontier"``: how much the frontier's direction should agree with where LIME's samples look (0: not
    #: at all; k: its utility × exp(k · (cos Δ − 1)), Δ the angle between the two)
    frontier_lead: float = 0.0
    #: where a sweep's turns walk: "samples" (the mean of LIME's samples) or "frontier" (the frontier of the robot's
    #: floor map, where it has one; else the samples)
    sweep_toward: str = "samples"
    #: no sweep begins or goes on once the pointer has seen the target this surely in the episode (its not-in-view
    #: probability below this): a target lost from view while approaching it is not searched for by turning away;
    #: None: sweeps whenever the target is out of view
    seen_below: float | None = 0.2
    #: a sweep begins only where the pointer is this sure that the target is out of view (its not-in-view probability
    #: at least this; once begun, it goes on while the target is out of view): where the pointer only doubts, LIME's
    #: samples know better than a turn away (lime-bench-v2-val)
    begin_above: float = 0.99
    #: a sweep also begins after this many steps running in which the pointer did not see the target (not-in-view at
    #: least ``in_view_below``), however sure it was; None: only ``begin_above`` begins one
    begin_after: int | None = None
    _out_steps: int = field(default=0, repr=False, compare=False)
    _seen: bool = field(default=False, repr=False, compare=False)
    #: the sweeps begun: each {"sign": ±1, "heads": headings looked in (rad), "done": bool}
    _sweeps: list = field(default_factory=list, repr=False, compare=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.after not in ("explore", "mean", "frontier"):
            raise ValueError(f"{self.name}: after must be 'explore', 'mean' or 'frontier', got {self.after!r}")
        if self.sweep_toward not in ("samples", "frontier"):
            raise ValueError(f"{self.name}: sweep_toward must be 'samples' or 'frontier', got {self.sweep_toward!r}")
        if not (np.isfinite(self.frontier_lead) and self.frontier_lead >= 0):
            raise ValueError(f"{self.name}: frontier_lead must be ≥ 0, got {self.frontier_lead}")
        if not (np.isfinite(self.frontier_step_m) and self.frontier_step_m > 0):
            raise ValueError(f"{self.name}: frontier_step_m must be > 0, got {self.frontier_step_m}")
        if (self.after == "frontier" or self.sweep_toward == "frontier") and self.floor_map is None:
            self.floor_map = FloorMap()
        if self.sweep_deg is not None and not (np.isfinite(self.sweep_deg) and 10.0 <= self.sweep_deg <= 180.0):
            raise ValueError(f"{self.name}: sweep_deg must be in [10, 180] degrees, got {self.sweep_deg}")
        if not (0.0 < self.sweep_fov_frac <= 1.5):
            raise ValueError(f"{self.name}: sweep_fov_frac must be in (0, 1.5], got {self.sweep_fov_frac}")
        if self.sweep_walk_m is not None and not (np.isfinite(self.sweep_walk_m) and self.sweep_walk_m >= 0):
            raise ValueError(f"{self.name}: sweep_walk_m must be ≥ 0, got {self.sweep_walk_m}")
        if self.sweeps < 0:
            raise ValueError(f"{self.name}: sweeps must be ≥ 0, got {self.sweeps}")
        if not 0.0 <= self.begin_above <= 1.0:
            raise ValueError(f"{self.name}: begin_above must be in [0, 1], got {self.begin_above}")
        if self.begin_after is not None and self.begin_after < 1:
            raise ValueError(f"{self.name}: begin_after must be ≥ 1 or None, got {self.begin_after}")
        if self.seen_below is not None and not 0.0 <= self.seen_below <= 1.0:
            raise ValueError(f"{self.name}: seen_below must be in [0, 1] or None, got {self.seen_below}")
        lo, hi = self.sweep_pitch_deg
        if not -90.0 <= lo <= hi <= 90.0:
            raise ValueError(f"{self.name}: sweep_pitch_deg must be (low, high) within ±90°, got {self.sweep_pitch_deg}")

    def turn_step(self, ctx: SelectionContext) -> float:
        """The turn per sweep step (radians)."""
        if self.sweep_deg is not None:
            return float(np.radians(self.sweep_deg))
        if getattr(ctx.intrinsics, "fx", None) is None:
            return float(np.radians(75.0))
        hfov = 2.0 * np.arctan2(ctx.intrinsics.width / 2.0, ctx.intrinsics.fx)
        return float(self.sweep_fov_frac * hfov)

    def sweep_pose(self, T_world_samples: np.ndarray, ctx: SelectionContext, absent: float, why: str) -> Choice | None:
        """The next turn of the look-around (``absent``: the pointer's not-in-view probability now), or None where it
        is done (or no sweep is left)."""
        T = np.asarray(ctx.T_world_cam, dtype=np.float64)
        M = mean_pose(np.asarray(T_world_samples))
        sw = self._sweeps[-1] if self._sweeps and not self._sweeps[-1]["done"] else None
        if sw is None:
            long_out = self.begin_after is not None and self._out_steps >= self.begin_after
            if len(self._sweeps) >= self.sweeps or (absent < self.begin_above and not long_out):
                return None
            d = (_heading(M) - _heading(T) + np.pi) % (2 * np.pi) - np.pi
            sw = {"sign": -1.0 if d < -np.radians(5.0) else 1.0, "heads": [], "done": False}
            self._sweeps.append(sw)
        sw["heads"].append(_heading(T))
        step = self.turn_step(ctx)
        nxt = _heading(T) + sw["sign"] * step
        gap = np.abs((np.array(sw["heads"]) - nxt + np.pi) % (2 * np.pi) - np.pi).min()
        if gap < step / 2.0:
            sw["done"] = True
            return None
        walk = step / COST_ROTATION_RAD * COST_TRANSLATION_M if self.sweep_walk_m is None else self.sweep_walk_m
        toward, goal = "the samples", M[:2, 3]
        if self.sweep_toward == "frontier":
            fr = self.frontier_pose(ctx, why)
            if fr is not None:
                toward, goal = "the frontier", fr.T_world_target[:2, 3]
        eye, go, _ = _step_toward(T, goal, walk)
        pitch = self._sweep_pitch(T)
        where = "on the spot" if go <= 1e-9 else f"walking {go:.2f} m toward {toward}"
        return Choice(camera_pose(eye, nxt, pitch), None,
                      f"{SWEEP_REASON} ({why}): turning {'left' if sw['sign'] > 0 else 'right'} by "
                      f"{np.degrees(step):.0f}°, {where}, view {len(sw['heads']) + 1} of the sweep", 0.0)

    def _rank(self, T_world_samples: np.ndarray, ctx: SelectionContext) -> list[Choice]:
        ptr = ctx.policy_info.get("pointer") if isinstance(ctx.policy_info, dict) else None
        if not (isinstance(ptr, dict) and "not_in_view" in ptr):  # no belief about the target: the paper's mean
            return Mean(s_t=self.s_t, s_theta=self.s_theta).rank(T_world_samples, ctx)
        absent = float(ptr["not_in_view"])
        self._integrate(ctx)
        seen, why = self.target_in_view(T_world_samples, ctx)
        self._out_steps = 0 if seen else self._out_steps + 1
        if self.seen_below is not None and absent < self.seen_below:
            self._seen = True
        if seen:
            return super()._rank(T_world_samples, ctx)
        turn = None if self._seen else self.sweep_pose(T_world_samples, ctx, absent, why)
        if self.after in ("mean", "frontier") and turn is None:
            out = Mean(s_t=self.s_t, s_theta=self.s_theta).rank(T_world_samples, ctx)
            for c in out:
                c.reason = f"looked around ({why}): {c.reason}"
            # out of the room only after a look-around, and only where the pointer is as sure as a sweep needs
            swept = bool(self._sweeps) and self._sweeps[-1]["done"]
            walk = (self.frontier_walk(T_world_samples, ctx, why)
                    if self.after == "frontier" and swept and absent >= self.begin_above and not self._seen else None)
            return self.team_poses(ctx, why) + ([walk] if walk is not None else []) + out + self._turns(ctx, why)
        rest = super()._rank(T_world_samples, ctx)
        return ([turn] if turn is not None else []) + rest

    def _sweep_pitch(self, T: np.ndarray) -> float:
        """The gaze as it is, kept within ``sweep_pitch_deg`` of the horizon."""
        lo, hi = np.radians(self.sweep_pitch_deg)
        return float(np.clip(_pitch(T), lo, hi))

    def frontier_walk(self, T_world_samples: np.ndarray, ctx: SelectionContext, why: str) -> Choice | None:
        """A step of at most ``frontier_step_m`` toward the frontier of the robot's floor map
        (:meth:`frontier_pose`), looking toward it, the gaze as the sweep keeps it; None without a frontier."""
        lead_yaw = _heading(mean_pose(np.asarray(T_world_samples))) if self.frontier_lead > 0 else None
        fr = self.frontier_pose(ctx, why, lead_yaw, self.frontier_lead)
        if fr is None:
            return None
        T = np.asarray(ctx.T_world_cam, dtype=np.float64)
        goal = fr.T_world_target[:2, 3]
        eye, go, dist = _step_toward(T, goal, self.frontier_step_m)
        yaw = float(np.arctan2(goal[1] - T[1, 3], goal[0] - T[0, 3])) if dist > 1e-9 else _heading(T)
        return Choice(camera_pose(eye, yaw, self._sweep_pitch(T)), None, f"{fr.reason}: walking {go:.2f} m toward it", dist)


@STRATEGIES.register("sweep_then_explore")
@dataclass
class SweepThenExplore(SweepThenMean):
    """One look-around, then ``explore_then_mean``'s search (samples leading away from visited places)."""

    name: str = "sweep_then_explore"
    sweeps: int = 1
    after: str = "explore"


@STRATEGIES.register("sweep_then_frontier")
@dataclass
class SweepThenFrontier(SweepThenMean):
    """Look around, then walk toward the frontier of the robot's own floor map (out of the room, through what it saw
    of the doorways) until the target is in view; then the paper's mean."""

    name: str = "sweep_then_frontier"
    after: str = "frontier"
    sweeps: int = 1  # one look-around, then the walks out (two left no budget for them: lime-bench-v2-val)
    begin_after: int | None = 3  # a pointer that only doubts for three steps running looks around too (val)


__all__ = ["APPROACH_REASON", "SWEEP_REASON", "TEAM_REASON", "TEAM_SIGHTING_KEY", "ExploreThenApproach", "ExploreThenMean",
           "FrontierThenApproach", "FrontierThenMean", "LevelThenMean", "LookThenMean", "SweepThenExplore", "SweepThenFrontier",
           "SweepThenMean"]
