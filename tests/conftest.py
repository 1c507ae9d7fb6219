import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="session")
def studio_scene():
    from lime_sim.world.catalog import load_scene

    return load_scene(os.path.join(REPO, "scenes", "studio.yaml"))


@pytest.fixture(scope="session")
def studio_backend(studio_scene):
    from lime_sim.world.backend import make_backend

    be = make_backend("pybullet")
    be.load_scene(studio_scene)
    yield be
    be.close()
