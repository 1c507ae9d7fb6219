"""The VLM labeller: the hindsight prompt with both images and the pose summary, sent to an
OpenAI-compatible ``/chat/completions`` endpoint; the reply is validated against the schema,
retried when invalid, and the pair dropped (``None``) after ``retries`` failures. Stdlib only.
"""

from __future__ import annotations

import json
import time
import urllib.error

import numpy as np

from lime_sim.data.labellers.base import LABELLERS, PairContext
from lime_sim.data.schema import INTENT_KINDS, MOTION_TYPES, LabelError, PairLabel, validate_label
from lime_sim.language.vlm import VLMConfig, png_data_url, post_chat

SYSTEM_PROMPT = f"""You label pairs of egocentric frames for learning intent-aware camera motion.
You see the FIRST image (current view), the SECOND image (a later view of the same walk) and a summary
of the camera motion between them in the OpenCV camera frame of the first image (x right, y down,
z forward). In hindsight, describe what the motion gains: what becomes visible, what is seen better,
and which intents a person could have had that this motion serves.
Answer with ONE JSON object and nothing else, with exactly these fields:
- "motion_type": one of {", ".join(MOTION_TYPES)}
- "info_gain_present": true if the second view shows something new or clearly better, else false
- "reason": one sentence explaining the motion
- "newly_visible": list of {{"item", "kind" (object|furniture|region|structure), "where_relative_to_current"}}
- "enhanced_views": list of {{"item", "change"}}
- "spatial_anchor": one sentence locating the main item relative to other things
- "caption_long": two or three sentences describing the gain
- "caption_short": at most 20 words: what the next view should reveal
- "intentions": list of {{"text", "kind" ({"|".join(INTENT_KINDS)}), "anchor"}}: varied, natural requests
- "quality_self_score": integer 1 to 5, your confidence in this label"""

USER_PROMPT = "Camera motion from the first to the second image: {pose_summary}\nReturn the JSON label."


@LABELLERS.register("vlm")
class VLMLabeller:
    """Labels any pair (simulated or external) through a chat endpoint; counts what it drops."""

    name = "vlm"

    def __init__(self, config: VLMConfig | None = None, **kw) -> None:
        self.config = config or VLMConfig(**kw)
        self.stats = {"requests": 0, "invalid": 0, "errors": 0, "dropped": 0, "ok": 0}

    def messages(self, ctx: PairContext) -> list[dict]:
        return [
            {"role": "system", "content": SYSTEM_PROMPT},
            {"role": "user", "content": [
                {"type": "text", "text": "FIRST image:"},
                {"type": "image_url", "image_url": {"url": png_data_url(ctx.rgb_start)}},
                {"type": "text", "text": "SECOND image:"},
                {"type": "image_url", "image_url": {"url": png_data_url(ctx.rgb_goal)}},
                {"type": "text", "text": USER_PROMPT.format(pose_summary=ctx.pose_summary)},
            ]},
        ]

    def _post(self, body: dict) -> dict:
        return post_chat(self.config, body)

    def label(self, ctx: PairContext, rng: np.random.Generator) -> PairLabel | None:
        c = self.config
        body = {"model": c.model, "messages": self.messages(ctx), "temperature": c.temperature,
                "response_format": {"type": "json_object"}}
        for attempt in range(c.retries + 1):
            self.stats["requests"] += 1
            try:
                reply = self._post(body)
                content = reply["choices"][0]["message"]["content"]
                lab = validate_label(content)
                self.stats["ok"] += 1
                return lab
            except LabelError as e:
                self.stats["invalid"] += 1
                ctx.extras.setdefault("vlm_errors", []).append(str(e))
            except (urllib.error.URLError, OSError, KeyError, IndexError, TypeError, json.JSONDecodeError) as e:
                self.stats["errors"] += 1
                ctx.extras.setdefault("vlm_errors", []).append(f"{type(e).__name__}: {e}")
            if attempt < c.retries:
                time.sleep(c.backoff_s * (attempt + 1))
        self.stats["dropped"] += 1
        return None
