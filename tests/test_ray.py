"""Ray scale-out: the same episodes on a local 2-CPU Ray instance equal the serial run."""

import os

import pytest

ray = pytest.importorskip("ray", reason="ray not installed (the [ray] extra): Ray scale-out tests skipped")

from lime_sim.tasks import Component, EpisodeConfig, RunConfig, StopConfig, run  # noqa: E402
from lime_sim.tasks.runs import comparable, read_episodes  # noqa: E402

SMALL = {"width": 160, "height": 90, "f": 75.0, "preview_width": 96}


@pytest.fixture(scope="module")
def local_ray():
    from lime_sim.tasks.ray_runner import init_ray, shutdown

    res = init_ray("local", num_cpus=2)
    yield res
    shutdown()


def test_ray_run_equals_serial_run(local_ray, tmp_path):
    assert local_ray.get("CPU") == 2
    ep = EpisodeConfig(renderer="tiny", camera=SMALL, stop=StopConfig(max_steps=2), n_samples=3,
                       recorders=[Component(name="steps")])
    rc = RunConfig(task="ray-test", seed=11, episodes=3, episode=ep)
    serial = run(rc, out=str(tmp_path / "serial"), quiet=True)
    on_ray = run(rc, out=str(tmp_path / "ray"), quiet=True, ray="auto")
    a = read_episodes(os.path.join(serial, "episodes.jsonl"))
    b = read_episodes(os.path.join(on_ray, "episodes.jsonl"))
    assert [r["episode_id"] for r in b] == [0, 1, 2]
    assert all(r["status"] == "ok" for r in b), [r["error"] for r in b]
    assert comparable(a) == comparable(b)
    assert os.path.exists(os.path.join(on_ray, "episodes", "ep_00002", "steps.jsonl"))  # workers wrote the folders
