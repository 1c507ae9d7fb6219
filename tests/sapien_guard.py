"""Shared guard for the SAPIEN tests: skip with the reason printed, never silently.

pytest shows skip reasons only with ``-rs``; so the reason is also raised as a warning, which the
default summary always prints."""

from __future__ import annotations

import warnings

import pytest


def sapien_skip_reason() -> str | None:
    try:
        from lime_sim.world.sapien_backend import vulkan_status
    except ImportError as e:
        return f"sapien is not installed ({e}); scripts/setup.sh installs the [sapien] extra"
    return vulkan_status()


REASON = sapien_skip_reason()
if REASON is not None:
    warnings.warn(f"SAPIEN tests skipped: {REASON}", UserWarning, stacklevel=1)

requires_sapien = pytest.mark.skipif(REASON is not None, reason=f"SAPIEN unavailable: {REASON}")
