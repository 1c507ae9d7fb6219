"""The hindsight label of a start–goal pair: the paper's JSON schema, field names kept (DESIGN.md, "Data engine").

Both labellers (privileged and VLM) return a :class:`PairLabel`; :func:`validate_label` is the one
gate every label passes, so a malformed VLM reply is rejected with the reason.
"""

from __future__ import annotations

import json
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from lime_sim.language.vlm import unfence

#: Closed set of motion types (from the relative pose, OpenCV start-camera frame).
MOTION_TYPES: tuple[str, ...] = (
    "stay",
    "move_forward",
    "move_backward",
    "strafe_left",
    "strafe_right",
    "move_up",
    "move_down",
    "turn_left",
    "turn_right",
    "tilt_up",
    "tilt_down",
    "orbit_left",
    "orbit_right",
    "compound",
)
INTENT_KINDS: tuple[str, ...] = ("find", "explore", "inspect", "navigate")
VISIBLE_KINDS: tuple[str, ...] = ("object", "furniture", "region", "structure")

MotionType = Literal[MOTION_TYPES]  # type: ignore[valid-type]
IntentKind = Literal[INTENT_KINDS]  # type: ignore[valid-type]


class LabelError(ValueError):
    """A label that does not follow the schema (the message says which field and why)."""


class _M(BaseModel):
    model_config = ConfigDict(extra="forbid", str_strip_whitespace=True)


class NewlyVisible(_M):
    item: str = Field(min_length=1)
    kind: Literal[VISIBLE_KINDS]  # type: ignore[valid-type]
    where_relative_to_current: str = Field(min_length=1)


class EnhancedView(_M):
    item: str = Field(min_length=1)
    change: str = Field(min_length=1)


class Intention(_M):
    text: str = Field(min_length=3)
    kind: IntentKind
    anchor: str = Field(min_length=1)


class PairLabel(_M):
    """One pair's label (the paper's schema)."""

    motion_type: MotionType
    info_gain_present: bool
    reason: str
    newly_visible: list[NewlyVisible]
    enhanced_views: list[EnhancedView]
    spatial_anchor: str
    caption_long: str
    caption_short: str
    intentions: list[Intention]
    quality_self_score: int = Field(ge=1, le=5)

    @field_validator("caption_short")
    @classmethod
    def _short(cls, v: str) -> str:
        if len(v.split()) > 30:
            raise ValueError(f"caption_short has {len(v.split())} words; at most 30")
        return v

    @model_validator(mode="after")
    def _gain(self) -> PairLabel:
        if self.info_gain_present and not self.intentions:
            raise ValueError("a pair with info_gain_present needs at least one intention")
        if self.info_gain_present and not self.caption_short:
            raise ValueError("a pair with info_gain_present needs a caption_short")
        return self


def validate_label(data: object) -> PairLabel:
    """A :class:`PairLabel` from a dict or a JSON string (fenced code blocks allowed); raises :class:`LabelError`."""
    if isinstance(data, PairLabel):
        return data
    if isinstance(data, (str, bytes)):
        text = data.decode() if isinstance(data, bytes) else data
        try:
            data = json.loads(unfence(text))
        except json.JSONDecodeError as e:
            raise LabelError(f"label is not valid JSON: {e}") from None
    if not isinstance(data, dict):
        raise LabelError(f"label must be a JSON object, got {type(data).__name__}")
    try:
        return PairLabel.model_validate(data)
    except ValidationError as e:
        msgs = "; ".join(f"{'.'.join(str(p) for p in err['loc']) or '<root>'}: {err['msg']}" for err in e.errors())
        raise LabelError(f"label does not follow the schema: {msgs}") from None


def label_json_schema() -> dict:
    """JSON Schema of :class:`PairLabel` (sent to the VLM and documented in the dataset README)."""
    return PairLabel.model_json_schema()
