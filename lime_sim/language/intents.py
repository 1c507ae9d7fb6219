"""Varied intent phrasings: templates per intent kind, object references with colours, synonyms and relations.

Training intents use :data:`TEMPLATES`; :data:`HELDOUT_TEMPLATES` are never used for training and
serve to measure paraphrase robustness (training validation and the benchmark issue). Every
template has a ``{obj}``, ``{room}``, ``{side}`` or no slot; :func:`fill` renders one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lime_sim.world.assets import ASSETS

#: Training phrasings, by intent kind and situation (the key after the kind).
TEMPLATES: dict[str, dict[str, tuple[str, ...]]] = {
    "find": {
        "object": (
            "find {obj}", "where is {obj}?", "look for {obj}", "search for {obj}", "locate {obj}",
            "show me {obj}", "i am looking for {obj}", "find {obj} for me",
        ),
    },
    "inspect": {
        "closer": ("take a closer look at {obj}", "get a closer view of {obj}", "look at {obj} more closely",
                   "inspect {obj}", "examine {obj}"),
        "side": ("look at {obj} from a different angle", "view {obj} from another side", "see the other side of {obj}",
                 "inspect {obj} from a new angle"),
        "full": ("get {obj} fully in view", "look at all of {obj}", "see the whole of {obj}"),
        "below": ("look at the underside of {obj}", "inspect {obj} from below"),
        "above": ("look at {obj} from above", "look down on {obj}", "get a top-down view of {obj}",
                  "inspect {obj} from above", "look down at the top of {obj}"),
    },
    "navigate": {
        "object": ("go to {obj}", "walk over to {obj}", "approach {obj}", "move next to {obj}", "walk up to {obj}",
                   "go and stand by {obj}"),
        "room": ("go to {room}", "walk into {room}", "move to {room}", "go through the door to {room}"),
    },
    "explore": {
        "under": ("look under {obj}", "check under {obj}", "what is under {obj}?", "look beneath {obj}"),
        "up": ("look up at {obj}", "check the top of {obj}", "look at the upper part of {obj}"),
        "side": ("look to the {side}", "see what is on the {side}", "turn {side} and look around", "check the {side} side"),
        "overview": ("get an overview of {room}", "step back and look at {room}", "show me more of {room}",
                     "explore {room}"),
        "room": ("explore {room}", "look around {room}", "what is in {room}?", "explore the room"),
        "behind": ("look behind {obj}", "what is behind {obj}?", "check behind {obj}"),
        "back": ("look at the back of {obj}", "go behind {obj} and look at it", "see {obj} from behind",
                 "walk round to the back of {obj}"),
    },
}

#: Phrasings kept out of training (paraphrase robustness); same kinds and situations.
HELDOUT_TEMPLATES: dict[str, dict[str, tuple[str, ...]]] = {
    "find": {"object": ("can you spot {obj}?", "i need to see {obj}", "help me find {obj}", "track down {obj}")},
    "inspect": {
        "closer": ("get a better view of {obj}", "i want to look at {obj} up close"),
        "side": ("show me {obj} from another viewpoint", "circle around {obj} and look at it"),
        "full": ("bring all of {obj} into the picture",),
        "below": ("show me {obj} from underneath",),
        "above": ("show me {obj} from directly above",),
    },
    "navigate": {
        "object": ("head over to {obj}", "take me to {obj}", "bring the camera to {obj}"),
        "room": ("take me to {room}", "head into {room}"),
    },
    "explore": {
        "under": ("peek under {obj}", "is there anything under {obj}?"),
        "up": ("raise your gaze to {obj}",),
        "side": ("glance to the {side}", "what can be seen to the {side}?"),
        "overview": ("give me a wide view of {room}", "back up to see {room}"),
        "room": ("have a look around {room}", "survey {room}"),
        "behind": ("peek behind {obj}",),
        "back": ("show me the rear of {obj}",),
    },
}


# "go to <object>" on the way there, before it is in view (walk_to clips): the object phrasings of navigate
TEMPLATES["navigate"]["route"] = TEMPLATES["navigate"]["object"]
HELDOUT_TEMPLATES["navigate"]["route"] = HELDOUT_TEMPLATES["navigate"]["object"]
# "find <object>" on the way to it, before it is in view (search_to clips, exploration rollouts): the object phrasings
# of find — a search that knows the flat walks out of the room toward the object
TEMPLATES["find"]["route"] = TEMPLATES["find"]["object"]
HELDOUT_TEMPLATES["find"]["route"] = HELDOUT_TEMPLATES["find"]["object"]


#: Training-only paraphrases (``--paraphrase``): more ways to say "go to <object>", drawn at training time in place
#: of a mined phrasing, so that the kind of an intent is read from its structure rather than from a handful of verbs.
#: Without them the held-out "take me to …" (whose "take" and "me" the model only knew from other kinds' phrasings,
#: "show me more of …") walked worse than the other held-out phrasings (val navigation SR 0.31 against 0.43–0.48).
#: None of them is a held-out phrasing, nor starts with a held-out phrasing's first two words
#: (tests/test_data.py checks both).
PARAPHRASES: dict[str, dict[str, tuple[str, ...]]] = {
    "navigate": {
        "object": ("navigate to {obj}", "make your way to {obj}", "get over to {obj}", "please go to {obj}",
                   "could you go to {obj}?", "would you walk to {obj}?", "i'd like to go to {obj}", "lead me to {obj}",
                   "get me over to {obj}", "move the robot to {obj}", "drive over to {obj}", "travel to {obj}",
                   "go over to {obj}", "walk towards {obj}", "find your way to {obj}", "let's go to {obj}",
                   "get yourself to {obj}", "go up to {obj}", "i would like to be at {obj}", "move over to {obj}"),
    },
}
PARAPHRASES["navigate"]["route"] = PARAPHRASES["navigate"]["object"]


def rephrase(text: str, kind: str, situation: str, rng: np.random.Generator) -> str:
    """``text`` said another way: when it is one of the training phrasings of (``kind``, ``situation``) about an
    object, the same object in a phrasing drawn from those phrasings and :data:`PARAPHRASES`; otherwise unchanged."""
    extra = PARAPHRASES.get(kind, {}).get(situation, ())
    own = TEMPLATES.get(kind, {}).get(situation, ())
    if not extra:
        return text
    for t in own:
        if "{obj}" not in t:
            continue
        head, tail = t.split("{obj}", 1)
        if text.startswith(head) and text.endswith(tail) and len(text) > len(head) + len(tail):
            obj = text[len(head): len(text) - len(tail)] if tail else text[len(head):]
            pool = (*own, *extra)
            return fill(pool[int(rng.integers(len(pool)))], obj=obj)
    return text


def all_templates(heldout: bool = False) -> list[str]:
    src = HELDOUT_TEMPLATES if heldout else TEMPLATES
    return list(dict.fromkeys(t for by in src.values() for ts in by.values() for t in ts))


def fill(template: str, obj: str = "", room: str = "", side: str = "") -> str:
    return template.format(obj=obj, room=room, side=side).strip()


@dataclass(frozen=True)
class Referent:
    """An object as intents may name it: category, colour, optional relation phrase."""

    name: str
    category: str
    color: str
    relation: str | None = None  # e.g. "on the coffee table", "left of the oven"

    def phrases(self) -> list[str]:
        """Noun phrases (with article) for this object: colour, synonyms and relation variants."""
        syn = ASSETS[self.category].synonyms if self.category in ASSETS else ()
        syn = tuple(x for x in syn if x != self.category)
        nouns = [self.category, *syn]
        out = [f"the {self.color} {self.category}", f"the {self.category}"]
        out += [f"the {self.color} {s}" for s in syn] + [f"the {s}" for s in syn]
        if self.relation:
            out += [f"the {n} {self.relation}" for n in nouns[:2]]
            out.append(f"the {self.color} {self.category} {self.relation}")
        return out

    def phrase(self, rng: np.random.Generator) -> str:
        ps = self.phrases()
        # favour the unambiguous forms (colour / relation) a little
        w = np.array([3.0 if (self.color in p or (self.relation and self.relation in p)) else 1.0 for p in ps])
        return ps[int(rng.choice(len(ps), p=w / w.sum()))]

    @property
    def canonical(self) -> str:
        return f"the {self.color} {self.category}"


#: How a category is said in intents and captions (scanned assets are named like their plain twins).
DISPLAY_NAMES = {"scanned mug": "mug"}


def display_category(category: str) -> str:
    return DISPLAY_NAMES.get(category, category)


def room_phrase(room_type: str) -> str:
    return "the " + room_type.replace("_", " ")


def make_intents(kind: str, situation: str, rng: np.random.Generator, n: int, ref: Referent | None = None,
                 room: str = "", side: str = "", heldout: bool = False) -> list[str]:
    """``n`` distinct intent texts of one kind and situation (fewer if the templates run out)."""
    src = HELDOUT_TEMPLATES if heldout else TEMPLATES
    temps = list(src[kind][situation])
    order = rng.permutation(len(temps))
    out: list[str] = []
    for k in order:
        t = temps[int(k)]
        obj = ref.phrase(rng) if ref is not None else ""
        if "{obj}" in t and not obj:
            continue
        s = fill(t, obj=obj, room=room, side=side)
        if s not in out:
            out.append(s)
        if len(out) >= n:
            break
    return out


def target_words(category: str) -> list[str]:
    """Words that count as naming an object of ``category`` in a gain text (category and synonyms)."""
    syn = ASSETS[category].synonyms if category in ASSETS else ()
    return [category, display_category(category), *syn]
