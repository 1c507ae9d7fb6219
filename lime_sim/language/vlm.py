"""The chat endpoint of a vision-language model: an OpenAI-compatible ``/chat/completions`` server.

Its config (:class:`VLMConfig`), one request (:func:`post_chat`), images as data URLs (:func:`png_data_url`) and
the JSON body of a fenced reply (:func:`unfence`). The VLM labeller (:mod:`lime_sim.data.labellers.vlm`) and the
VLM judge (:mod:`lime_sim.tasks.benchmark.vlm_judge`) both talk through it. Stdlib only (PIL for the images).
"""

from __future__ import annotations

import base64
import io
import json
import os
import re
import urllib.request
from dataclasses import dataclass

import numpy as np


@dataclass
class VLMConfig:
    """Endpoint and behaviour; ``api_key`` defaults to the ``OPENAI_API_KEY`` environment variable."""

    base_url: str = "http://localhost:8000/v1"
    model: str = "qwen3-vl"
    api_key: str | None = None
    timeout_s: float = 60.0
    retries: int = 2  # extra attempts after an invalid or failed reply
    temperature: float = 0.2
    backoff_s: float = 0.5


def png_data_url(rgb: np.ndarray) -> str:
    """An RGB image as a ``data:`` URL (JPEG, quality 90) for an ``image_url`` message part."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.asarray(rgb, dtype=np.uint8)).save(buf, format="JPEG", quality=90)
    return "data:image/jpeg;base64," + base64.b64encode(buf.getvalue()).decode()


def post_chat(config: VLMConfig, body: dict) -> dict:
    """POST ``body`` to ``config.base_url``/chat/completions; the decoded JSON reply (network errors raise)."""
    key = config.api_key or os.environ.get("OPENAI_API_KEY", "")
    req = urllib.request.Request(
        config.base_url.rstrip("/") + "/chat/completions", data=json.dumps(body).encode(), method="POST",
        headers={"Content-Type": "application/json", **({"Authorization": f"Bearer {key}"} if key else {})},
    )
    with urllib.request.urlopen(req, timeout=config.timeout_s) as r:
        return json.loads(r.read().decode())


def unfence(text: str) -> str:
    """A model reply's JSON: the body of a ```json fenced block when there is one, else the text."""
    m = re.search(r"```(?:json)?\s*(.*?)```", text, re.S)
    return (m.group(1) if m else text).strip()


__all__ = ["VLMConfig", "png_data_url", "post_chat", "unfence"]
