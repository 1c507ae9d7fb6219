"""What a checkpoint is, in one small dict: its folder name, version and weights' sha256 (read from config.json)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def checkpoint_summary(path: str | None) -> dict[str, Any]:
    """``{"name", "version", "sha256", "path"}`` of a checkpoint folder (``None``: the shipped default).

    ``version`` is the one recorded in the checkpoint's provenance (``provenance.version``), else ``unversioned``;
    an unreadable folder gives ``{"name", "path", "error"}`` instead of raising (the policy reports the error when it
    loads)."""
    from lime_sim.policy.lime import DEFAULT_CHECKPOINT

    p = Path(path) if path else DEFAULT_CHECKPOINT
    name = p.name if path else f"{p.name} (shipped default)"
    try:
        meta = json.loads((p / "config.json").read_text())
        prov = meta.get("provenance") or {}
        return {"name": name, "version": str(prov.get("version", "unversioned")),
                "sha256": str(meta.get("weights_sha256", "")), "path": str(path or p.name)}
    except (OSError, ValueError, AttributeError) as e:
        return {"name": name, "path": str(path or p), "error": f"unreadable: {type(e).__name__}"}
