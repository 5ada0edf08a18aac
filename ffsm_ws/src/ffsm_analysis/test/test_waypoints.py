"""Waypoint trajectories: SE(3) cubic Hermite interpolation, validation, tracking and MLCC."""

import numpy as np
import pinocchio as pin
import pytest

from ffsm_analysis.capacity.mlcc import evaluate_mlcc
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.motion.trajectory import CartesianPath, EeTrajectory, TaskError
from ffsm_analysis.scenario.config import load_scenario, parse_trajectory
from ffsm_analysis.scenario.problem import Problem


@pytest.fixture(scope='module')
def sc():
    return load_scenario('variant_base_inertia')


def three_points(sc, q, t=(0.0, 40.0, 80.0)):
    """Start pose of q, a lifted and turned midpoint, the scenario's goal."""
    p0 = sc.system.ee_pose(sc.system.configuration(q, sc.base_pose_ini))
    p2 = sc.ee_pose_des
    mid = pin.SE3(p0.rotation @ pin.exp3(0.5 * pin.log3(p0.rotation.T @ p2.rotation)
                                         + np.array([0.0, 0.1, 0.0])),
                  0.5 * (p0.translation + p2.translation) + np.array([0.3, 0.2, 0.0]))
    return EeTrajectory.from_poses(t, [p0, mid, p2])


def shifted(traj, d=0.2):
    """The same trajectory moved by d (m) along x: its first point is no longer the start."""
    return EeTrajectory(traj.times, traj.positions + np.array([d, 0.0, 0.0]), traj.rotations)


def _fd_body_rate(rot, dt):
    return np.array([rot[i] @ pin.log3(rot[i - 1].T @ rot[i + 1]) / (2 * dt)
                     for i in range(1, len(rot) - 1)])


def test_path_passes_the_waypoints_with_continuous_velocity(sc):
    traj = three_points(sc, sc.configuration('A'))
    start = traj.pose(0)
    errs, jumps = [], []
    for dt in (0.1, 0.05):
        path = CartesianPath.from_waypoints(traj, start, dt)
        for i, t in enumerate(traj.times):
            k = int(round(t / dt))
            assert np.linalg.norm(path.position[k] - traj.positions[i]) < 1e-12
            assert np.linalg.norm(pin.log3(path.rotation[k].T @ traj.rotations[i])) < 1e-12
        np.testing.assert_allclose(path.velocity[[0, -1]], 0.0, atol=1e-14)  # rest at both ends
        # Velocities against central differences of the sampled poses: O(dt^2) agreement away
        # from the interior knot (where the acceleration jumps, C1).
        v_fd = (path.position[2:] - path.position[:-2]) / (2 * dt)
        w_fd = _fd_body_rate(path.rotation, dt)
        smooth = np.abs(path.times[1:-1] - 40.0) > 1.5 * dt
        errs.append((np.abs(v_fd - path.velocity[1:-1, :3])[smooth].max(),
                     np.abs(w_fd - path.velocity[1:-1, 3:])[smooth].max()))
        # Continuity at the interior knot: the velocity change across it shrinks with dt (a
        # jump would not).
        k = int(round(40.0 / dt))
        jumps.append(np.abs(path.velocity[k + 1] - path.velocity[k - 1]).max())
    assert errs[1][0] < 0.3 * errs[0][0] and errs[1][1] < 0.3 * errs[0][1]   # second order
    assert jumps[1] < 0.6 * jumps[0]
    assert np.abs(path.velocity[:, 3:]).max() > 1e-3                          # it does rotate


def test_given_knot_velocities_are_honoured(sc):
    traj = three_points(sc, sc.configuration('A'))
    vel = np.zeros((3, 6))
    vel[1] = [0.01, -0.02, 0.005, 0.001, 0.0, -0.002]
    given = EeTrajectory(traj.times, traj.positions, traj.rotations, vel).validated()
    path = CartesianPath.from_waypoints(given, given.pose(0), 0.1)
    np.testing.assert_allclose(path.velocity[400], vel[1], atol=1e-12)


@pytest.mark.parametrize('mutate, match', [
    (lambda t: EeTrajectory(t.times[:1], t.positions[:1], t.rotations[:1]), 'at least 2'),
    (lambda t: EeTrajectory(np.array([0.0, 40.0, 40.0]), t.positions, t.rotations),
     'point 2: time_from_start'),
    (lambda t: EeTrajectory(t.times, np.vstack((t.positions[:1], [np.nan] * 3, t.positions[2:])),
                            t.rotations), 'point 1: values must be finite'),
    (lambda t: EeTrajectory(t.times, t.positions, t.rotations * np.array([1, 1, 1.01])[None]),
     'point 0: orientation is not a rotation'),
    (lambda t: EeTrajectory(t.times, t.positions, t.rotations, np.zeros((2, 6))),
     'all 3 points or none'),
])
def test_malformed_trajectories_name_the_field_and_point(sc, mutate, match):
    traj = three_points(sc, sc.configuration('A'))
    with pytest.raises(TaskError, match='task.ee_trajectory') as exc:
        mutate(traj).validated()
    assert match in str(exc.value)


def test_first_point_far_from_the_start_pose_is_refused(sc):
    traj = shifted(three_points(sc, sc.configuration('A')))
    with pytest.raises(TaskError, match='task.ee_trajectory: point 0 is 0.2 m'):
        TrajectoryTracker(sc.system, sc.task(sc.configuration('A'), ee_trajectory=traj),
                          sc.limits)


def test_tracking_follows_the_trajectory_and_mlcc_covers_it(sc):
    q = sc.configuration('A')
    traj = three_points(sc, q)
    tr = TrajectoryTracker(sc.system, sc.task(q, ee_trajectory=traj), sc.limits)
    res = tr.simulate(sc.payload, 0.2, early_exit=False)
    assert res.complete and res.times[-1] == pytest.approx(80.0)
    err = res.ee_error
    assert err[:, 0].max() < 0.02 and err[:, 1].max() < 2e-3       # open-loop drift only
    closed = TrajectoryTracker(sc.system, sc.task(q, ee_trajectory=traj, feedback_gain=1.0),
                               sc.limits).simulate(sc.payload, 0.2, early_exit=False)
    assert closed.ee_error[:, 0].max() < 0.1 * err[:, 0].max()
    r = evaluate_mlcc(tr, sc.payload, sc.search)
    assert r.competent and 0.0 < r.lambda_max < 1.0
    assert r.motion.complete and r.motion.times[-1] == pytest.approx(80.0)


def test_yaml_trajectory_and_problem_ik_target(sc):
    q = sc.configuration('A')
    traj = three_points(sc, q)
    from ffsm_analysis.model.poses import vector_from_pose

    points = [{'time': float(t), 'pose': vector_from_pose(traj.pose(i)).tolist()}
              for i, t in enumerate(traj.times)]
    parsed = parse_trajectory(points)
    np.testing.assert_allclose(parsed.positions, traj.positions, atol=1e-12)
    np.testing.assert_allclose(parsed.rotations, traj.rotations, atol=1e-12)
    with pytest.raises(TaskError, match='point 1: needs time and pose'):
        parse_trajectory([points[0], {'pose': points[1]['pose']}])
    # The optimization's IK target defaults to the first waypoint; a seed near A reaches it.
    problem = Problem.from_overrides('variant_base_inertia', {'ee_trajectory': traj}).validate()
    ik, tracker = problem.solve_seed(q + 0.05)
    assert ik.success and tracker is not None
    assert tracker.path.times[-1] == pytest.approx(80.0)
    far = Problem.from_overrides('variant_base_inertia', {'ee_trajectory': shifted(traj)})
    with pytest.raises(TaskError, match='the IK target'):
        Problem(far.source, far.task, sc.ee_pose_ini).validate()


def test_shipped_waypoint_scenario():
    """config/variant_waypoints.yaml: the YAML trajectory through its via point, MLCC from A."""
    wp = load_scenario('variant_waypoints')
    traj = wp.ee_trajectory
    assert traj is not None and traj.times.tolist() == [0.0, 40.0, 80.0]
    tr = TrajectoryTracker(wp.system, wp.task(wp.configuration('A')), wp.limits)
    via = tr.path.position[400]
    np.testing.assert_allclose(via, [-3.0, -7.6, 6.3], atol=1e-12)
    line = load_scenario('variant_base_inertia')
    straight = TrajectoryTracker(line.system, line.task(line.configuration('A')), line.limits)
    assert np.linalg.norm(straight.path.position[400] - via) > 0.3     # not the straight line
    r = evaluate_mlcc(tr, wp.payload, wp.search)
    assert r.competent and r.motion.complete and 0.0 < r.lambda_max < 1.0
