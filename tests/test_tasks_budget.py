import numpy as np
import pytest

from lime_sim.geometry.se3 import camera_pose, make_T, rot_z
from lime_sim.tasks.budget import BudgetMeter, trajectory_costs


def T(x=0.0, y=0.0, z=0.0, yaw_deg=0.0):
    return make_T(rot_z(np.deg2rad(yaw_deg)), [x, y, z])


def test_pure_translation():
    (c, cum, ok), = trajectory_costs([T(), T(x=0.5)])
    assert c == pytest.approx(5.0) and cum == pytest.approx(5.0) and ok


def test_pure_rotation():
    (c, _, _), = trajectory_costs([T(), T(yaw_deg=30)])
    assert c == pytest.approx(3.0)


def test_mixed_takes_the_max():
    # 0.2 m → 2 units, 45° → 4.5 units: the cost is the larger
    (c, _, _), = trajectory_costs([T(), T(x=0.2, yaw_deg=45)])
    assert c == pytest.approx(4.5)
    (c, _, _), = trajectory_costs([T(), T(y=0.9, yaw_deg=20)])
    assert c == pytest.approx(9.0)


def test_over_budget_frame_recorded_but_not_eligible():
    traj = [T(x=float(k)) for k in range(8)]  # seven 1 m moves, 10 units each
    costs = trajectory_costs(traj)
    cums = [c[1] for c in costs]
    assert cums == pytest.approx([10, 20, 30, 40, 50, 60, 70])
    assert [c[2] for c in costs] == [True] * 6 + [False]  # exactly 60 is still within the budget


def test_meter_exhausted_and_camera_poses():
    m = BudgetMeter(budget=10.0)
    a = camera_pose([0, 0, 1.5], yaw=0.0)
    b = camera_pose([0, 0, 1.5], yaw=np.deg2rad(100))
    c, _, ok = m.charge(a, b)
    assert c == pytest.approx(10.0) and ok and m.exhausted
    m.charge(b, a)
    assert not m.eligible
