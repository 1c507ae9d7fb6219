"""Ray scale-out: the same episodes on a local 2-CPU Ray instance equal the serial run and the process pool's."""

import os
import warnings

import pytest

try:
    import ray  # noqa: F401
except ImportError as e:  # skip with the reason printed (a warning: the default summary shows it), never silently
    _why = f"Ray scale-out tests skipped: ray is not installed ({e}); scripts/setup.sh installs the [ray] extra"
    warnings.warn(_why, UserWarning, stacklevel=1)
    pytest.skip(_why, allow_module_level=True)

from lime_sim.tasks import Component, EpisodeConfig, RunConfig, StopConfig, run
from lime_sim.tasks.runs import comparable, read_episodes

SMALL = {"width": 160, "height": 90, "f": 75.0, "preview_width": 96}


@pytest.fixture(scope="module")
def local_ray():
    from lime_sim.tasks.ray_runner import init_ray, shutdown

    res = init_ray("local", num_cpus=2)
    yield res
    shutdown()


def test_serial_workers_and_ray_give_the_same_records(local_ray, tmp_path):
    """The same seed gives the same episodes whichever way they run: serially (this process, whose torch would use
    every core), in 2 worker processes and as Ray tasks. LIME drives them, so float reductions are in play: a serial
    run with another torch thread count than the workers' ends with other poses (costs 15.320 against 15.300)."""
    import torch

    assert local_ray.get("CPU") == 2
    ep = EpisodeConfig(renderer="tiny", camera=SMALL, stop=StopConfig(max_steps=2), n_samples=3,
                       policy=Component(name="lime"), recorders=[Component(name="steps")])
    rc = RunConfig(task="ray-test", seed=3, episodes=2, episode=ep)
    threads = torch.get_num_threads()
    torch.set_num_threads(2)  # what a 2-core machine's torch starts with; the run must not depend on it
    try:
        serial = run(rc, out=str(tmp_path / "serial"), quiet=True)
        assert torch.get_num_threads() == 2  # the caller's setting back after the run
    finally:
        torch.set_num_threads(threads)
    pool = run(rc, out=str(tmp_path / "pool"), quiet=True, workers=2)
    on_ray = run(rc, out=str(tmp_path / "ray"), quiet=True, ray="auto")
    a, p, b = (read_episodes(os.path.join(d, "episodes.jsonl")) for d in (serial, pool, on_ray))
    assert [r["episode_id"] for r in b] == [0, 1]
    assert all(r["status"] == "ok" for r in a + p + b), [r["error"] for r in a + p + b]
    assert comparable(a) == comparable(p) == comparable(b)
    assert os.path.exists(os.path.join(on_ray, "episodes", "ep_00001", "steps.jsonl"))  # workers wrote the folders


def test_kill_9_of_a_ray_parent_leaves_no_ray_process_behind(tmp_path):
    """A driver that started its own local Ray instance is killed with SIGKILL: its watchdog takes the GCS,
    raylet, agents and workers down with it (without it, ray::DashboardAgent and ray::RuntimeEnvAgent stay)."""
    import signal
    import subprocess
    import sys
    import time

    import psutil

    ready = tmp_path / "ready"
    code = ("import sys, time\n"
            "from lime_sim.tasks.ray_runner import init_ray\n"
            "init_ray('local', num_cpus=1)\n"
            f"open({str(ready)!r}, 'w').write('ok')\n"
            "time.sleep(600)\n")
    child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        t0 = time.time()
        while not ready.exists():
            assert child.poll() is None, "the driver died before Ray was up"
            assert time.time() - t0 < 120, "Ray did not start within 120 s"
            time.sleep(0.2)
        time.sleep(1.5)  # let the watchdog take a snapshot with the agents in it
        kids = psutil.Process(child.pid).children(recursive=True)
        ray_kids = [p for p in kids if "reaper" not in " ".join(p.cmdline())]
        names = {p.name() for p in ray_kids}
        assert any("raylet" in n for n in names), names  # the test sees a real local instance
        os.kill(child.pid, signal.SIGKILL)
        child.wait(10)
        t0 = time.time()
        alive = ray_kids
        while time.time() - t0 < 30:
            alive = [p for p in ray_kids if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]
            if not alive:
                break
            time.sleep(0.5)
        assert not alive, f"left behind: {[(p.pid, p.name()) for p in alive]}"
    finally:
        if child.poll() is None:
            child.kill()
