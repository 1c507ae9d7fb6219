"""The robot's own stop in navigation: it decides from its own view and its policy's outputs that it has arrived.

Object-navigation benchmarks count a success only when the agent itself stops within the success distance. Here
the stop rule ``nav_own`` (registered in :data:`~lime_sim.tasks.components.STOP_RULES`) looks, after every
step, at the view the step ended in, as the robot would before its next step: it renders the robot's own camera,
asks the episode's policy about that view with the next step's phrasing (with its own generator, so the
trajectory up to a stop is the one the episode would have taken without the rule), and stops when

* the policy says it has arrived (``Proposal.stop``: only the privileged oracle sets it, from its goal), or
* :class:`ArrivalRule` holds on the proposal and the robot's own depth image: the policy's target pointer
  (``Proposal.info["pointer"]``: ``not_in_view`` and where the target is, ``(u, v)`` in [−1, 1] over the
  image, x right, y down) says the named object is in view, and the median depth of a small window at the
  pointed pixel, the robot's own estimate of how far the object is, is below ``max_depth_m``.

**Arrival framing** (``nav_own``; ``nav_own_unframed`` stops where the rule holds): the first time the rule
holds, the robot may still stand where the object is not seen as it should be (too far for a small object).
:func:`~lime_sim.selection.framing.framing_pose` reads the object's region from the robot's own depth image around
the pointed pixel and, when the object is seen whole but farther than its size asks, publishes one framing step
(``EpisodeContext.obs_extras[FRAMING_KEY]``) that a strategy which takes it (``takes_framing``: ``explore_then_mean``
and its kin) tries first; after that step the robot stops when the pointer still sees the object (or the rule
holds). Framing is offered once per episode, never on the last step or with less than ``framing_budget`` left.
On the val navigation episodes it changed 5 of 180 episodes from failure to success and none the other way
(``docs/results/navigation-v12-framing.md``).

**The centring turn** (``nav_own``): when the rule fails only by its border test (the pointer sees the object near,
at the image's edge), the robot turns its camera on the spot to look at the pointed point of its own depth, once per
episode, and the rule looks again from there (:meth:`OwnStop.centre`). On 180 val episodes it turned 5 failures into
successes and none the other way (``docs/results/close-up-overrule-v12.md``).

**The category verifier** (an option, off in navigation: ``docs/results/verifier-v12.md``): with ``min_verified`` set,
the rule also needs the verdict a policy with the verifier gives at its pointer (``pointer["verified"]``,
:mod:`lime_sim.policy.verifier`: is an object of the named category at the pointed pixel?); a stop it holds back tells
the next selection to search on (``doubt_search``; ``SelectionContext.extras["doubted_sighting"]``).

What it reads: the rendered RGB and depth of the robot's own camera (the policy gets the observation the loop
would give it, whatever that policy reads), the proposal (samples, pointer, stop flag) and the intent text.
Never a target box, pose or segmentation, and never the judge: the judge only scores the frame the robot
stopped in. A policy without a pointer and without a stop flag (``random``, ``explorer``) therefore never stops
itself; its episodes end at the step limit or the budget.

The thresholds (:data:`OWN_STOP`, with their val numbers) were chosen on val navigation episodes only
(``--split val --split-offset 600 --seed 7``), never on the test episodes. Because the rule draws from its own
generator, an own-stop episode is exactly the prefix, up to the first step the rule fires, of the same episode run
without it: one val run to the step limit, with the rule's signals logged per step, scores every threshold (of the
rule without framing: a framing step is a new step, which the replay cannot take).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lime_sim.geometry.camera import pointed_depth
from lime_sim.selection.explore import APPROACH_REASON, DOUBTED_KEY
from lime_sim.selection.framing import FRAMING_KEY, FRAMING_REASON, Framing, framing_pose
from lime_sim.tasks.components import INTENTS, STOP_RULES, EpisodeContext, build, common_stop
from lime_sim.tasks.records import StepRecord

#: how a centring turn's chosen reason begins (:meth:`OwnStop.centre`)
CENTRING_REASON = "turning to the pointed object"

#: stop reasons that are the robot's own decision (the rule's, or the policy's ``Proposal.stop`` on a step)
OWN_STOP_REASONS = ("own_stop", "policy_stop")


@dataclass(frozen=True)
class ArrivalRule:
    """"Arrived" from a proposal and the robot's own depth image (no ground truth).

    ``max_not_in_view``: the pointer's not-in-view probability must be below this; ``max_depth_m``: the median
    depth of the window at the pointed pixel must be at most this; ``window``: the window's half-size as a
    fraction of the image width (at least one pixel); ``edge``: the pointer must lie within ``|u|, |v| ≤ edge``
    (an object at the image border is cut off, and a pointer sliding to the bottom border reads the floor in front
    of the robot); ``max_move_m``: when set, the median translation of the proposed samples must also be at most
    this (the policy wants to go no further). A depth pixel without a return (0, non-finite) does not count; a
    window without any return counts as far.
    """

    max_not_in_view: float = 0.5
    max_depth_m: float = 1.1
    window: float = 0.03
    edge: float = 0.8
    max_move_m: float | None = None
    #: when set, the category verifier's probability that the pointed thing is an object of the named category (the
    #: pointer's ``verified``, :mod:`lime_sim.policy.verifier`) must be at least this; a look without it (a policy
    #: without the verifier, an intent naming no category it knows, no depth at the pointer) is not held back
    min_verified: float | None = None

    def __post_init__(self) -> None:
        if not 0.0 <= self.max_not_in_view <= 1.0:
            raise ValueError(f"ArrivalRule.max_not_in_view must be in [0, 1], got {self.max_not_in_view}")
        if not (np.isfinite(self.max_depth_m) and self.max_depth_m > 0):
            raise ValueError(f"ArrivalRule.max_depth_m must be > 0, got {self.max_depth_m}")
        if not 0.0 <= self.window <= 0.5:
            raise ValueError(f"ArrivalRule.window must be in [0, 0.5], got {self.window}")
        if not 0.0 < self.edge <= 1.0:
            raise ValueError(f"ArrivalRule.edge must be in (0, 1], got {self.edge}")
        if self.max_move_m is not None and not self.max_move_m >= 0:
            raise ValueError(f"ArrivalRule.max_move_m must be ≥ 0, got {self.max_move_m}")
        if self.min_verified is not None and not 0.0 <= self.min_verified <= 1.0:
            raise ValueError(f"ArrivalRule.min_verified must be in [0, 1], got {self.min_verified}")

    def signals(self, depth: np.ndarray, proposal: Any) -> dict:
        """What the rule reads: the pointer, the pointed depth (m; inf without a return) and the samples' median
        translation (m). Empty pointer fields when the proposal has no pointer."""
        T = np.asarray(proposal.T_cam_target, dtype=np.float64)
        out: dict[str, Any] = {"move_m": float(np.median(np.linalg.norm(T[:, :3, 3], axis=1)))}
        info = getattr(proposal, "info", None) or {}
        ptr = info.get("pointer") if isinstance(info, dict) else None
        if not (isinstance(ptr, dict) and {"not_in_view", "u", "v"} <= set(ptr)):
            return out
        p, u, v = (float(ptr[k]) for k in ("not_in_view", "u", "v"))
        out.update(not_in_view=p, u=u, v=v, depth_m=pointed_depth(depth, u, v, self.window))
        if ptr.get("verified") is not None:  # the policy's category verifier at the pointed pixel
            out["verified"] = float(ptr["verified"])
        return out

    def arrived(self, sig: dict) -> bool:
        """Whether ``signals`` say the robot has arrived."""
        if "not_in_view" not in sig or not np.isfinite(sig["not_in_view"]):
            return False
        depth = sig.get("depth_m")  # None in a record: no depth return in the window (far)
        if sig["not_in_view"] >= self.max_not_in_view or depth is None or not depth <= self.max_depth_m:
            return False
        if not (abs(sig["u"]) <= self.edge and abs(sig["v"]) <= self.edge):
            return False
        if not self.verified(sig):
            return False
        return self.max_move_m is None or sig["move_m"] <= self.max_move_m

    def verified(self, sig: dict) -> bool:
        """Whether the category verifier lets the look stand (``min_verified``; True without a verdict)."""
        p = sig.get("verified")
        return self.min_verified is None or p is None or not np.isfinite(p) or p >= self.min_verified

    def only_border(self, sig: dict) -> bool:
        """Whether ``signals`` fail the rule only by the border test: the pointer sees the object near, at the image's
        edge (beyond ``edge``), and nothing else is missing."""
        if "u" not in sig or (abs(sig["u"]) <= self.edge and abs(sig["v"]) <= self.edge):
            return False
        return self.arrived({**sig, "u": 0.0, "v": 0.0})

    def decide(self, depth: np.ndarray, proposal: Any) -> tuple[bool, dict]:
        """(arrived, signals) for a proposal and the depth image of the view it was made for."""
        sig = self.signals(depth, proposal)
        return self.arrived(sig), sig


#: the rule navigation runs with, chosen for the shipped checkpoint (v12, ``explore_then_mean``) on 90 val navigation
#: episodes (``--split val --split-offset 600 --seed 7``; never the test episodes) by ``lime-sim stop-sweep`` over one
#: look-only run (``--stop look``). Own-stop SR / SR ever within / SPL there: this rule 0.444 / 0.478 / 0.268; the
#: rule it replaced (not-in-view below 0.5, depth ≤ 1.1 m, chosen with v11) 0.389 / 0.511 / 0.224; not-in-view below
#: 0.5 at 1.3 m 0.433 / 0.456 / 0.263; 0.2 at 1.2 m 0.411 / 0.478 / 0.240; 0.05 at 1.3 m 0.411 / 0.489 / 0.249; without
#: the border test 0.433 / 0.467 / 0.265; "twice running" at best 0.422 / 0.556 / 0.235 (0.5, 1.5 m). The judge's first
#: success ending the episode (the old rule) would give SR 0.511 on the same trajectories.
OWN_STOP = ArrivalRule(max_not_in_view=0.2, max_depth_m=1.3, window=0.03, edge=0.8)


def stop_rng(ctx: EpisodeContext, step: int) -> np.random.Generator:
    """The rule's own generator for its look at step ``step``'s view: the episode's trajectory never depends on it."""
    c = ctx.config
    return np.random.default_rng(np.random.SeedSequence([int(c.run_seed), int(c.episode_id), int(step), 0x5709]))


def look_value(v: Any) -> bool | float | None:
    """A look's signal as a step record holds it: a bool, a finite float, or None for a non-finite one (the pointed
    depth without any return is inf; JSON has no inf)."""
    if isinstance(v, bool | np.bool_):
        return bool(v)
    f = float(v)
    return f if np.isfinite(f) else None


@STOP_RULES.register("nav_own")
@dataclass
class OwnStop:
    """Navigation's stop: budget spent, the policy's stop flag, the robot's own arrival (:class:`ArrivalRule` on
    its view after the step; reason ``own_stop``) or the step limit. ``stop_on_success`` stays False: a judge
    never ends the episode (the fields are the ones every stop rule is built with)."""

    max_steps: int = 12
    budget: float = 150.0
    stop_on_success: bool = False
    honour_policy_stop: bool = True
    rule: ArrivalRule = field(default_factory=lambda: OWN_STOP)
    fire: bool = True  # False: look and record, never stop on the look (:class:`LookOnly`)
    #: arrival framing (:mod:`lime_sim.selection.framing`): the first time the rule holds, the robot takes one more
    #: step, to where its own depth says the pointed object is seen whole and near, and stops after it when the
    #: pointer still sees the object; None (``nav_own_unframed``, ``navigate --stop unframed``): stop where the
    #: rule holds
    framing: Framing | None = field(default_factory=Framing)
    #: framing is offered only with at least this much budget left (a framing step that spent the rest would end
    #: the episode by the budget, not by the robot's stop)
    framing_budget: float = 15.0
    #: the centring turn: when the rule fails only by its border test (the pointer sees the object near, at the
    #: image's edge), the robot turns its camera on the spot to look at the pointed point, once per episode, and the
    #: rule looks again from there (and frames, and stops, as usual); False: no turn
    centring: bool = True
    #: when the rule's category verifier holds a stop back, tell the next selection (``DOUBTED_KEY``) to search on
    doubt_search: bool = True
    last: dict = field(default_factory=dict, init=False, repr=False)  # the signals of the last look (tests, debugging)

    def reset(self, ctx: EpisodeContext) -> None:
        from lime_sim.tasks.worker import Worker

        cfg = ctx.config
        self.intents = build(INTENTS, cfg.intent.name, cfg.intent.params)
        self.intents.reset(ctx)
        self.policy = Worker.default().policy(cfg.policy)  # the loop's policy (the process's cache)
        self.last = {}
        self.framed = False
        self.centred = False
        self.last_obs: Any = None

    def sighting(self) -> list[float] | None:
        """The world point of the last look's pointer at the robot's own depth there, when that look saw the target
        (not-in-view below the rule's threshold, a return at the pointer); None otherwise. What a robot that stopped
        itself can tell its team (:class:`~lime_sim.tasks.multi.TeamConfig` ``share_sightings``)."""
        from lime_sim.geometry.camera import pointer_point

        sig, obs = self.last, self.last_obs
        if obs is None or not {"not_in_view", "u", "v"} <= set(sig) or sig["not_in_view"] >= self.rule.max_not_in_view:
            return None
        d = sig.get("depth_m")
        if d is None or not np.isfinite(d):
            return None
        p = pointer_point(float(d), float(sig["u"]), float(sig["v"]), obs.intrinsics.K, obs.T_world_cam,
                          (obs.intrinsics.height, obs.intrinsics.width))
        return None if p is None else [float(v) for v in p]

    def look(self, ctx: EpisodeContext, step: int) -> tuple[bool, dict]:
        """Render the robot's own view now, ask the policy about it with step ``step + 1``'s phrasing; (arrived, signals)."""
        obs = ctx.robot.observe(ctx.extras())  # what the loop gives the policy at the next step
        self.last_obs = obs
        text = self.intents.intent(ctx, step + 1)
        prop = self.policy.propose(obs, text, ctx.config.n_samples, stop_rng(ctx, step))
        arrived, sig = self.rule.decide(obs.depth, prop)
        sig["policy_stop"] = bool(prop.stop)
        return bool(prop.stop) or arrived, sig

    def should_stop(self, ctx: EpisodeContext, step: StepRecord, success_so_far: bool) -> str | None:
        ctx.obs_extras.pop(FRAMING_KEY, None)  # a framing step is offered to the one selection after the look
        ctx.obs_extras.pop(DOUBTED_KEY, None)  # so is a doubted sighting
        if step.cum_cost >= self.budget - 1e-9:
            return "budget"
        if self.stop_on_success and success_so_far:
            return "success"
        if self.honour_policy_stop and step.policy_stop:
            return "policy_stop"
        arrived, self.last = self.look(ctx, step.step)
        step.stop_look = {k: look_value(v) for k, v in self.last.items()}
        step.stop_look["arrived"] = bool(arrived)
        if not arrived and self.doubt_search and self.rule.min_verified is not None \
                and dataclasses.replace(self.rule, min_verified=None).arrived(self.last):
            # the verifier held the stop back: the next selection searches on instead of walking to the look-alike
            ctx.obs_extras[DOUBTED_KEY] = {"verified": self.last.get("verified")}
            step.stop_look["doubted"] = True
        if not self.fire:
            return common_stop(self, step, success_so_far)
        if self.framing is not None and str(step.chosen_reason).startswith(FRAMING_REASON):
            seen = self.last.get("not_in_view", 1.0) < self.rule.max_not_in_view and self.rule.verified(self.last)
            step.stop_look["framed"] = bool(seen)
            if seen or arrived:  # framed: the object is still in view from where the framing step left it
                return "own_stop"
        elif arrived:
            if self.framing is not None and not self.framed and not self.last.get("policy_stop"):
                framing = self.frame(ctx, step)
                if framing is not None:
                    step.stop_look["framing"] = framing
                    return None
            return "own_stop"
        elif self.centring and not self.centred and self.rule.only_border(self.last):
            turn = self.centre(ctx, step)
            if turn is not None:
                step.stop_look["centring"] = turn
                return None
        return common_stop(self, step, success_so_far)

    def _offer(self, ctx: EpisodeContext, step: StepRecord) -> bool:
        """Whether a framing or centring step can be offered after ``step``: the episode's strategy takes it, a step
        and enough budget are left, and the look's view is there."""
        from lime_sim.selection.strategies import STRATEGIES

        if not getattr(STRATEGIES.get(ctx.config.strategy.name), "takes_framing", False):
            return False  # the episode's strategy would not take the step
        return not (step.step >= self.max_steps or self.budget - step.cum_cost < self.framing_budget
                    or self.last_obs is None)

    def centre(self, ctx: EpisodeContext, step: StepRecord) -> dict | None:
        """Offer the next selection the centring turn (the camera where it is, looking at the pointed point of the
        robot's own depth; ``ctx.obs_extras[FRAMING_KEY]`` with its reason) and return what it was computed from;
        None when it cannot be offered (:meth:`_offer`) or the pointed pixel has no return."""
        from lime_sim.geometry.camera import pointed_point
        from lime_sim.geometry.se3 import look_at

        self.centred = True  # once per episode
        if not self._offer(ctx, step):
            return None
        obs = self.last_obs
        p = pointed_point(obs.depth, obs.intrinsics.K, obs.T_world_cam, float(self.last["u"]), float(self.last["v"]),
                          self.rule.window)
        if p is None or p[2] < (self.framing or Framing()).floor_m:  # no return there, or the floor
            return None
        T = np.asarray(obs.T_world_cam, dtype=np.float64)
        goal = look_at(T[:3, 3], p)
        turn = float(np.degrees(np.arccos(np.clip(goal[:3, 2] @ T[:3, 2], -1.0, 1.0))))
        ctx.obs_extras[FRAMING_KEY] = {"T_world_goal": goal.tolist(),
                                       "reason": f"{CENTRING_REASON}: {turn:.0f}° on the spot, at the pointed point "
                                                 f"{np.linalg.norm(p - T[:3, 3]):.2f} m away"}
        return {"turn_deg": round(turn, 1), "point": np.round(p, 3).tolist()}

    def frame(self, ctx: EpisodeContext, step: StepRecord) -> dict | None:
        """Offer the next selection the framing step (``ctx.obs_extras[FRAMING_KEY]``) and return what it was computed
        from; None (stop now) on the last step, without enough budget, or when the robot already frames the object."""
        self.framed = True  # once per episode: a framing step that did not end in a stop is not offered again
        if self.framing is None or not self._offer(ctx, step):
            return None  # stop here
        obs = self.last_obs
        fr = framing_pose(obs.depth, obs.intrinsics, obs.T_world_cam, float(self.last["u"]), float(self.last["v"]),
                          self.framing)
        if fr is None:
            return None
        T_goal, info = fr
        ctx.obs_extras[FRAMING_KEY] = {"T_world_goal": T_goal.tolist(), **info}
        return {k: (look_value(v) if isinstance(v, bool | float | int) else v) for k, v in info.items()}


@STOP_RULES.register("nav_look")
@dataclass
class LookOnly(OwnStop):
    """The own stop's look after every step, recorded in the step (``stop_look``), without ever stopping on it: one
    run to the step limit scores every threshold of :class:`ArrivalRule` (``lime-sim navigate --stop look``), since
    an own-stop episode is the prefix of this one up to the first step its rule fires."""

    fire: bool = False


@STOP_RULES.register("nav_own_unframed")
@dataclass
class UnframedOwnStop(OwnStop):
    """The own stop without arrival framing: it stops where :class:`ArrivalRule` first holds (navigation's stop
    before framing, 2026-12-24; ``navigate --stop unframed``, for comparison), nor the centring turn."""

    framing: Framing | None = None
    centring: bool = False


# ------------------------------------------------------------------------------------ choosing the rule on val
@dataclass(frozen=True)
class StopVariant:
    """A stop rule replayed over the recorded looks of a look-only run (``--stop look``).

    ``rule``: the :class:`ArrivalRule`; ``persist``: it must also have held at the previous look (the pointer saw the
    object near twice running; guards against a single false sighting); ``after_approach``: the robot has also
    arrived when the step walked to the pointed object (a chosen reason starting "approaching", see
    :mod:`lime_sim.selection.explore`), reached that pose (the step did not clip it), and the look after it still has
    the object in view (pointer below ``rule.max_not_in_view``, at any depth)."""

    rule: ArrivalRule = OWN_STOP
    persist: bool = False
    after_approach: bool = False

    def label(self) -> str:
        r = self.rule
        s = f"not-in-view < {r.max_not_in_view:g}, depth ≤ {r.max_depth_m:g} m, pointer within ±{r.edge:g}"
        s += "" if r.min_verified is None else f", verified ≥ {r.min_verified:g}"
        return s + (", twice running" if self.persist else "") + (", or an approach reached" if self.after_approach else "")

    def fires(self, steps: list[dict], k: int) -> bool:
        """Whether the rule stops after step index ``k`` (0-based) of a look-only episode's records."""
        look = steps[k].get("stop_look") or {}
        if look.get("policy_stop"):
            return True
        ok = self.rule.arrived(look)
        if ok and self.persist:
            ok = k > 0 and self.rule.arrived(steps[k - 1].get("stop_look") or {})
        if not ok and self.after_approach:
            reached = str(steps[k].get("chosen_reason", "")).startswith(APPROACH_REASON) and not steps[k].get("clipped")
            ok = reached and look.get("not_in_view", 1.0) < self.rule.max_not_in_view
        return ok


def replay_stop(record: dict, steps: list[dict], variant: StopVariant, budget: float = 150.0) -> dict:
    """One look-only episode as ``variant`` would have ended it: the stop step, own stop or not, SR, ever within, SPL
    (on the base path walked up to the stop, as :class:`~lime_sim.tasks.navigation.NavigationMetric` measures it)."""
    from lime_sim.tasks.scan import base_path_length

    path = 0.0
    ever = False
    shortest = float((record.get("metrics") or {}).get("shortest_path_m") or 0.0)
    for k, s in enumerate(steps):
        path += base_path_length(s.get("base_path") or np.zeros((0, 3)))
        ever = ever or bool(s.get("success"))
        spent = float(s.get("cum_cost", 0.0)) >= budget - 1e-9  # checked first, as :meth:`OwnStop.should_stop` does
        own = not spent and variant.fires(steps, k)
        if own or spent or k == len(steps) - 1:
            ok = own and bool(s.get("success"))
            spl = (shortest / max(path, shortest) if shortest > 0 else 1.0) if ok else 0.0
            return {"stop_step": k + 1, "own_stop": own, "success": ok, "ever": ever, "spl": spl, "path_m": path}
    return {"stop_step": 0, "own_stop": False, "success": False, "ever": False, "spl": 0.0, "path_m": 0.0}


def default_variants(verified: bool = False) -> list[StopVariant]:
    """The grid ``lime-sim stop-sweep`` scores: not-in-view below 0.5 / 0.2 / 0.05, pointed depth at most 0.9 to
    1.5 m, the border test on or off (0.8 / 1.0), with and without persistence and the approach rule; with
    ``verified`` (looks that carry the category verifier's probability) each also without the verifier and with it at
    0.05 / 0.1 / 0.2 / 0.3 / 0.5."""
    import itertools

    ver: tuple[float | None, ...] = (None, 0.05, 0.1, 0.2, 0.3, 0.5) if verified else (None,)
    return [StopVariant(ArrivalRule(max_not_in_view=p, max_depth_m=d, edge=e, min_verified=t), per, ap)
            for p, d, e, per, ap, t in itertools.product((0.5, 0.2, 0.05), (0.9, 1.0, 1.1, 1.2, 1.3, 1.5), (0.8, 1.0),
                                                         (False, True), (False, True), ver)]


def looks_verified(folder: str) -> bool:
    """Whether a look-only run's looks carry the category verifier's probability (``stop_look["verified"]``)."""
    import json
    import os

    eps = os.path.join(folder, "episodes")
    for name in sorted(os.listdir(eps)) if os.path.isdir(eps) else []:
        f = os.path.join(eps, name, "steps.jsonl")
        if os.path.isfile(f):
            with open(f) as fh:
                for line in fh:
                    if line.strip():
                        return "verified" in (json.loads(line).get("stop_look") or {})
    return False


def sweep_stops(folder: str, variants: list[StopVariant]) -> list[dict]:
    """Score every variant on a look-only run's policy folder (``<run>/<policy>``, written with ``--stop look``): one
    row each, with its SR, SR ever within, SPL and how many episodes it stopped itself. Variants with
    ``after_approach`` are left out when no step of the run walked to the pointed object (they equal those without).
    An episode that ended in an error is a failure under every rule (``episodes`` counts it, ``errored`` says how
    many)."""
    import json
    import os

    with open(os.path.join(folder, "episodes.jsonl")) as f:
        recs = sorted((json.loads(x) for x in f if x.strip()), key=lambda r: r["episode_id"])
    eps = []
    errored = 0  # an episode that ended in an error is a failure under every rule (as in the navigation table)
    for r in recs:
        if r.get("status") != "ok":
            errored += 1
            continue
        with open(os.path.join(folder, "episodes", f"ep_{r['episode_id']:05d}", "steps.jsonl")) as f:
            st = [json.loads(x) for x in f if x.strip()]
        if st and "stop_look" not in st[0]:
            raise ValueError(f"{folder}: episode {r['episode_id']} has no stop_look (run it with --stop look)")
        eps.append((r, st))
    approached = any(str(s.get("chosen_reason", "")).startswith(APPROACH_REASON) for _, st in eps for s in st)
    rows = []
    for v in variants:
        if v.after_approach and not approached:  # the same as without it: no step of this run walked to the pointer
            continue
        out = [replay_stop(r, st, v) for r, st in eps]
        n = max(len(out) + errored, 1)
        rows.append({"rule": v.label(), "episodes": len(out) + errored, "errored": errored, "sr": sum(o["success"] for o in out) / n,
                     "ever": sum(o["ever"] for o in out) / n, "spl": sum(o["spl"] for o in out) / n,
                     "stopped": sum(o["own_stop"] for o in out) / n, "variant": v})
    return rows


__all__ = ["OWN_STOP", "OWN_STOP_REASONS", "ArrivalRule", "LookOnly", "OwnStop", "StopVariant", "UnframedOwnStop", "default_variants", "look_value", "looks_verified",
           "pointed_depth", "replay_stop", "stop_rng", "sweep_stops"]
