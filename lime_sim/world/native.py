"""Native output of simulators kept out of stdout (PyBullet's C code prints to file descriptor 1)."""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator


@contextlib.contextmanager
def native_quiet() -> Iterator[None]:
    """Keep PyBullet's native chatter (build time, ``EGL device choice``, ``GL_VENDOR=...``, ``Destroy EGL OpenGL
    window.``) out of stdout: the C library prints it to file descriptor 1, between progress bars and results.
    ``LIME_SIM_VERBOSE=1`` (``lime-sim --verbose``) lets it through."""
    if os.environ.get("LIME_SIM_VERBOSE"):
        yield
        return
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # a captured stdout without a descriptor: nothing native to hide
        yield
        return
    import ctypes

    libc = ctypes.CDLL(None)
    sys.stdout.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
        try:
            yield
        finally:
            libc.fflush(None)
            os.dup2(saved, fd)
    finally:
        os.close(saved)
