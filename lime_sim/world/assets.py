"""The asset library: furniture and small objects built from primitives, plus scanned meshes.

Every asset is a list of :class:`Part` in the object's local frame: origin at the centre of its
footprint on its supporting surface, z up, the object's *front* along local +x. The same parts
feed the renderer, the ground-truth meshes, the scene point cloud and the occupancy grid, so
all of them describe one geometry.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from lime_sim.geometry.se3 import make_T
from lime_sim.registry import did_you_mean

MESH_DIR = os.path.join(os.path.dirname(os.path.dirname(__file__)), "assets", "meshes")

#: Colour names the scene files accept (sRGB in [0, 1]).
COLORS: dict[str, tuple[float, float, float]] = {
    "red": (0.80, 0.12, 0.12), "green": (0.15, 0.60, 0.20), "blue": (0.15, 0.30, 0.80),
    "yellow": (0.95, 0.85, 0.15), "orange": (0.95, 0.50, 0.10), "purple": (0.50, 0.20, 0.65),
    "pink": (0.95, 0.55, 0.70), "brown": (0.45, 0.28, 0.15), "black": (0.08, 0.08, 0.08),
    "white": (0.93, 0.93, 0.93), "grey": (0.50, 0.50, 0.52), "beige": (0.85, 0.78, 0.62),
    "teal": (0.10, 0.55, 0.55), "navy": (0.10, 0.14, 0.40), "cream": (0.95, 0.92, 0.80),
    "olive": (0.45, 0.45, 0.15), "wood": (0.62, 0.45, 0.28), "dark wood": (0.35, 0.22, 0.12),
    "silver": (0.75, 0.75, 0.78), "light grey": (0.75, 0.75, 0.75),
}


@dataclass(frozen=True)
class Part:
    """One primitive (box / cylinder / sphere) or mesh of an asset, in the object's local frame.

    box: ``size`` = full extents (x, y, z); cylinder: ``size`` = (2r, 2r, h), axis along local z;
    sphere: ``size`` = (2r, 2r, 2r); mesh: ``mesh`` names a file in ``assets/meshes`` normalised to
    1 m height and ``size[2]`` is its height (uniform scale). ``T`` places the part's centre
    (for meshes: its base centre). ``shade`` multiplies the object colour; ``color`` overrides it.
    """

    kind: str
    size: tuple[float, float, float]
    T: np.ndarray = field(default_factory=lambda: np.eye(4))
    shade: float = 1.0
    color: tuple[float, float, float] | None = None
    mesh: str | None = None

    def rgb(self, base: tuple[float, float, float]) -> tuple[float, float, float]:
        c = self.color if self.color is not None else base
        return (min(1.0, c[0] * self.shade), min(1.0, c[1] * self.shade), min(1.0, c[2] * self.shade))

    @property
    def mesh_path(self) -> str:
        assert self.mesh is not None
        return os.path.join(MESH_DIR, f"{self.mesh}.obj")


def box(cx: float, cy: float, cz: float, sx: float, sy: float, sz: float, **kw) -> Part:
    return Part("box", (sx, sy, sz), make_T(t=[cx, cy, cz]), **kw)


def cyl(cx: float, cy: float, cz: float, r: float, h: float, **kw) -> Part:
    return Part("cylinder", (2 * r, 2 * r, h), make_T(t=[cx, cy, cz]), **kw)


def sph(cx: float, cy: float, cz: float, r: float, **kw) -> Part:
    return Part("sphere", (2 * r, 2 * r, 2 * r), make_T(t=[cx, cy, cz]), **kw)


def _table(sx, sy, sz, leg=0.05, top=0.04):
    parts = [box(0, 0, sz - top / 2, sx, sy, top)]
    for ix in (-1, 1):
        for iy in (-1, 1):
            parts.append(box(ix * (sx / 2 - leg), iy * (sy / 2 - leg), (sz - top) / 2, leg, leg, sz - top, shade=0.8))
    return parts


def _sofa(sx, sy, sz):
    seat_h, back_t, arm_t = 0.42 * sz / 0.85, 0.2 * sx / 0.9, 0.18
    arm_h = 0.62 * sz / 0.85
    return [
        box(back_t / 2, 0, seat_h / 2, sx - back_t, sy - 2 * arm_t, seat_h),
        box(back_t / 2, 0, seat_h + 0.05, sx - back_t - 0.04, sy - 2 * arm_t - 0.04, 0.1, shade=1.12),
        box(-sx / 2 + back_t / 2, 0, sz / 2, back_t, sy, sz, shade=0.9),
        box(0, sy / 2 - arm_t / 2, arm_h / 2, sx, arm_t, arm_h, shade=0.95),
        box(0, -sy / 2 + arm_t / 2, arm_h / 2, sx, arm_t, arm_h, shade=0.95),
    ]


def _chair(sx, sy, sz):
    seat = 0.46 * sz / 0.9
    parts = _table(sx, sy, seat, leg=0.04, top=0.05)
    parts.append(box(-sx / 2 + 0.03, 0, (seat + sz) / 2, 0.05, sy, sz - seat, shade=0.9))
    return parts


def _bed(sx, sy, sz):
    base = 0.3 * sz / 0.55
    return [
        box(0, 0, base / 2, sx, sy, base, color=COLORS["dark wood"]),
        box(0.02, 0, base + (sz - base) / 2, sx - 0.06, sy - 0.06, sz - base),
        box(-sx / 2 + 0.04, 0, 0.5, 0.08, sy, 1.0, color=COLORS["dark wood"]),
        box(-sx / 2 + 0.3, sy / 4, sz + 0.06, 0.35, sy / 2 - 0.1, 0.12, color=COLORS["white"]),
        box(-sx / 2 + 0.3, -sy / 4, sz + 0.06, 0.35, sy / 2 - 0.1, 0.12, color=COLORS["white"]),
    ]


def _shelf(sx, sy, sz, boards=5):
    t = 0.03
    parts = [
        box(0, sy / 2 - t / 2, sz / 2, sx, t, sz),
        box(0, -sy / 2 + t / 2, sz / 2, sx, t, sz),
        box(-sx / 2 + t / 2, 0, sz / 2, t, sy, sz, shade=0.85),
    ]
    for k in range(boards):
        z = t / 2 + k * (sz - t) / (boards - 1)
        parts.append(box(0, 0, z, sx, sy - 2 * t, t))
    return parts


def _cabinet(sx, sy, sz):
    return [
        box(0, 0, sz / 2, sx, sy, sz),
        box(sx / 2 + 0.01, sy / 4, sz * 0.8, 0.02, 0.12, 0.025, color=COLORS["silver"]),
        box(sx / 2 + 0.01, -sy / 4, sz * 0.8, 0.02, 0.12, 0.025, color=COLORS["silver"]),
        box(sx / 2 + 0.002, 0, sz / 2, 0.004, 0.01, sz * 0.95, shade=0.6),
    ]


def _counter(sx, sy, sz):
    return [
        box(-0.02, 0, (sz - 0.04) / 2, sx - 0.04, sy, sz - 0.04),
        box(0, 0, sz - 0.02, sx, sy, 0.04, color=COLORS["light grey"]),
        box(sx / 2 - 0.03, 0, sz * 0.75, 0.02, sy * 0.9, 0.02, color=COLORS["silver"]),
    ]


def _fridge(sx, sy, sz):
    return [
        box(0, 0, sz / 2, sx, sy, sz),
        box(sx / 2 + 0.02, -sy / 2 + 0.08, sz * 0.62, 0.03, 0.03, 0.5, color=COLORS["silver"]),
        box(sx / 2 + 0.002, 0, sz * 0.35, 0.004, sy * 0.95, 0.01, shade=0.6),
    ]


def _oven(sx, sy, sz):
    return [
        box(0, 0, sz / 2, sx, sy, sz),
        box(sx / 2 + 0.003, 0, sz * 0.45, 0.006, sy * 0.7, sz * 0.4, color=COLORS["black"]),
        box(0, 0, sz + 0.005, sx * 0.9, sy * 0.9, 0.01, color=COLORS["black"]),
    ]


def _tv_stand(sx, sy, sz):
    return [box(0, 0, sz / 2, sx, sy, sz), box(sx / 2 + 0.003, 0, sz / 2, 0.006, 0.01, sz * 0.9, shade=0.5)]


def _tv(sx, sy, sz):
    return [
        box(0, 0, 0.015, sx * 2.5, sy * 0.3, 0.03, color=COLORS["black"]),
        box(0, 0, 0.08, 0.04, 0.06, 0.1, color=COLORS["black"]),
        box(0, 0, 0.13 + (sz - 0.13) / 2, sx, sy, sz - 0.13, color=COLORS["black"]),
        box(sx / 2 + 0.002, 0, 0.13 + (sz - 0.13) / 2, 0.004, sy * 0.94, (sz - 0.13) * 0.9),
    ]


def _floor_lamp(sx, sy, sz):
    r = sx / 2
    return [
        cyl(0, 0, 0.015, r * 0.7, 0.03, color=COLORS["black"]),
        cyl(0, 0, (sz - 0.3) / 2, 0.015, sz - 0.3, color=COLORS["black"]),
        cyl(0, 0, sz - 0.15, r, 0.3),
    ]


def _plant(sx, sy, sz):
    r = sx / 2
    pot_h = sz * 0.35
    return [
        cyl(0, 0, pot_h / 2, r * 0.6, pot_h),
        sph(0, 0, pot_h + (sz - pot_h) / 2, min(r, (sz - pot_h) / 2), color=COLORS["green"]),
    ]


def _desk(sx, sy, sz):
    parts = _table(sx, sy, sz)
    parts.append(box(0, sy / 2 - 0.22, sz - 0.15, sx - 0.1, 0.4, 0.2, shade=0.85))
    return parts


def _mug(sx, sy, sz):
    r = min(sx, sy) / 2
    return [cyl(0, 0, sz / 2, r, sz), box(0, r + 0.012, sz / 2, 0.015, 0.025, sz * 0.6)]


def _bowl(sx, sy, sz):
    return [cyl(0, 0, sz * 0.2, sx * 0.3, sz * 0.4), cyl(0, 0, sz * 0.7, sx / 2, sz * 0.6)]


def _bottle(sx, sy, sz):
    r = sx / 2
    return [cyl(0, 0, sz * 0.35, r, sz * 0.7), cyl(0, 0, sz * 0.85, r * 0.4, sz * 0.3)]


def _laptop(sx, sy, sz):
    from lime_sim.geometry.se3 import rot_y

    screen = Part("box", (0.01, sy, sx), make_T(rot_y(-0.25), [-sx / 2 + 0.05, 0, sx / 2]), color=COLORS["black"])
    return [box(0, 0, 0.01, sx, sy, 0.02), screen]


def _vase(sx, sy, sz):
    return [cyl(0, 0, sz / 2, sx / 2, sz), sph(0, 0, sz, sx * 0.35, color=COLORS["pink"])]


def _mesh(name: str) -> Callable[..., list[Part]]:
    def build(sx, sy, sz):
        return [Part("mesh", (sx, sy, sz), np.eye(4), mesh=name)]

    return build


@dataclass(frozen=True)
class AssetDef:
    """A category of object: its builder, default size (x depth, y width, z height) and role."""

    category: str
    build: Callable[..., list[Part]]
    size: tuple[float, float, float]
    small: bool = False          # small objects go on surfaces; furniture on the floor
    surface: bool = False        # other objects may stand on its top
    colors: tuple[str, ...] = ("grey",)
    wall: bool = False           # usually placed with its back against a wall
    synonyms: tuple[str, ...] = ()
    #: the apartment generator draws it (False: hand-made scenes only, so the generated scenes and lime-bench-v2,
    #: which the generator made, stay as they were when an asset is added)
    generated: bool = True


def _a(cat, build, size, **kw) -> AssetDef:
    return AssetDef(cat, build, size, **kw)


WOODS = ("wood", "dark wood", "white", "black")
FABRICS = ("grey", "blue", "green", "red", "beige", "navy", "brown", "teal")

ASSETS: dict[str, AssetDef] = {
    a.category: a
    for a in [
        _a("sofa", _sofa, (0.9, 2.0, 0.85), colors=FABRICS, wall=True, synonyms=("couch",)),
        _a("armchair", _sofa, (0.85, 0.9, 0.85), colors=FABRICS, synonyms=("easy chair",)),
        _a("dining table", _table, (0.9, 1.6, 0.75), surface=True, colors=WOODS, synonyms=("table",)),
        _a("coffee table", _table, (0.6, 1.1, 0.42), surface=True, colors=WOODS, synonyms=("low table",)),
        _a("desk", _desk, (0.7, 1.3, 0.75), surface=True, colors=WOODS, wall=True, synonyms=("work table",)),
        _a("chair", _chair, (0.45, 0.45, 0.9), colors=(*WOODS, "red", "blue"), synonyms=("seat",)),
        _a("bed", _bed, (2.0, 1.5, 0.55), surface=True, colors=("blue", "grey", "beige", "green", "pink"), wall=True),
        _a("shelf", _shelf, (0.35, 0.9, 1.8), surface=True, colors=WOODS, wall=True, synonyms=("bookshelf", "bookcase")),
        _a("cabinet", _cabinet, (0.5, 0.8, 0.9), surface=True, colors=(*WOODS, "grey"), wall=True, synonyms=("cupboard",)),
        _a("tv stand", _tv_stand, (0.45, 1.4, 0.5), surface=True, colors=WOODS, wall=True, synonyms=("media console",)),
        _a("tv", _tv, (0.08, 1.1, 0.75), small=True, colors=("black",), synonyms=("television", "screen")),
        _a("floor lamp", _floor_lamp, (0.4, 0.4, 1.7), colors=("white", "cream", "yellow", "orange"), synonyms=("lamp",)),
        _a("counter", _counter, (0.6, 2.0, 0.9), surface=True, colors=("white", "wood", "grey", "navy"), wall=True, synonyms=("kitchen counter",)),
        _a("fridge", _fridge, (0.7, 0.75, 1.8), colors=("white", "silver", "black"), wall=True, synonyms=("refrigerator",)),
        _a("oven", _oven, (0.6, 0.6, 0.9), surface=True, colors=("white", "silver", "black"), wall=True, synonyms=("stove", "cooker")),
        _a("plant", _plant, (0.45, 0.45, 1.1), colors=("brown", "white", "orange"), synonyms=("potted plant", "houseplant")),
        _a("mug", _mug, (0.08, 0.08, 0.1), small=True, colors=("red", "blue", "white", "yellow", "green", "black"), synonyms=("cup",)),
        _a("book", lambda sx, sy, sz: [box(0, 0, sz / 2, sx, sy, sz)], (0.22, 0.16, 0.04), small=True,
           colors=("red", "blue", "green", "yellow", "purple", "orange"), synonyms=("novel",)),
        _a("bowl", _bowl, (0.18, 0.18, 0.07), small=True, colors=("white", "blue", "red", "green", "orange")),
        _a("apple", lambda sx, sy, sz: [sph(0, 0, sz / 2, sz / 2)], (0.08, 0.08, 0.08), small=True, colors=("red", "green")),
        _a("orange", lambda sx, sy, sz: [sph(0, 0, sz / 2, sz / 2)], (0.08, 0.08, 0.08), small=True, colors=("orange",)),
        _a("bottle", _bottle, (0.07, 0.07, 0.26), small=True, colors=("green", "blue", "white", "brown")),
        _a("small plant", _plant, (0.14, 0.14, 0.25), small=True, colors=("white", "orange", "brown"), synonyms=("potted plant",)),
        _a("remote", lambda sx, sy, sz: [box(0, 0, sz / 2, sx, sy, sz)], (0.05, 0.18, 0.02), small=True,
           colors=("black", "grey"), synonyms=("remote control",)),
        _a("laptop", _laptop, (0.24, 0.33, 0.24), small=True, colors=("silver", "black", "grey")),
        _a("vase", _vase, (0.12, 0.12, 0.25), small=True, colors=("white", "blue", "teal", "yellow")),
        _a("box", lambda sx, sy, sz: [box(0, 0, sz / 2, sx, sy, sz)], (0.3, 0.25, 0.2), small=True,
           colors=("brown", "beige", "white"), synonyms=("cardboard box", "carton")),
        _a("teddy bear", _mesh("teddy"), (0.27, 0.22, 0.33), small=True, colors=("brown", "beige", "pink"), synonyms=("teddy", "stuffed bear")),
        _a("rubber duck", _mesh("duck"), (0.16, 0.11, 0.15), small=True, colors=("yellow",), synonyms=("duck",)),
        _a("bunny", _mesh("bunny"), (0.1, 0.15, 0.2), small=True, colors=("white", "grey", "pink"), synonyms=("rabbit", "bunny figurine")),
        _a("scanned mug", _mesh("mug"), (0.1, 0.12, 0.1), small=True, colors=("white", "blue", "red")),
        # further pybullet_data meshes for the scanning study (issue 15), kept out of the generator
        _a("soccer ball", _mesh("soccerball"), (0.22, 0.22, 0.22), small=True, colors=("white",), synonyms=("football", "ball"),
           generated=False),
        _a("toy brick", _mesh("lego"), (0.16, 0.16, 0.116), small=True, colors=("red", "yellow", "blue"),
           synonyms=("lego brick", "duplo brick"), generated=False),
    ]
}


def category_named(words: str) -> str | None:
    """The asset category that an object's words name by their last words, its category's name or a synonym, the
    longest first ("steel fridge" → fridge, "bookcase" → shelf, "a small plant" → small plant, "tall plant" →
    plant); None when they name none. Words only: what a user calls the object, no scene."""
    w = " ".join(str(words).lower().split())
    names = sorted(((n, a.category) for a in ASSETS.values() for n in (a.category, *a.synonyms)),
                   key=lambda t: -len(t[0]))
    for n, cat in names:
        if w == n or w.endswith(" " + n):
            return cat
    return None


class UnknownAsset(KeyError):
    def __str__(self) -> str:
        return str(self.args[0])


def asset(category: str) -> AssetDef:
    """The asset definition of ``category``; unknown names raise with suggestions."""
    if category not in ASSETS:
        hint = did_you_mean(category, ASSETS)
        raise UnknownAsset(f"unknown object category {category!r}{hint}")
    return ASSETS[category]


def build_parts(category: str, size: tuple[float, float, float]) -> list[Part]:
    """Parts of one object of ``category`` with the given full size (x, y, z)."""
    return asset(category).build(*size)


def color_rgb(name: str) -> tuple[float, float, float]:
    if name not in COLORS:
        hint = did_you_mean(name, COLORS)
        raise UnknownAsset(f"unknown colour {name!r}{hint}")
    return COLORS[name]
