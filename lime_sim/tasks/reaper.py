"""A watchdog that takes a process's helpers down with it, even after ``kill -9``.

A local Ray instance started by ``ray.init`` runs as children of the driver (GCS, raylet, monitors) and
grandchildren (``ray::DashboardAgent``, ``ray::RuntimeEnvAgent``, ``ray::IDLE`` workers). When the driver is
killed with SIGKILL it cannot clean up, and the agents survive it, re-parented to init. The reaper is a small
separate process (``python -m lime_sim.tasks.reaper PID``) that keeps a snapshot of PID's descendants and, once
PID is gone, kills every process of the last snapshot that still runs (matched by pid *and* start time, so a
re-used pid is never hit), and their descendants. It ignores SIGINT/SIGTERM sent to the group, so a Ctrl-C'd
run still gets cleaned; it exits on its own once its parent is gone.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

POLL_S = 0.5


def _snapshot(parent: int, me: int) -> dict[int, float]:
    import psutil

    try:
        kids = psutil.Process(parent).children(recursive=True)
    except psutil.Error:
        return {}
    out = {}
    for p in kids:
        if p.pid == me:
            continue
        try:
            out[p.pid] = p.create_time()
        except psutil.Error:
            pass
    return out


def _kill(snapshot: dict[int, float]) -> int:
    """SIGKILL every still-running process of ``snapshot`` (same pid and start time) and its descendants."""
    import psutil

    victims: list = []
    for pid, created in snapshot.items():
        try:
            p = psutil.Process(pid)
            if abs(p.create_time() - created) > 1e-3:
                continue  # the pid was re-used by an unrelated process
            victims.append(p)
            victims.extend(p.children(recursive=True))
        except psutil.Error:
            continue
    n = 0
    for p in victims:
        try:
            p.kill()
            n += 1
        except psutil.Error:
            pass
    return n


def watch(parent: int, poll_s: float = POLL_S) -> int:
    """Block until ``parent`` dies, then kill what it left behind; returns how many processes were killed."""
    import psutil

    me = os.getpid()
    try:
        parent_created = psutil.Process(parent).create_time()
    except psutil.Error:
        return 0
    last: dict[int, float] = {}
    while True:
        try:
            alive = psutil.Process(parent).create_time() == parent_created and psutil.Process(parent).status() != psutil.STATUS_ZOMBIE
        except psutil.Error:
            alive = False
        if not alive:
            return _kill(last)
        last = _snapshot(parent, me) or last
        time.sleep(poll_s)


def start_reaper(parent: int | None = None) -> subprocess.Popen | None:
    """Start the watchdog for ``parent`` (default: this process). None when psutil is missing."""
    try:
        import psutil  # noqa: F401
    except ImportError:  # pragma: no cover - psutil comes with the [ray] extra
        return None
    pid = os.getpid() if parent is None else int(parent)
    return subprocess.Popen([sys.executable, "-m", "lime_sim.tasks.reaper", str(pid)], stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True, close_fds=True)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1 or not args[0].isdigit():
        print("usage: python -m lime_sim.tasks.reaper PID", file=sys.stderr)
        return 2
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    watch(int(args[0]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
