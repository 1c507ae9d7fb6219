"""LIME checkpoints: ``model.safetensors`` (weights) + ``config.json`` (everything else). No pickle.

``config.json``::

    {"format": "lime_sim.checkpoint/1",
     "architecture": {"type": "LimeModel", "backbone": {"type": "small", "config": {...},
                      "tokenizer": {...}}, "head": {...}, "model": {...}},
     "normalization": {"mean": [9 floats], "std": [9 floats]},
     "provenance": {"data": ..., "commit": ..., "steps": ..., ...},
     "tensors": {name: shape, ...}, "weights_sha256": "..."}

Loading rebuilds the model from ``architecture``, then checks the weight file's hash and that its
tensor names and shapes match the model exactly; any difference is listed in the error.
"""

from __future__ import annotations

import hashlib
import json
import math
import subprocess
from pathlib import Path
from typing import Any

FORMAT = "lime_sim.checkpoint/1"
CONFIG_NAME = "config.json"
WEIGHTS_NAME = "model.safetensors"


class CheckpointError(ValueError):
    """A checkpoint that is missing, corrupted or does not match the model it describes."""


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def git_commit() -> str | None:
    """The current commit of the repository this package lives in, if any (for provenance)."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent, capture_output=True, text=True, timeout=5
        )
    except (OSError, subprocess.SubprocessError):
        return None
    if out.returncode != 0:
        return None
    return out.stdout.strip() or None


def save_checkpoint(model: Any, directory: str | Path, provenance: dict | None = None) -> Path:
    """Write ``model`` (a :class:`~lime_sim.policy.model.LimeModel`) to ``directory``; returns it."""
    from safetensors.torch import save_file

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu().contiguous() for k, v in model.checkpoint_state().items()}
    save_file(state, str(d / WEIGHTS_NAME), metadata={"format": FORMAT})
    prov = {"commit": git_commit(), **(provenance or {})}
    meta = {
        "format": FORMAT,
        "architecture": model.architecture(),
        "normalization": {"mean": model.normalization.mean, "std": model.normalization.std},
        "provenance": prov,
        "tensors": {k: list(v.shape) for k, v in state.items()},
        "weights_sha256": _sha256(d / WEIGHTS_NAME),
    }
    (d / CONFIG_NAME).write_text(json.dumps(meta, indent=1))
    return d


def read_config(directory: str | Path) -> dict:
    """The checkpoint's JSON, validated for its format; raises :class:`CheckpointError`."""
    d = Path(directory)
    cfg_path = d / CONFIG_NAME
    if not d.is_dir():
        raise CheckpointError(f"checkpoint directory {d} does not exist")
    if not cfg_path.is_file():
        raise CheckpointError(f"checkpoint {d} has no {CONFIG_NAME}")
    try:
        meta = json.loads(cfg_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise CheckpointError(f"checkpoint {cfg_path} is not valid JSON (corrupted?): {e}") from e
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        got = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise CheckpointError(f"checkpoint {cfg_path}: format {got!r}, expected {FORMAT!r}")
    for key in ("architecture", "normalization", "tensors"):
        if key not in meta:
            raise CheckpointError(f"checkpoint {cfg_path} lacks the {key!r} entry")
        if not isinstance(meta[key], dict):
            raise CheckpointError(f"checkpoint {cfg_path}: {key!r} must be a JSON object, got "
                                  f"{'null' if meta[key] is None else type(meta[key]).__name__}")
    for name, shape in meta["tensors"].items():
        if not (isinstance(shape, list) and all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in shape)):
            raise CheckpointError(f"checkpoint {cfg_path}: tensors.{name} must be a shape (a list of sizes), got {shape!r}")
    return meta


def load_checkpoint(directory: str | Path) -> Any:
    """Rebuild and load a :class:`~lime_sim.policy.model.LimeModel` (eval mode) from ``directory``."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    from lime_sim.policy.model import LimeModel, Normalization

    d = Path(directory)
    meta = read_config(d)
    w_path = d / WEIGHTS_NAME
    if not w_path.is_file():
        raise CheckpointError(f"checkpoint {d} has no {WEIGHTS_NAME}")
    want_hash = meta.get("weights_sha256")
    if want_hash and _sha256(w_path) != want_hash:
        raise CheckpointError(
            f"checkpoint weights {w_path} are corrupted: sha256 differs from the one recorded in {CONFIG_NAME}"
        )
    try:
        state = load_file(str(w_path))
    except (SafetensorError, OSError, ValueError) as e:
        raise CheckpointError(f"checkpoint weights {w_path} cannot be read (corrupted?): {e}") from e
    try:
        model = LimeModel.from_architecture(meta["architecture"], Normalization(**meta["normalization"]))
    except (KeyError, TypeError, ValueError, AttributeError) as e:
        raise CheckpointError(f"checkpoint {d}: cannot build the model from its architecture: {e}") from e
    expected = {k: tuple(v.shape) for k, v in model.checkpoint_state().items()}
    got = {k: tuple(v.shape) for k, v in state.items()}
    recorded = {k: tuple(v) for k, v in meta["tensors"].items()}
    problems = mismatch_report(expected, got, "weights file")
    if recorded != got:
        problems += mismatch_report(recorded, got, f"weights file vs {CONFIG_NAME} 'tensors'")
    if problems:
        raise CheckpointError(f"checkpoint {d} does not match its architecture:\n  " + "\n  ".join(problems))
    # names and shapes were checked above against exactly the tensors a checkpoint stores; the rest
    # (frozen base weights of a large backbone) came from the backbone's own files
    result = model.load_state_dict(state, strict=False)
    assert not result.unexpected_keys
    model.eval()
    model.provenance = meta.get("provenance", {})
    return model


def interpolate_checkpoints(a: str | Path, b: str | Path, alpha: float, out: str | Path) -> Path:
    """Weight-space interpolation of two checkpoints of one architecture: ``(1 − alpha)·A + alpha·B``, tensor by
    tensor, written to ``out`` (the robust fine-tuning of Wortsman et al., "WiSE-FT", CVPR 2022: B fine-tuned from A
    keeps more of A's skills at an intermediate ``alpha``). A and B must share architecture (tokenizer included),
    sampling settings and pose normalisation; the provenance records both parents with their weights' sha256,
    ``alpha`` and B's own provenance. Raises :class:`CheckpointError` otherwise."""
    import torch

    if not 0.0 <= alpha <= 1.0 or not math.isfinite(alpha):
        raise CheckpointError(f"alpha must be in [0, 1], got {alpha}")
    ca, cb = read_config(a), read_config(b)
    for key in ("architecture", "normalization", "tensors"):
        if ca[key] != cb[key]:
            raise CheckpointError(f"{a} and {b} differ in {key!r}: only checkpoints of one architecture, sampler and "
                                  "normalisation (one fine-tuned from the other) interpolate")
    ma, mb = load_checkpoint(a), load_checkpoint(b)
    sa, sb = ma.checkpoint_state(), mb.checkpoint_state()
    mixed = {k: (sa[k].double() * (1.0 - alpha) + sb[k].double() * alpha).to(sa[k].dtype)
             if sa[k].is_floating_point() else sa[k] for k in sa}
    with torch.no_grad():
        result = ma.load_state_dict(mixed, strict=False)
    assert not result.unexpected_keys
    prov = dict(cb.get("provenance") or {})
    prov.pop("commit", None)
    prov["interpolation"] = {"a": str(a), "a_sha256": ca.get("weights_sha256"), "b": str(b),
                             "b_sha256": cb.get("weights_sha256"), "alpha": float(alpha)}
    return save_checkpoint(ma, out, provenance=prov)


def verify_checkpoint(directory: str | Path) -> dict:
    """Load a checkpoint exactly as the policy would and check that every weight is finite; its config.json.

    The up-front check of the commands that name checkpoints (``run``, ``evaluate``, ``serve``): a truncated,
    corrupted, wrongly shaped or badly configured checkpoint, or one whose weights hold NaN or infinity (every
    sample it proposed would be refused), raises :class:`CheckpointError` before any work starts."""
    import torch

    try:
        model = load_checkpoint(directory)
    except OSError as e:
        raise CheckpointError(f"checkpoint {directory} cannot be read: {e}") from e
    bad = [k for k, v in model.checkpoint_state().items() if v.is_floating_point() and not bool(torch.isfinite(v).all())]
    if bad:
        shown = ", ".join(repr(k) for k in bad[:3]) + (f" and {len(bad) - 3} more" if len(bad) > 3 else "")
        raise CheckpointError(f"checkpoint {directory}: weights {shown} hold NaN or infinite values")
    return read_config(directory)


def mismatch_report(expected: dict[str, tuple], got: dict[str, tuple], what: str) -> list[str]:
    """Lines naming every missing, unexpected and differently shaped tensor."""
    lines = []
    for k in sorted(set(expected) - set(got)):
        lines.append(f"{what}: missing tensor {k!r} (expected shape {list(expected[k])})")
    for k in sorted(set(got) - set(expected)):
        lines.append(f"{what}: unexpected tensor {k!r} (shape {list(got[k])})")
    for k in sorted(set(expected) & set(got)):
        if expected[k] != got[k]:
            lines.append(f"{what}: tensor {k!r} has shape {list(got[k])}, expected {list(expected[k])}")
    return lines
