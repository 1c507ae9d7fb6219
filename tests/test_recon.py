import os

import numpy as np
import pytest
import trimesh

from lime_sim.geometry import Intrinsics, look_at
from lime_sim.recon import (
    FusionConfig,
    TSDFFusion,
    crop_box,
    exterior_surface_points,
    instance_gt_points,
    read_point_cloud,
    recon_metrics,
    write_mesh,
    write_point_cloud,
)
from lime_sim.world import build_scene, make_backend, parse_scene

ROOM = {"name": "r", "footprint": [0, 0, 5, 4], "height": 2.6}


@pytest.fixture(scope="module")
def box_world():
    scene = build_scene(parse_scene({"name": "t", "rooms": [ROOM], "objects": [
        {"name": "box", "category": "box", "color": "brown", "position": [2.5, 2.0], "yaw": 20}]}))
    be = make_backend("pybullet")
    be.load_scene(scene)
    yield scene, be
    be.close()


def _scan(scene, be, inst, n_views, cfg):
    intr = Intrinsics.from_focal(320, 180, 150.0)
    c = inst.center
    fu = TSDFFusion(cfg)
    for a in np.linspace(0, 2 * np.pi, n_views, endpoint=False):
        for el in (0.25, 0.7):
            T = look_at(c + np.array([0.8 * np.cos(a), 0.8 * np.sin(a), el]), c)
            f = be.render(intr, T)
            fu.integrate(f.rgb, f.depth, intr.K, T, mask=(f.seg == inst.id) | (f.seg < 0))
    return fu


def test_fusion_recovers_box_faces_within_a_voxel(box_world):
    scene, be = box_world
    inst = scene.by_name("box")
    cfg = FusionConfig(voxel_size=0.01)
    fu = _scan(scene, be, inst, 8, cfg)
    pts, cols = fu.point_cloud(crop_box(inst.aabb))
    assert len(pts) > 1000 and cols.shape == pts.shape
    gt = instance_gt_points(inst, 20000)
    m = recon_metrics(pts, gt, taus=(cfg.voxel_size, 2 * cfg.voxel_size))
    assert m.accuracy[0] > 0.95  # reconstructed points lie within one voxel of the true faces
    assert m.coverage[1] > 0.95  # and every visible face is recovered
    # independent check: distance to the analytic box surface, in the box frame
    Tinv = np.linalg.inv(inst.T_world_obj)
    local = pts @ Tinv[:3, :3].T + Tinv[:3, 3]
    half = np.array(inst.size) / 2
    local[:, 2] -= half[2]
    d_out = np.linalg.norm(np.maximum(np.abs(local) - half, 0), axis=1)
    d_in = np.minimum(np.max(np.abs(local) - half, axis=1), 0)
    sdf = d_out + d_in
    assert np.percentile(np.abs(sdf), 95) < cfg.voxel_size
    # colour: brown, not the floor
    assert np.abs(np.median(cols, axis=0) - np.array([0.45, 0.28, 0.15])).max() < 0.2


def test_coverage_perfect_vs_partial(box_world):
    scene, be = box_world
    inst = scene.by_name("box")
    gt = instance_gt_points(inst, 20000, seed=0)
    perfect = instance_gt_points(inst, 40000, seed=1)
    assert recon_metrics(perfect, gt, (0.01,)).coverage[0] > 0.99
    cfg = FusionConfig(voxel_size=0.01)
    fu = _scan(scene, be, inst, 1, cfg)  # one azimuth only: the far faces stay unseen
    part, _ = fu.point_cloud(crop_box(inst.aabb))
    full, _ = _scan(scene, be, inst, 8, cfg).point_cloud(crop_box(inst.aabb))
    c_part = recon_metrics(part, gt, (0.02,)).coverage[0]
    c_full = recon_metrics(full, gt, (0.02,)).coverage[0]
    assert c_part < c_full - 0.15


def test_exterior_points_skip_buried_faces():
    a = trimesh.creation.box(extents=(1, 1, 1))
    b = trimesh.creation.box(extents=(1, 1, 1))
    b.apply_translation([0.5, 0, 0])
    pts = exterior_surface_points([a, b], 20000)
    # nothing strictly inside the union, and nothing on the buried faces x = 0 (of b) or x = 0.5 (of a)
    inside = (pts[:, 0] > -0.49) & (pts[:, 0] < 0.99) & (np.abs(pts[:, 1]) < 0.49) & (np.abs(pts[:, 2]) < 0.49)
    assert not inside.any()
    assert len(pts) > 15000


def test_export_round_trips(tmp_path):
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(1234, 3))
    cols = rng.random((1234, 3))
    p = write_point_cloud(str(tmp_path / "c.ply"), pts, cols)
    back, bc = read_point_cloud(p)
    assert len(back) == 1234 and np.allclose(back, pts) and np.allclose(bc, cols, atol=1 / 255)
    tm = trimesh.load(p)
    assert len(tm.vertices) == 1234
    q = write_point_cloud(str(tmp_path / "c.pcd"), pts, cols)
    assert len(read_point_cloud(q)[0]) == 1234
    box = trimesh.creation.box()
    for ext in ("ply", "obj"):
        path = write_mesh(str(tmp_path / f"m.{ext}"), box.vertices, box.faces)
        assert len(trimesh.load(path, force="mesh").faces) == len(box.faces)
    with pytest.raises(ValueError, match="ply/pcd"):
        write_point_cloud(str(tmp_path / "c.xyz"), pts)


def test_export_path_matches_the_format(tmp_path):
    from lime_sim.recon.export import ExportPathError, export_path

    d = str(tmp_path)
    assert export_path("ply", None, d) == os.path.join(d, "export.ply")
    assert export_path("pcd", None, d) == os.path.join(d, "export.pcd")
    assert export_path("mesh", None, d) == os.path.join(d, "export_mesh.ply")
    assert export_path("pcd", "out/cloud", d) == "out/cloud.pcd"  # a missing extension is added
    assert export_path("mesh", "m.OBJ", d) == "m.OBJ"
    for fmt, out in (("pcd", "a.ply"), ("ply", "x.xyz"), ("ply", "m.obj"), ("mesh", "c.pcd")):
        with pytest.raises(ExportPathError, match="ends in"):
            export_path(fmt, out, d)
    with pytest.raises(ExportPathError, match="unknown format"):
        export_path("xyz", None, d)


def test_fusion_config_validation():
    with pytest.raises(ValueError, match="voxel_size"):
        FusionConfig(voxel_size=5.0)
    assert FusionConfig.for_object(0.3).voxel_size == pytest.approx(0.004)
    assert FusionConfig.for_object(2.0).voxel_size == pytest.approx(0.02)


def test_empty_frames_are_skipped():
    fu = TSDFFusion()
    fu.integrate(np.zeros((10, 10, 3), np.uint8), np.zeros((10, 10), np.float32), np.eye(3), np.eye(4))
    assert fu.n_frames == 0 and fu.skipped == 1
    assert len(fu.point_cloud()[0]) == 0
