"""Characterisation of real measurements: base frame by SVD, swing-twist, force tables, bad files."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from origami_haptics.experiments.characterisation import (
    fit_base_frame, force_table, poses_in_base, read_force_log, read_pose_log, swing_twist, PoseLog,
)


def _tracker_data(R_true, t_true, n=400, noise=2e-5, seed=0):
    """Simulated tracker view of commanded-x motion: 2 mm sine along base x, tracker misaligned by R_true, t_true."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 100.0
    base = np.column_stack([0.002 * np.sin(2 * np.pi * t), np.zeros(n), np.full(n, -0.0235)])
    base += rng.normal(0, noise, base.shape)
    tracker = base @ R_true.T + t_true
    corners = np.array([[0.02, 0.02, 0], [-0.02, 0.02, 0], [-0.02, -0.02, 0], [0.02, -0.02, 0]], float)
    corners = corners @ R_true.T + t_true + rng.normal(0, noise, (4, 3))
    return t, base, tracker, corners


def test_alignment_recovers_a_known_rotation():
    R_true = Rotation.from_euler("zyx", [37.0, -12.0, 8.0], degrees=True).as_matrix()
    t_true = np.array([0.1, -0.05, 0.3])
    _, base, tracker, corners = _tracker_data(R_true, t_true)
    frame = fit_base_frame(tracker, base_points=corners, commanded_x=0.002 * np.sin(2 * np.pi * np.arange(400) / 100.0))
    err = Rotation.from_matrix(frame.R.T @ R_true).magnitude()
    assert math.degrees(err) < 0.1
    back = frame.to_base(tracker)
    assert np.allclose(back[:, 0], base[:, 0], atol=2e-4)


def test_swing_twist_recovers_the_twist_under_swing():
    for twist in (-0.6, -0.1, 0.0, 0.25, 1.2):
        for swing_deg in (0.0, 5.0, 20.0):
            swing = Rotation.from_rotvec(np.radians(swing_deg) * np.array([1.0, 0.3, 0.0]) / np.hypot(1, 0.3))
            R = (swing * Rotation.from_rotvec([0, 0, twist])).as_matrix()
            assert swing_twist(R, [0, 0, 1]) == pytest.approx(twist, abs=1e-9)


def test_poses_in_base_give_the_twist(tmp_path):
    R_true = Rotation.from_euler("z", 25, degrees=True).as_matrix()
    t = np.arange(100) / 100
    th = np.radians(14) * np.sin(2 * np.pi * t)
    rot = np.array([R_true @ Rotation.from_rotvec([0, 0, a]).as_matrix() for a in th])
    log = PoseLog(t=t, position=np.tile([0, 0, -0.02], (100, 1)), rotation=rot)
    from origami_haptics.experiments.characterisation import BaseFrame

    poses = poses_in_base(log, BaseFrame(R=R_true, origin=np.zeros(3)))
    assert np.allclose(poses[:, 3], th - th[0], atol=1e-9)


def test_read_pose_log_variants(tmp_path):
    q = Rotation.from_euler("z", 10, degrees=True).as_quat()  # x, y, z, w
    f = tmp_path / "p.csv"
    f.write_text("time,x_mm,y_mm,z_mm,qw,qx,qy,qz\n" + "\n".join(
        f"{k / 100},{k},{0},{-23.5},{q[3]},{q[0]},{q[1]},{q[2]}" for k in range(5)) + "\n")
    log = read_pose_log(f)
    assert log.position[4, 0] == pytest.approx(0.004)
    f2 = tmp_path / "m.csv"
    R = Rotation.from_euler("z", 10, degrees=True).as_matrix().ravel()
    f2.write_text("t,x,y,z," + ",".join(f"r{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3)) + "\n"
                  + "\n".join(f"{k},0,0,-0.02," + ",".join(map(str, R)) for k in range(3)) + "\n")
    assert np.allclose(read_pose_log(f2).rotation[0], R.reshape(3, 3))


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("t,x,y\n0,1,2\n", "missing position columns"),
        ("x,y,z,qw,qx,qy,qz\n0,0,0,1,0,0,0\n", "no time column"),
        ("t,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n0,0,0,0,1,0,0,0\n", "row 3: duplicate time stamp"),
        ("t,x,y,z,qw,qx,qy,qz\n1,0,0,0,1,0,0,0\n0.5,0,0,0,1,0,0,0\n", "goes backward"),
        ("t,x,y,z,qw,qx,qy,qz\n0,0,nan,0,1,0,0,0\n", "row 2: NaN"),
        ("t,x,y,z,qw,qx,qy,qz\n0,12,0,-23,1,0,0,0\n", "implausible in metres"),
        ("t,x,y,z\n0,0,0,0\n", "missing orientation"),
    ],
)
def test_bad_pose_logs(tmp_path, text, fragment):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(ValueError, match=fragment):
        read_pose_log(f)


def _force_csv(tmp_path, peaks, torque_peaks, name="f.csv"):
    """A log with four pushes per direction: x+, x−, y+, y−, z+ then θ+, θ−."""
    rows, t = [], 0.0
    def push(axis, value):
        nonlocal t
        for s in np.concatenate([np.linspace(0, 1, 20), np.linspace(1, 0, 20), np.zeros(10)]):
            f = [0.0] * 6
            f[axis] = value * s
            rows.append([t] + f)
            t += 0.01
    for (axis, vals) in peaks:
        for v in vals:
            push(axis, v)
    for v in torque_peaks:
        push(5, v)
    p = tmp_path / name
    p.write_text("Time,Fx,Fy,Fz,Tx,Ty,Tz\n" + "\n".join(",".join(f"{c:.6f}" for c in r) for r in rows) + "\n")
    return p


def test_force_table_matches_a_hand_computation(tmp_path):
    xs = [1.0, 1.1, 0.95, 1.15]
    peaks = [(0, xs), (0, [-1.0, -1.05, -1.1, -1.07]), (1, [1.2, 1.3, 1.25, 1.25]), (1, [-1.6, -1.7, -1.55, -1.6]),
             (2, [1.4, 1.3, 1.5, 1.36])]
    tq = [0.005, 0.006, 0.007, 0.0045, -0.008, -0.0085, -0.0079, -0.0082]
    log = read_force_log(_force_csv(tmp_path, peaks, tq))
    table = force_table(log)
    assert table.mean["+x"] == pytest.approx(np.mean(xs), abs=1e-6)
    assert table.std["+x"] == pytest.approx(np.std(xs, ddof=1), abs=1e-6)
    assert table.mean["-y"] == pytest.approx(np.mean([1.6, 1.7, 1.55, 1.6]), abs=1e-6)
    assert table.mean["theta-"] == pytest.approx(-np.mean([0.008, 0.0085, 0.0079, 0.0082]), abs=1e-9)
    assert len(table.maxima["+z"]) == 4


def test_too_few_repetitions(tmp_path):
    log = read_force_log(_force_csv(tmp_path, [(0, [1.0])], [0.005], "few.csv"))
    with pytest.raises(ValueError, match=r"direction \+x: 1 repetition\(s\) found above 0.3, need 2"):
        force_table(log)


def test_pipeline_on_the_simulated_device_with_a_misaligned_tracker(model):
    # The simulated device moves in x then z; a tracker turned and shifted by a known transform records it with
    # noise. The pipeline must recover the frame and give the same gain as the true poses.
    from origami_haptics.experiments.frequency import Segment, frequency_response
    from origami_haptics.sim.closed_loop import tracking_response

    rate = model.controller.rate
    t = np.arange(0, 3.0, 1 / rate)
    neutral = np.array(model.limits.neutral_pose)
    traj = np.tile(neutral, (t.size, 1))
    cmd_x = np.where(t < 1.5, 0.002 * np.sin(2 * np.pi * 2 * t), 0.0)
    traj[:, 0] += cmd_x
    traj[:, 2] += np.where(t >= 1.5, 0.002 * np.sin(2 * np.pi * 2 * (t - 1.5)), 0.0)
    run = tracking_response(model, traj)
    R_true = Rotation.from_euler("zyx", [-50.0, 7.0, 15.0], degrees=True).as_matrix()
    t_true = np.array([0.2, 0.1, -0.4])
    rng = np.random.default_rng(1)
    meas = run.pose[:, :3] @ R_true.T + t_true + rng.normal(0, 2e-5, (t.size, 3))
    rot = np.array([R_true @ Rotation.from_rotvec([0, 0, a]).as_matrix() for a in run.pose[:, 3]])
    corners = np.array([[0.02, 0.02, 0], [-0.02, 0.02, 0], [-0.02, -0.02, 0], [0.02, -0.02, 0]]) @ R_true.T + t_true
    sel = t < 1.5
    frame = fit_base_frame(meas[sel], base_points=corners, commanded_x=cmd_x[sel])
    assert math.degrees(Rotation.from_matrix(frame.R.T @ R_true).magnitude()) < 0.1
    poses = poses_in_base(PoseLog(t=t, position=meas, rotation=rot), frame)
    seg = [Segment(2, 2.0, 2.0, 3.0)]
    # (the base origin is not known from the tracker alone; the sine fit removes the constant offset)
    ours = frequency_response(t, traj, poses, seg)
    truth = frequency_response(t, traj, run.pose, seg)
    assert ours.magnitude_db[2, 0] == pytest.approx(truth.magnitude_db[2, 0], abs=0.05)


def test_cli_force_table(tmp_path, capsys):
    from origami_haptics.cli.main import main

    peaks = [(0, [1.0, 1.1]), (0, [-1.0, -1.05]), (1, [1.2, 1.3]), (1, [-1.6, -1.7]), (2, [1.4, 1.3])]
    f = _force_csv(tmp_path, peaks, [0.005, 0.006, -0.008, -0.0085])
    assert main(["force-table", str(f), "--json"]) == 0
    import json

    data = json.loads(capsys.readouterr().out)
    assert data["+x"]["mean"] == pytest.approx(1.05, abs=1e-6) and data["theta-"]["mean"] == pytest.approx(-8.25, abs=1e-3)
    f.write_text("Time,Fx\n0,1\n")
    assert main(["force-table", str(f)]) == 1
