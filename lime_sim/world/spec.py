"""Scene files: YAML validated into typed objects.

A scene is rooms (axis-aligned rectangles with a height that may share walls but not floor), door openings in
the walls two rooms share, objects placed on the floor, against a wall, or on top of another object, and robot
spawns (a registered robot whose footprint stands clear of walls and furniture, checked when the scene is built).
Errors name the file, the key path and what was expected (:class:`SceneError`).

Example (``scenes/studio.yaml``)::

    name: studio
    rooms:
      - {name: studio, type: living_room, footprint: [0, 0, 6, 5], height: 2.6}
    objects:
      - {name: grey sofa, category: sofa, color: grey, placement: wall, room: studio, wall: north, along: 3.0}
      - {name: coffee table, category: coffee table, color: wood, position: [3.0, 3.3]}
      - {name: red mug, category: mug, color: red, placement: top, support: coffee table, position: [0.1, 0.0]}
    robots:
      - {name: spot, robot: legged_arm, pose: [1.5, 1.5, 45]}
"""

from __future__ import annotations

import os
import re
import stat
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

ROOM_TYPES = ("living_room", "kitchen", "bedroom", "office", "studio", "hallway")
WALL_THICKNESS = 0.1

# Limits of a scene (file or spec): bad or hostile input is a SceneError naming the limit, never a hang,
# a memory blow-up or a raw Python error.
#: largest scene file read (bytes)
MAX_SCENE_BYTES = 2 * 1024 * 1024
#: YAML nodes after alias expansion (an "alias bomb" of a few hundred bytes would expand to billions)
MAX_YAML_NODES = 200_000
#: nesting depth of the YAML document (a scene file needs 4)
MAX_YAML_DEPTH = 32
MAX_ROOMS = 64
MAX_DOORS = 256
MAX_OBJECTS = 1000
MAX_ROBOTS = 64
#: longest room side and the largest extent of all rooms together (metres; the occupancy grid is 5 cm)
MAX_ROOM_SIDE_M = 50.0
MAX_SCENE_EXTENT_M = 100.0
#: two rooms overlapping by more than this (metres, on both axes) share floor, not a wall
ROOM_OVERLAP_TOL_M = 1e-6


class YamlFileError(ValueError):
    """A YAML input file (run config, run folder config, table) refused by :func:`read_yaml_file`: names file and why."""


class SceneError(ValueError):
    """A scene file or spec is invalid; the message names file, key path and expectation."""


class _Model(BaseModel):
    # NaN / infinite numbers are refused (a NaN yaw would otherwise read as an overlap, an infinite size overflow)
    model_config = ConfigDict(extra="forbid", frozen=False, allow_inf_nan=False)


class RoomSpec(_Model):
    name: str
    type: Literal["living_room", "kitchen", "bedroom", "office", "studio", "hallway"] = "living_room"
    footprint: tuple[float, float, float, float] = Field(description="x_min, y_min, x_max, y_max in metres")
    height: float = Field(2.6, gt=1.8, le=6.0)
    floor_color: str = "beige"
    wall_color: str = "cream"

    @field_validator("footprint")
    @classmethod
    def _fp(cls, v: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
        if not (v[2] - v[0] >= 1.5 and v[3] - v[1] >= 1.5):
            raise ValueError(f"footprint must be [x_min, y_min, x_max, y_max] with sides of at least 1.5 m, got {list(v)}")
        if v[2] - v[0] > MAX_ROOM_SIDE_M or v[3] - v[1] > MAX_ROOM_SIDE_M:
            raise ValueError(f"footprint sides must be at most {MAX_ROOM_SIDE_M:g} m, got {list(v)}")
        return v

    @property
    def inner(self) -> tuple[float, float, float, float]:
        """Footprint minus half a wall thickness on every side (the walkable interior)."""
        h = WALL_THICKNESS / 2
        x0, y0, x1, y1 = self.footprint
        return (x0 + h, y0 + h, x1 - h, y1 - h)


class DoorSpec(_Model):
    rooms: tuple[str, str]
    at: tuple[float, float] = Field(description="a point on the shared wall (x, y), the door's centre")
    width: float = Field(0.9, gt=0.5, le=3.0)
    height: float = Field(2.1, gt=1.5, le=3.0)


class ObjectSpec(_Model):
    name: str
    category: str
    color: str = "grey"
    placement: Literal["floor", "wall", "top"] = "floor"
    room: str | None = None
    position: tuple[float, float] | None = Field(
        None, description="floor: world (x, y); top: offset (dx, dy) from the parent's top centre, in the parent's frame"
    )
    yaw: float = Field(0.0, description="degrees about z; for 'top' relative to the parent; ignored for 'wall'")
    size: tuple[float, float, float] | None = None
    support: str | None = Field(None, description="name of the supporting object (placement: top)")
    wall: Literal["north", "south", "east", "west"] | None = None
    along: float | None = Field(None, description="wall placement: distance from the wall's west/south end to the object's centre")

    @field_validator("size")
    @classmethod
    def _size(cls, v):
        if v is not None and not all(s > 0 for s in v):
            raise ValueError(f"size must be three positive numbers (x, y, z metres), got {list(v)}")
        return v

    @model_validator(mode="after")
    def _placement(self) -> ObjectSpec:
        if self.placement == "top" and not self.support:
            raise ValueError("placement 'top' needs the key 'support' (the supporting object's name)")
        if self.placement == "wall" and (self.wall is None or self.room is None or self.along is None):
            raise ValueError("placement 'wall' needs 'room', 'wall' (north/south/east/west) and 'along'")
        if self.placement == "floor" and self.position is None:
            raise ValueError("placement 'floor' needs 'position' [x, y]")
        return self


class RobotSpawn(_Model):
    name: str
    robot: str = "legged_arm"
    pose: tuple[float, float, float] = Field(description="x, y (metres), yaw (degrees)")


class SceneSpec(_Model):
    name: str
    seed: int | None = None
    rooms: list[RoomSpec] = Field(max_length=MAX_ROOMS)
    doors: list[DoorSpec] = Field(default_factory=list, max_length=MAX_DOORS)
    objects: list[ObjectSpec] = Field(default_factory=list, max_length=MAX_OBJECTS)
    robots: list[RobotSpawn] = Field(default_factory=list, max_length=MAX_ROBOTS)

    @model_validator(mode="after")
    def _refs(self) -> SceneSpec:
        if not self.rooms:
            raise ValueError("a scene needs at least one room")
        names = [r.name for r in self.rooms]
        if len(set(names)) != len(names):
            raise ValueError(f"room names must be unique, got {names}")
        obj_names = [o.name for o in self.objects]
        dup = sorted({n for n in obj_names if obj_names.count(n) > 1})
        if dup:
            raise ValueError(f"object names must be unique; repeated: {dup}")
        for j, b in enumerate(self.rooms):  # rooms may share a wall, never floor (walls would cut through both)
            bx0, by0, bx1, by1 = b.footprint
            for a in self.rooms[:j]:
                ax0, ay0, ax1, ay1 = a.footprint
                ox, oy = min(ax1, bx1) - max(ax0, bx0), min(ay1, by1) - max(ay0, by0)
                if ox > ROOM_OVERLAP_TOL_M and oy > ROOM_OVERLAP_TOL_M:
                    raise ValueError(f"rooms[{j}].footprint: room {b.name!r} {list(b.footprint)} overlaps room {a.name!r} "
                                     f"{list(a.footprint)} by {ox:.3g} × {oy:.3g} m; rooms may share a wall but not floor")
        for i, d in enumerate(self.doors):
            for r in d.rooms:
                if r not in names:
                    raise ValueError(f"doors[{i}].rooms: unknown room {r!r} (rooms: {names})")
            if d.rooms[0] == d.rooms[1]:
                raise ValueError(f"doors[{i}].rooms: a door joins two different rooms, got {list(d.rooms)} (a door to "
                                 f"the outside is not part of a scene)")
        seen: set[str] = set()
        for i, o in enumerate(self.objects):
            if o.room is not None and o.room not in names:
                raise ValueError(f"objects[{i}].room: unknown room {o.room!r} (rooms: {names})")
            if o.placement == "top" and o.support not in seen:
                raise ValueError(
                    f"objects[{i}].support: {o.support!r} must name an object listed before {o.name!r}"
                )
            seen.add(o.name)
        rnames = [r.name for r in self.robots]
        if len(set(rnames)) != len(rnames):
            raise ValueError(f"robot names must be unique, got {rnames}")
        if self.robots:
            from lime_sim.registry import RegistryError, lookup

            for i, rb in enumerate(self.robots):
                try:
                    lookup("robot", rb.robot)  # robots live above the world (lime_sim.embodiment)
                except RegistryError as e:
                    raise ValueError(f"robots[{i}].robot: {e}") from None
        fps = [r.footprint for r in self.rooms]
        ext = (max(f[2] for f in fps) - min(f[0] for f in fps), max(f[3] for f in fps) - min(f[1] for f in fps))
        if max(ext) > MAX_SCENE_EXTENT_M:
            raise ValueError(f"the rooms span {ext[0]:.1f} m × {ext[1]:.1f} m; at most {MAX_SCENE_EXTENT_M:g} m a side")
        for i, rb in enumerate(self.robots):
            x, y = rb.pose[0], rb.pose[1]
            if not any(f[0] <= x <= f[2] and f[1] <= y <= f[3] for f in fps):
                raise ValueError(f"robots[{i}].pose: spawn ({x:g}, {y:g}) of {rb.name!r} lies outside every room "
                                 f"(rooms: {', '.join(f'{r.name} {list(r.footprint)}' for r in self.rooms)})")
        return self

    def room(self, name: str) -> RoomSpec:
        for r in self.rooms:
            if r.name == name:
                return r
        raise KeyError(name)

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.model_dump(mode="json", exclude_none=True), sort_keys=False)


_KEY_PATH = re.compile(r"[A-Za-z_]\w*(\[\d+\])*(\.\w+(\[\d+\])*)*: ")


def _fmt_loc(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "<top level>"


def format_validation_error(source: str, err: ValidationError) -> str:
    lines = [f"{source}: invalid scene ({err.error_count()} problem{'s' if err.error_count() > 1 else ''})"]
    for e in err.errors():
        loc = _fmt_loc(tuple(x for x in e["loc"] if not (isinstance(x, str) and x.startswith("function-after"))))
        msg = e["msg"].removeprefix("Value error, ")
        got = e.get("input")
        got_r = repr(got)
        if len(got_r) > 80:  # a list of 10,000 objects is not printed whole
            got_r = got_r[:60] + f"… ({type(got).__name__}" + (f" of {len(got)})" if hasattr(got, "__len__") else ")")
        got_s = "" if e["type"] == "missing" or isinstance(got, dict) else f" (got {got_r})"
        if not e["loc"] and _KEY_PATH.match(msg):  # a whole-scene check names its own key path
            lines.append(f"  {msg}{got_s}")
            continue
        lines.append(f"  {loc}: {msg}{got_s}")
    return "\n".join(lines)


def parse_scene(data: object, source: str = "<scene>") -> SceneSpec:
    """Validate a loaded mapping into a :class:`SceneSpec`, raising :class:`SceneError`."""
    if not isinstance(data, dict):
        raise SceneError(f"{source}: expected a mapping with keys name, rooms, ... at the top level, got {type(data).__name__}")
    try:
        return SceneSpec.model_validate(data)
    except ValidationError as e:
        raise SceneError(format_validation_error(source, e)) from None
    except RecursionError:
        raise SceneError(f"{source}: nested too deeply") from None


def _yaml_children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [n for kv in node.value for n in kv]
    return []


_MERGE_TAG = "tag:yaml.org,2002:merge"


class _TooDeep(yaml.YAMLError):
    """Flow collections nested past :data:`MAX_YAML_DEPTH` (found while scanning)."""


class _Loader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that stops at the first flow collection nested past :data:`MAX_YAML_DEPTH` (PyYAML's scanner
    spends quadratic time on nested ``[``: 2,000 of them take seconds, a 2 MB file of them would never finish), and
    whose scalars that do not read as their type (``2001-13-45``, ``!!int x``, ``!!bool x``) are YAML errors with
    their line, not the ValueError, KeyError or AttributeError of PyYAML's constructors."""

    def fetch_flow_collection_start(self, TokenClass) -> None:
        if self.flow_level >= MAX_YAML_DEPTH:
            raise _TooDeep()
        super().fetch_flow_collection_start(TokenClass)  # type: ignore[misc]

    def construct_object(self, node, deep=False):
        try:
            return super().construct_object(node, deep)
        except (ValueError, TypeError, KeyError, AttributeError, OverflowError) as e:
            what = f"{node.value!r:.60}" if isinstance(node, yaml.ScalarNode) else f"a {node.id}"
            raise yaml.constructor.ConstructorError(
                None, None, f"{what} cannot be read as {node.tag.rsplit(':', 1)[-1]} ({e})", node.start_mark) from None


def _node_path(root: yaml.Node, target: yaml.Node) -> tuple:
    """The key path (``("rooms", 1)``) of ``target`` below ``root`` (breadth first, each node once)."""
    seen = {id(root)}
    queue: list[tuple[yaml.Node, tuple]] = [(root, ())]
    for node, path in queue:  # the list grows while it is walked: a breadth-first queue
        if node is target:
            return path
        if isinstance(node, yaml.SequenceNode):
            kids = [(c, (*path, i)) for i, c in enumerate(node.value)]
        elif isinstance(node, yaml.MappingNode):
            kids = [(v, (*path, k.value if isinstance(k, yaml.ScalarNode) else "?")) for k, v in node.value]
        else:
            kids = []
        for c, p in kids:
            if id(c) not in seen:
                seen.add(id(c))
                queue.append((c, p))
    return ()


def _duplicate_key(node: yaml.MappingNode, loader: yaml.SafeLoader) -> tuple[object, yaml.Node, yaml.Node] | None:
    """The first key ``node`` holds twice (as Python compares the loaded keys: ``1``, ``1.0`` and ``true`` are one
    key), with the nodes of its first and second occurrence; None when every key is unique. Merge keys (``<<``) and
    the keys they bring in are not counted: overriding a merged key is what merging is for."""
    first: dict[object, yaml.Node] = {}
    for k, _ in node.value:
        if not isinstance(k, yaml.ScalarNode) or k.tag == _MERGE_TAG:
            continue  # a complex key is refused by the constructor ("unhashable key")
        key = k.value if k.tag == "tag:yaml.org,2002:str" else loader.construct_object(k)
        try:
            if key in first:
                return key, first[key], k
            first[key] = k
        except TypeError:  # unhashable: refused by the constructor
            continue
    return None


def _check_yaml_budget(root: yaml.Node, source: str, kind: str = "scene file",
                       error: type[ValueError] = SceneError, max_nodes: int = MAX_YAML_NODES,
                       loader: yaml.SafeLoader | None = None) -> None:
    """Refuse a document whose alias-expanded size or depth passes the limits (iterative: no recursion); with
    ``loader``, also one whose mapping holds a key twice (YAML would keep the last one silently)."""
    size: dict[int, int] = {}
    height: dict[int, int] = {}
    on_path: set[int] = set()
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        k = id(node)
        if done:
            on_path.discard(k)
            kids = _yaml_children(node)
            size[k] = 1 + sum(size[id(c)] for c in kids)
            height[k] = 1 + max((height[id(c)] for c in kids), default=0)
            if size[k] > max_nodes:
                raise error(f"{source}: the YAML expands to more than {max_nodes:,} nodes (aliases "
                            f"included); a {kind} is limited to that")
            if height[k] > MAX_YAML_DEPTH:
                raise error(f"{source}: the YAML is nested more than {MAX_YAML_DEPTH} levels deep")
            continue
        if k in size:
            continue
        if k in on_path:
            raise error(f"{source}: the YAML holds a recursive alias (an anchor used inside itself)")
        on_path.add(k)
        if loader is not None and isinstance(node, yaml.MappingNode):
            dup = _duplicate_key(node, loader)
            if dup is not None:
                _, a, b = dup
                raise error(f"{source}: {_fmt_loc((*_node_path(root, node), b.value))}: the key is given twice (lines "
                            f"{a.start_mark.line + 1} and {b.start_mark.line + 1}); a key may appear once in a mapping "
                            f"(YAML would keep the last value silently)")
        stack.append((node, True))
        stack.extend((c, False) for c in _yaml_children(node) if id(c) not in size)


def safe_load_yaml(text: str, source: str, kind: str = "scene file", error: type[ValueError] = SceneError,
                   max_nodes: int = MAX_YAML_NODES) -> object:
    """``yaml.safe_load`` with limits: nodes after alias expansion (``max_nodes``) and depth (:data:`MAX_YAML_DEPTH`)
    bounded before anything is constructed; every problem is an ``error`` (default :class:`SceneError`) naming
    ``source``. A mapping that holds a key twice is refused too, naming the key path and both lines (plain YAML
    would keep the last value silently). The one YAML loader of lime_sim: every YAML input goes through it."""
    try:
        loader = _Loader(text)  # the reader refuses unprintable characters already here
    except yaml.YAMLError as e:
        raise error(f"{source}: not valid YAML: {e}") from None
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_yaml_budget(node, source, kind, error, max_nodes, loader)
        return loader.construct_document(node)
    except _TooDeep:
        raise error(f"{source}: the YAML is nested more than {MAX_YAML_DEPTH} levels deep") from None
    except yaml.YAMLError as e:
        raise error(f"{source}: not valid YAML: {e}") from None
    except RecursionError:
        raise error(f"{source}: the YAML is nested more than {MAX_YAML_DEPTH} levels deep") from None
    finally:
        loader.dispose()


def read_text_file(path: str | os.PathLike, kind: str, max_bytes: int, error: type[ValueError] = YamlFileError) -> str:
    """The UTF-8 text of a regular file of at most ``max_bytes``; else an ``error`` naming the file and why.

    A FIFO, device or socket is refused before it is opened (reading one would block for ever), a directory and a
    missing file are named as such, and bytes that are not UTF-8 are named with their offset."""
    path = os.fspath(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise error(f"{path}: no such {kind}") from None
    except OSError as e:
        raise error(f"{path}: cannot read the {kind}: {e.strerror or e}") from None
    if stat.S_ISDIR(st.st_mode):
        raise error(f"{path}: is a directory, not a {kind} (give a .yaml file)")
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{path}: not a regular file (a pipe, device or socket); a {kind} is a file on disk")
    if st.st_size > max_bytes:
        raise error(f"{path}: {st.st_size:,} bytes; a {kind} may hold at most {max_bytes:,}")
    try:
        with open(path, "rb") as f:
            raw = f.read(max_bytes + 1)
    except OSError as e:
        raise error(f"{path}: cannot read the {kind}: {e.strerror or e}") from None
    if len(raw) > max_bytes:
        raise error(f"{path}: more than {max_bytes:,} bytes; a {kind} may hold at most that")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise error(f"{path}: not UTF-8 text (byte 0x{raw[e.start]:02x} at offset {e.start}); "
                    f"a {kind} is YAML saved as UTF-8") from None


def read_yaml_file(path: str | os.PathLike, kind: str = "YAML file", max_bytes: int = MAX_SCENE_BYTES,
                   error: type[ValueError] = YamlFileError) -> object:
    """A YAML file read with :func:`read_text_file`'s checks and loaded by :func:`safe_load_yaml`.

    The node budget grows with the file: a plain document never has more nodes than characters, so aliases may
    expand it to at most the size of a plain one as long as the file (a full evaluation's config.yaml holds about
    a million nodes in 9 MB), never to gigabytes."""
    text = read_text_file(path, kind, max_bytes, error)
    return safe_load_yaml(text, os.fspath(path), kind, error, max(MAX_YAML_NODES, len(text)))


def load_scene_file(path: str | os.PathLike) -> SceneSpec:
    """Read and validate a YAML scene file; geometry is checked when the scene is built.

    Refused with a :class:`SceneError`: a missing file, a directory or a FIFO, more than
    :data:`MAX_SCENE_BYTES`, text that is not UTF-8, invalid YAML, alias expansion past
    :data:`MAX_YAML_NODES` or nesting past :data:`MAX_YAML_DEPTH`, and every invalid value.
    """
    path = os.fspath(path)
    text = read_text_file(path, "scene file", MAX_SCENE_BYTES, SceneError)
    data = safe_load_yaml(text, path)
    return parse_scene(data, source=path)
