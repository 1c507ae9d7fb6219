"""The optional VLM judge: asks an OpenAI-compatible ``/chat/completions`` endpoint whether a frame
satisfies the intent, and validates the reply.

The HTTP client and the image encoding are the VLM labeller's (:mod:`lime_sim.language.vlm`,
same :class:`~lime_sim.language.vlm.VLMConfig`: ``base_url``, ``model``, ``api_key`` (default
the ``OPENAI_API_KEY`` environment variable), ``timeout_s``, ``retries``, ``temperature``,
``backoff_s``). The model must answer with one JSON object ``{"success": bool, "reason": str}``; a
reply that is not that (no JSON, ``success`` not a boolean, an empty reason, an HTTP or network
error) is retried ``retries`` times, after which the verdict is ``undecided``, which never counts as
a success.

The prompts: the paper's judge prompts are not reproduced in this repository (``DESIGN.md`` only
says the adapter uses them), so :data:`SYSTEM_PROMPT` and :data:`FAMILY_CRITERIA` are written from
the benchmark's success definitions (the same ones the ground-truth judges implement): one system
prompt, one criterion per intent family. For exploration and perspective-shift the start view is
sent as well, because those intents are relative to it.

Ground truth stays the benchmark's judge; ``lime-sim evaluate --judge vlm`` runs this one alongside
(``benchmark_vlm`` in :mod:`lime_sim.tasks.benchmark.evaluate`) and reports how often they agree.
"""

from __future__ import annotations

import json
import time
import urllib.error
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lime_sim.language.vlm import VLMConfig, png_data_url, post_chat, unfence

SYSTEM_PROMPT = """You are the judge of an embodied camera-motion benchmark.
A person gave a request (the intent) to a camera that can move freely in a room. The camera moved and
now shows the CURRENT view. Decide from the images alone whether the CURRENT view satisfies the
request. Be strict: if the requested thing is not clearly visible in the CURRENT view, or you are unsure,
answer false.
Answer with ONE JSON object and nothing else, with exactly these fields:
- "success": true or false
- "reason": one short sentence explaining the verdict"""

#: What success means per intent family (the benchmark's definitions, phrased for a VLM).
FAMILY_CRITERIA = {
    "target_approaching": (
        "The request asks the camera to move close to a target object. Success only if the target named in "
        "the request is in the CURRENT view, recognisable, not mostly hidden by other things and not cut off by "
        "the image border, and the camera is close to it (about one metre away or nearer, the target filling a "
        "good part of the view)."
    ),
    "exploration": (
        "The request asks for something that is not (or not sufficiently) visible in the START view: behind a "
        "door, around a corner or in another part of the room. Success only if the requested thing is clearly "
        "visible in the CURRENT view."
    ),
    "perspective_shift": (
        "The request asks to see an object or region from another viewpoint: under it, behind it, from above, "
        "from its other side, or closer. Success only if the CURRENT view shows that object or region from the "
        "requested viewpoint, compared with the START view."
    ),
}

USER_PROMPT = 'Request: "{intent}"\nIntent family: {family}.\n{criterion}\nReturn the JSON verdict.'

UNDECIDED = "undecided"


class VerdictError(ValueError):
    """A judge reply that is not a valid ``{"success": bool, "reason": str}`` object."""


@dataclass
class Verdict:
    """``status`` is ``success``, ``fail`` or ``undecided`` (no valid reply after the retries)."""

    status: str
    reason: str = ""
    attempts: int = 0
    errors: list[str] = field(default_factory=list)

    @property
    def success(self) -> bool:
        return self.status == "success"

    def to_dict(self) -> dict:
        return {"status": self.status, "reason": self.reason, "attempts": self.attempts, "errors": list(self.errors)}


def parse_verdict(content: object) -> tuple[bool, str]:
    """``(success, reason)`` from a reply (a JSON string, fenced code blocks allowed); raises :class:`VerdictError`."""
    if not isinstance(content, str):
        raise VerdictError(f"reply content must be a string, got {type(content).__name__}")
    try:
        data = json.loads(unfence(content))
    except json.JSONDecodeError as e:
        raise VerdictError(f"verdict is not valid JSON: {e}") from None
    if not isinstance(data, dict):
        raise VerdictError(f"verdict must be a JSON object, got {type(data).__name__}")
    if "success" not in data or not isinstance(data["success"], bool):
        raise VerdictError(f"verdict needs a boolean 'success', got {data.get('success')!r}")
    reason = data.get("reason")
    if not isinstance(reason, str) or not reason.strip():
        raise VerdictError(f"verdict needs a non-empty string 'reason', got {reason!r}")
    return data["success"], reason.strip()


class VLMJudge:
    """Judges one frame against an intent through a chat endpoint; counts requests, invalid replies and errors."""

    def __init__(self, config: VLMConfig | None = None, **kw: Any) -> None:
        self.config = config or VLMConfig(**kw)
        self.stats = {"requests": 0, "invalid": 0, "errors": 0, "undecided": 0, "ok": 0}

    def messages(self, rgb: np.ndarray, intent: str, family: str, start_rgb: np.ndarray | None = None) -> list[dict]:
        if family not in FAMILY_CRITERIA:
            raise ValueError(f"unknown intent family {family!r} ({', '.join(FAMILY_CRITERIA)})")
        content: list[dict] = []
        if start_rgb is not None:
            content += [{"type": "text", "text": "START view:"},
                        {"type": "image_url", "image_url": {"url": png_data_url(start_rgb)}}]
        content += [{"type": "text", "text": "CURRENT view:"},
                    {"type": "image_url", "image_url": {"url": png_data_url(rgb)}},
                    {"type": "text", "text": USER_PROMPT.format(intent=intent, family=family.replace("_", "-"),
                                                                criterion=FAMILY_CRITERIA[family])}]
        return [{"role": "system", "content": SYSTEM_PROMPT}, {"role": "user", "content": content}]

    def judge(self, rgb: np.ndarray, intent: str, family: str, start_rgb: np.ndarray | None = None) -> Verdict:
        """The verdict on ``rgb``; ``undecided`` when no valid reply came after ``1 + retries`` attempts."""
        c = self.config
        body = {"model": c.model, "messages": self.messages(rgb, intent, family, start_rgb),
                "temperature": c.temperature, "response_format": {"type": "json_object"}}
        errors: list[str] = []
        for attempt in range(c.retries + 1):
            self.stats["requests"] += 1
            try:
                reply = post_chat(self.config, body)
                ok, reason = parse_verdict(reply["choices"][0]["message"]["content"])
                self.stats["ok"] += 1
                return Verdict("success" if ok else "fail", reason, attempt + 1, errors)
            except VerdictError as e:
                self.stats["invalid"] += 1
                errors.append(str(e))
            except (urllib.error.URLError, OSError, KeyError, IndexError, TypeError, ValueError) as e:
                self.stats["errors"] += 1
                errors.append(f"{type(e).__name__}: {e}")
            if attempt < c.retries:
                time.sleep(c.backoff_s * (attempt + 1))
        self.stats["undecided"] += 1
        return Verdict(UNDECIDED, "no valid verdict: " + (errors[-1] if errors else "no reply"), c.retries + 1, errors)
