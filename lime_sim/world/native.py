"""Native output of simulators kept out of the terminal (PyBullet's C code prints to file descriptors 1 and 2)."""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator


@contextlib.contextmanager
def native_quiet() -> Iterator[None]:
    """Keep PyBullet's native chatter (``pybullet build time``, ``EGL device choice``, ``GL_VENDOR=...``, ``Destroy
    EGL OpenGL window.``) out of the terminal: the C library prints it to file descriptors 1 and 2 (the build line and
    the EGL device on stderr), between progress bars and results. Only native calls run inside (an import, a plugin's
    load and unload); a Python exception raised inside still propagates. ``LIME_SIM_VERBOSE=1`` (``lime-sim
    --verbose``) lets it through."""
    if os.environ.get("LIME_SIM_VERBOSE"):
        yield
        return
    fds = []
    for stream in (sys.stdout, sys.stderr):
        try:
            fds.append(stream.fileno())
        except (AttributeError, OSError, ValueError):  # a captured stream without a descriptor: nothing native to hide
            continue
    if not fds:
        yield
        return
    import ctypes

    libc = ctypes.CDLL(None)
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    saved = [os.dup(fd) for fd in fds]
    try:
        with open(os.devnull, "w") as null:
            for fd in fds:
                os.dup2(null.fileno(), fd)
        try:
            yield
        finally:
            libc.fflush(None)
            for fd, keep in zip(fds, saved, strict=True):
                os.dup2(keep, fd)
    finally:
        for keep in saved:
            os.close(keep)
