"""Collision geometry and the clearance constraint family (issue #30).

Independent evidence: analytic distances of primitives (sphere-box, capsule-capsule), the joint
origins of Pinocchio's forward kinematics (the capsules follow the chain), an exhaustive
per-sample distance check (the skipping search finds the same first violation), a second backend
(the Python loop), and the distances recomputed with coal from a returned motion.
"""

import dataclasses
import math
from pathlib import Path
import pickle

import coal
import numpy as np
import pinocchio as pin
import pytest

from ffsm_analysis.capacity.mlcc import SearchSettings, evaluate_mlcc
from ffsm_analysis.model.description import load_urdf
from ffsm_analysis.model.free_floating import FreeFloatingManipulator
from ffsm_analysis.model.geometry import (
    GeometryError,
    GeometrySpec,
    Shape,
    build_scene,
    default_link_radius,
)
from ffsm_analysis.model.payload import Payload
from ffsm_analysis.motion.constraints import ConstraintKind, ConstraintLimits, LimitsError
from ffsm_analysis.motion.tracking import TrackingTask, TrajectoryTracker
from ffsm_analysis.scenario.config import load_scenario

CUBE = {'box': [4.0, 4.0, 4.0]}


def _scenario(body=None):
    sc = load_scenario('variant_base_inertia')
    sc.system.geometry = build_scene(sc.system, GeometrySpec.parse(
        {'spacecraft': body} if body else None))
    return sc


@pytest.fixture(scope='module')
def cube():
    return _scenario(CUBE)


def _limits(sc, d_min, tol=0.01):
    return dataclasses.replace(sc.limits, clearance_min=d_min, tol_clearance=tol)


def _coal_distance(shape_a, pose_a, shape_b, pose_b):
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    return coal.distance(shape_a.geometry(), coal.Transform3s(pose_a.rotation, pose_a.translation),
                         shape_b.geometry(), coal.Transform3s(pose_b.rotation, pose_b.translation),
                         req, res)


def test_signed_distances_of_primitives_are_the_analytic_ones():
    box, ball = Shape('box', (2.0, 2.0, 2.0)), Shape('sphere', (0.5,))
    for x, expected in ((3.0, 1.5), (1.2, -0.3)):          # separated, then overlapping
        d = _coal_distance(box, pin.SE3.Identity(), ball,
                           pin.SE3(np.eye(3), np.array([x, 0.0, 0.0])))
        assert d == pytest.approx(expected, abs=1e-6)
    # two parallel capsules 1 m apart: 1 - 2 r
    cap = Shape('capsule', (0.1, 2.0))
    d = _coal_distance(cap, pin.SE3.Identity(), cap, pin.SE3(np.eye(3), np.array([1.0, 0, 0])))
    assert d == pytest.approx(0.8, abs=1e-6)


def test_capsules_follow_the_chain_and_adjacent_links_are_not_paired(cube):
    s = cube.system
    scene = s.geometry
    names = {o.name for o in scene.objects}
    # link5 joins two wrist joints at one point: no capsule, and its neighbours are adjacent
    assert names == {'link1', 'link2', 'link3', 'link4', 'link6', 'link7', 'spacecraft'}
    assert 'link4 | link6' not in scene.pair_names                  # through link5
    assert 'link1 | spacecraft' not in scene.pair_names              # the mount
    assert 'link3 | spacecraft' in scene.pair_names
    q = s.configuration(cube.configuration('B'), cube.base_pose_ini)
    data = s.model.createData()
    pin.forwardKinematics(s.model, data, q)
    for o in scene.objects:
        if o.role != 'arm':
            continue
        j = o.joint
        placement = data.oMi[j] * o.se3()
        axis = placement.rotation[:, 2] * 0.5 * o.shape.size[1]
        ends = {tuple(np.round(placement.translation + sgn * axis, 9)) for sgn in (-1, 1)}
        child = [k for k in range(s.model.njoints) if s.model.parents[k] == j]
        tip = (data.oMi[child[0]].translation if child
               else (data.oMi[j] * s.model.frames[s.ee_id].placement).translation)
        expected = {tuple(np.round(data.oMi[j].translation, 9)), tuple(np.round(tip, 9))}
        assert ends == expected, o.name
        mass = float(s.model.inertias[j].mass)
        assert o.shape.size[0] == pytest.approx(default_link_radius(mass, o.shape.size[1]))


def test_the_skipping_search_finds_the_exhaustive_first_violation(cube):
    """The motion bound holds sample to sample, and skipping never misses the first sample."""
    s = cube.system
    tr = TrajectoryTracker(s, cube.task(cube.configuration('B')), _limits(cube, 0.0))
    res = tr.simulate(cube.payload, 0.5, early_exit=False)
    qfull = np.hstack((res.base, res.q))
    dist = res.clearance()
    scene, data = s.geometry, tr.run_data
    bound = scene.pair_bounds(data.model, qfull)
    assert np.all(np.abs(np.diff(dist, axis=0)) <= np.diff(bound, axis=0) + 1e-12)
    closest = dist.min(1)
    for limit in np.quantile(closest, [0.0, 0.05, 0.3, 0.6, 1.0]) + [0.0, 1e-6, 0.0, 0.0, 1e-6]:
        found = scene.first_below(data.model, data.data, data.scene_data(scene), qfull, limit,
                                  len(qfull))
        bad = np.nonzero(closest < limit)[0]
        if bad.size == 0:
            assert found is None
        else:
            j, pair, d = found
            assert j == bad[0]
            assert d == pytest.approx(closest[j], abs=1e-12)
            assert pair == int(np.argmin(dist[j]))


def test_a_straight_line_through_the_body_binds_on_clearance_with_its_pair(cube):
    """Variant B's straight line ends with the 5.8 m boom (link 3) at the 4 m cube's edge: the
    heavier the payload, the more the base turns and the deeper the boom goes; without
    clearance the same task carries 0.57 (attitude and torque bound)."""
    tr = TrajectoryTracker(cube.system, cube.task(cube.configuration('B')), _limits(cube, 0.0))
    res = evaluate_mlcc(tr, cube.payload, cube.search)
    assert res.competent and 0.0 < res.lambda_max < 0.25
    assert res.binding.kind == ConstraintKind.CLEARANCE
    assert cube.system.geometry.pair_names[res.binding.index] == 'link3 | spacecraft'
    assert res.binding.label == 'link3 | spacecraft'
    assert 'bound by clearance link3 | spacecraft' in res.summary(cube.system.joint_names)
    assert res.binding.time > 70.0
    assert res.motion.min_clearance[0] >= 0.0
    above = tr.simulate(cube.payload, res.lambda_max + 0.02)
    assert above.violation.kind == ConstraintKind.CLEARANCE and above.violation.value < 0.0
    off = evaluate_mlcc(TrajectoryTracker(cube.system, cube.task(cube.configuration('B')),
                                          cube.limits), cube.payload, cube.search)
    assert off.lambda_max == pytest.approx(0.57, abs=0.005)


def test_clearance_binds_where_the_distance_crosses_its_limit(cube):
    """Heavier payloads turn the base more, and the boom ends closer to the bus: a limit set to
    the distance at lambda* = 0.1 makes the MLCC lambda* (the base moves with lambda)."""
    s = cube.system
    task = cube.task(cube.configuration('B'))
    probe = TrajectoryTracker(s, task, _limits(cube, -10.0))
    pair = s.geometry.pair_names.index('link3 | spacecraft')
    series = [probe.simulate(cube.payload, lam, early_exit=False).clearance()[:, pair].min()
              for lam in (0.0, 0.05, 0.1, 0.15)]
    assert all(b < a for a, b in zip(series, series[1:], strict=False))
    limit = series[2]
    tr = TrajectoryTracker(s, task, _limits(cube, limit, tol=1e-5))
    res = evaluate_mlcc(tr, cube.payload, SearchSettings(0.02, 15, 1.0))
    assert res.lambda_max == pytest.approx(0.1, abs=1e-3)
    assert res.binding.kind == ConstraintKind.CLEARANCE
    assert s.geometry.pair_names[res.binding.index] == 'link3 | spacecraft'
    assert res.motion.min_clearance[0] >= limit


def test_an_initial_configuration_in_collision_is_flagged(cube):
    """Start where B's heavy run ends, its boom 0.2 m inside the cube: flagged at t = 0."""
    s = cube.system
    end = TrajectoryTracker(s, cube.task(cube.configuration('B')), cube.limits).simulate(
        cube.payload, 0.57, early_exit=False).q[-1]
    tr = TrajectoryTracker(s, cube.task(end), _limits(cube, 0.0))
    run = tr.simulate(cube.payload, 0.0)
    assert run.violation.kind == ConstraintKind.CLEARANCE and run.violation.time == 0.0
    assert run.times.size == 1
    assert s.geometry.pair_names[run.violation.index] == 'link3 | spacecraft'
    assert run.violation.describe(s.joint_names).startswith('clearance link3 | spacecraft at')
    d, name = s.geometry.closest(s.model, s.model.createData(), s.geometry.create_data(), tr.q0)
    assert d == pytest.approx(run.violation.value) and d < -0.1 and name == 'link3 | spacecraft'
    assert not evaluate_mlcc(tr, cube.payload, cube.search).competent


def test_compiled_kernel_and_python_loop_agree_on_clearance(cube, monkeypatch):
    task = cube.task(cube.configuration('B'))
    limits = _limits(cube, 0.0)
    out = []
    for backend in ('auto', 'python'):
        monkeypatch.setenv('FFSM_KERNEL', backend)
        run = TrajectoryTracker(cube.system, task, limits).simulate(cube.payload, 0.5)
        out.append(run)
    a, b = out
    assert a.violation.kind == b.violation.kind == ConstraintKind.CLEARANCE
    assert (a.violation.index, a.times.size) == (b.violation.index, b.times.size)
    assert a.violation.time == pytest.approx(b.violation.time)
    assert a.violation.value == pytest.approx(b.violation.value, abs=1e-6)


def test_clearance_is_off_by_default_and_takes_no_time(cube):
    tr = TrajectoryTracker(cube.system, cube.task(cube.configuration('B')), cube.limits)
    assert tr.posthoc == () and 'clearance' not in {f.name for f in tr.families}
    with pytest.raises(LimitsError, match='clearance_min'):
        dataclasses.replace(cube.limits, clearance_min=[0.1, 0.2]).validated(7)
    with pytest.raises(LimitsError, match='clearance_min'):
        dataclasses.replace(cube.limits, clearance_min=math.nan).validated(7)
    lim = ConstraintLimits.from_yaml({'clearance_min': 0.05}, 7, {
        k: getattr(cube.limits, k) for k in ('q_min', 'q_max', 'qdot_max', 'tau_min', 'tau_max')})
    assert lim.validated(7).clearance_min.tolist() == [0.05]


def test_payload_shape_pairs_and_distance(cube):
    """A 1 m ball at the payload's CoM: its distance to the bus is the CoM's minus 1 m."""
    s = cube.system
    payload = dataclasses.replace(cube.payload, shape=Shape('sphere', (1.0,)))
    scene = s.collision_scene(payload)
    groups = {frozenset(n.split(' | ')): g
              for n, g in zip(scene.pair_names, scene.pair_groups, strict=True)}
    assert groups[frozenset(('payload', 'spacecraft'))] == 'payload-spacecraft'
    assert frozenset(('payload', 'link7')) not in groups                 # the grasp
    assert frozenset(('payload', 'link6')) not in groups
    assert groups[frozenset(('link3', 'payload'))] == 'payload-arm'
    q = s.configuration(cube.configuration('B'), cube.base_pose_ini)
    data = s.model.createData()
    d = scene.distances(s.model, data, scene.create_data(), q)
    pin.forwardKinematics(s.model, data, q)
    com = data.oMi[s.last_joint].act(payload.com)
    half = np.array([2.0, 2.0, 2.0])
    outside = np.linalg.norm(np.maximum(np.abs(com) - half, 0.0))
    k = next(i for i, n in enumerate(scene.pair_names)
             if set(n.split(' | ')) == {'payload', 'spacecraft'})
    assert d[k] == pytest.approx(outside - 1.0, abs=1e-6)
    assert s.collision_scene(cube.payload) is s.geometry          # no shape: no payload object


URDF = """<robot name="r">
  <link name="base"><inertial><mass value="500"/><inertia ixx="50" iyy="50" izz="50" ixy="0"
    ixz="0" iyz="0"/></inertial>
    <collision><geometry><box size="2 2 2"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 1.5"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="1"
    effort="50"/></joint>
  <link name="l1"><inertial><origin xyz="0 0 0.5"/><mass value="5"/><inertia ixx="0.1" iyy="0.1"
    izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.5"/><geometry><cylinder radius="0.05" length="1"/></geometry>
    </collision></link>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 1"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" velocity="1"
    effort="50"/></joint>
  <link name="l2"><inertial><origin xyz="0.5 0 0"/><mass value="5"/><inertia ixx="0.1" iyy="0.1"
    izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><mesh filename="MESH"/></geometry></collision></link>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/>
    <origin xyz="1 0 0"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" velocity="1"
    effort="50"/></joint>
  <link name="l3"><inertial><origin xyz="0.5 0 0"/><mass value="2"/><inertia ixx="0.1" iyy="0.1"
    izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="tool_joint" type="fixed"><parent link="l3"/><child link="tool"/>
    <origin xyz="0.5 0 0"/></joint>
  <link name="tool"/>
</robot>"""


def _stl_box(path, half):
    """An ASCII STL of an axis-aligned box (12 triangles)."""
    v = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * half
    faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1), (2, 3, 7),
             (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    lines = ['solid box']
    for f in faces:
        lines += ['facet normal 0 0 0', 'outer loop'] + [
            'vertex {:.6f} {:.6f} {:.6f}'.format(*v[i]) for i in f] + ['endloop', 'endfacet']
    path.write_text('\n'.join(lines + ['endsolid box']) + '\n')


def _urdf_system(text):
    um = load_urdf(text, 'tool')
    return FreeFloatingManipulator(um.model)


def test_urdf_collision_elements_meshes_and_capsules(tmp_path):
    pkg = tmp_path / 'share' / 'my_robot' / 'meshes'
    pkg.mkdir(parents=True)
    _stl_box(pkg / 'l2.stl', np.array([0.5, 0.1, 0.1]))
    text = URDF.replace('MESH', 'package://my_robot/meshes/l2.stl')
    system = _urdf_system(text)
    scene = build_scene(system, GeometrySpec(package_dirs=(str(tmp_path / 'share'),)), text)
    by_name = {o.name: o for o in scene.objects}
    assert by_name['base'].role == 'spacecraft' and by_name['base'].shape.kind == 'box'
    assert by_name['l1'].shape.kind == 'cylinder' and by_name['l2'].shape.kind == 'mesh'
    assert by_name['l3'].shape.kind == 'capsule'                     # no <collision>: chain
    assert any('l3' in w for w in scene.warnings)
    # the mesh is the box it was written as: 0.5 m half-length along x of l2's frame, so with
    # the arm straight up (q = 0: l2's x axis is inertial x) a ball at x = 2 is 1.0 - r away
    assert set(scene.pair_names) == {'base | l2', 'base | l3', 'l1 | l3'}
    with pytest.raises(GeometryError, match='not found'):
        build_scene(system, GeometrySpec(), text)
    lenient = build_scene(system, GeometrySpec(missing_mesh='capsule'), text)
    assert {o.name: o for o in lenient.objects}['l2'].shape.kind == 'capsule'
    assert any('l2.stl' in w and '1 meshes not found' in w for w in lenient.warnings)
    srdf = tmp_path / 'r.srdf'
    srdf.write_text('<robot name="r"><disable_collisions link1="l1" link2="l3" reason="x"/>'
                    '</robot>')
    pruned = build_scene(system, GeometrySpec(package_dirs=(str(tmp_path / 'share'),),
                                              srdf=str(srdf)), text)
    assert 'l1 | l3' not in pruned.pair_names
    again = pickle.loads(pickle.dumps(pruned))
    assert again.pair_names == pruned.pair_names


def test_mesh_distance_is_the_box_it_describes(tmp_path):
    _stl_box(tmp_path / 'b.stl', np.array([0.5, 0.25, 0.25]))
    mesh = Shape.parse({'mesh': str(tmp_path / 'b.stl')}, 'x')
    ball = Shape('sphere', (0.25,))
    d = _coal_distance(mesh, pin.SE3.Identity(), ball, pin.SE3(np.eye(3), np.array([2.0, 0, 0])))
    assert d == pytest.approx(1.25, abs=1e-6)


@pytest.mark.parametrize('spec, match', [
    ({'box': [1, 2]}, r'geometry.spacecraft.box: expected 3'),
    ({'box': [1, 2, -3]}, r'must be > 0'),
    ({'sphere': 1, 'cylinder': [1, 2]}, 'exactly one'),
    ({'sphere': 1, 'colour': 'red'}, r'geometry.spacecraft.colour: unknown key'),
    ({'sphere': 1, 'rpy': [0, 90, 0]}, r'rpy_deg'),
    ({'mesh': 'package://nowhere/x.stl'}, 'not found'),
    ({'mesh': 'http://example.com/x.stl'}, 'unsupported URI scheme'),
])
def test_bad_shapes_name_the_field(spec, match):
    with pytest.raises(GeometryError, match=match):
        GeometrySpec.parse({'spacecraft': spec})


def test_bad_geometry_sections_name_the_key():
    with pytest.raises(GeometryError, match='geometry.spacecarft: unknown key'):
        GeometrySpec.parse({'spacecarft': CUBE})
    with pytest.raises(GeometryError, match='missing_mesh'):
        GeometrySpec.parse({'missing_mesh': 'ignore'})
    with pytest.raises(GeometryError, match='obstacles: names must be unique'):
        GeometrySpec.parse({'obstacles': [dict(CUBE, name='a'), dict(CUBE, name='a')]})


def test_tracker_with_clearance_pickles_and_gives_the_same_run(cube):
    tr = TrajectoryTracker(cube.system, cube.task(cube.configuration('B')), _limits(cube, 0.0))
    a = tr.simulate(cube.payload, 0.5)
    b = pickle.loads(pickle.dumps(tr)).simulate(cube.payload, 0.5)
    assert (a.violation.index, a.times.size) == (b.violation.index, b.times.size)
    assert a.violation.value == b.violation.value


def test_payload_shape_from_yaml():
    p = Payload(1.0, [1.0, 1.0, 1.0], [0.0, 0.0, 0.0],
                shape=Shape.parse({'box': [1, 2, 3], 'xyz': [0, 0, 1]}, 'payload.shape'))
    assert p.shape.size == (1.0, 2.0, 3.0) and p.shape.pose[2] == 1.0


def test_the_breakdown_names_clearance_and_its_pair(cube):
    """One computation feeds the binding, the clearance row of family_limits and margins."""
    from ffsm_analysis.capacity.breakdown import evaluate_capacity

    tr = TrajectoryTracker(cube.system, cube.task(cube.configuration('B')), _limits(cube, 0.0))
    res = evaluate_capacity(tr, cube.payload, cube.search)
    row = {c.name: c for c in res.family_limits}['clearance']
    assert row.binds and row.label == 'link3 | spacecraft'
    assert res.lambda_max <= row.lambda_limit < res.lambda_max + 0.01   # Eq. 21 stop: 1 cm
    assert res.binding.kind == ConstraintKind.CLEARANCE and res.binding.label == row.label
    margins = res.motion.family_margins()
    assert margins['clearance'] == pytest.approx(res.motion.min_clearance[0])
    assert 0.0 <= margins['clearance'] < 0.05


def test_the_shipped_clearance_variant_binds_on_the_boom():
    sc = load_scenario('variant_clearance')
    assert [o.name for o in sc.system.geometry.objects if o.role == 'spacecraft'] == ['spacecraft']
    assert sc.limits.clearance_min.tolist() == [0.05]
    res = evaluate_mlcc(TrajectoryTracker(sc.system, sc.task(sc.configuration('B')), sc.limits),
                        sc.payload, sc.search)
    assert res.binding.kind == ConstraintKind.CLEARANCE and res.binding.label == \
        'link3 | spacecraft'
    assert 0.0 < res.lambda_max < 0.15


def test_an_unresolvable_mesh_leaves_the_analysis_but_refuses_clearance(tmp_path):
    urdf = tmp_path / 'r.urdf'
    urdf.write_text(URDF.replace('MESH', 'package://missing/l2.stl'))
    cfg = tmp_path / 's.yaml'
    cfg.write_text('scenario: s\nmodel: {file: r.urdf, end_effector_frame: tool}\n'
                   'task: {total_time: 10.0, accel_time: 2.0, decel_time: 2.0}\n'
                   'named_configurations: {A: [0.1, 0.5, 0.5]}\n'
                   'limits: {tau_min: -50, tau_max: 50}\n')
    sc = load_scenario(cfg)
    assert 'not found' in sc.system.geometry_error
    assert any('collision geometry unavailable' in n for n in sc.notes)
    q = sc.configuration('A')
    start = sc.system.ee_pose(sc.system.configuration(q))
    goal = pin.SE3(start.rotation, start.translation + np.array([0.05, 0.0, 0.0]))
    task = TrackingTask(q_ini=q, ee_pose_des=goal, total_time=10.0, accel_time=2.0,
                        decel_time=2.0)
    TrajectoryTracker(sc.system, task, sc.limits).simulate(sc.payload, 0.0)    # no geometry
    with pytest.raises(GeometryError, match='package://missing/l2.stl'):
        TrajectoryTracker(sc.system, task, _limits(sc, 0.0))


def _coal_series(system, scene, base, q):
    """(k, P) distances recomputed with coal per pair (pin FK, coal.distance): independent of
    the scene's ``computeDistances`` path and of its skipping search."""
    model, data = system.model, system.model.createData()
    geoms = [o.shape.geometry() for o in scene.objects]
    out = np.zeros((len(q), scene.size))
    for i in range(len(q)):
        pin.forwardKinematics(model, data, np.r_[base[i], q[i]])
        poses = [(data.oMi[o.joint] if o.joint > 0 else pin.SE3.Identity()) * o.se3()
                 for o in scene.objects]
        for p, (a, b) in enumerate(scene.pairs):
            out[i, p] = coal.distance(
                geoms[a], coal.Transform3s(poses[a].rotation, poses[a].translation),
                geoms[b], coal.Transform3s(poses[b].rotation, poses[b].translation),
                coal.DistanceRequest(), coal.DistanceResult())
    return out


def test_the_optimized_path_keeps_its_clearance_checked_with_coal():
    """Maximum-payload paths with clearance on stay >= clearance_min along the whole returned
    motion; with clearance off the optimizer's path enters the cube (what clearance prevents)."""
    import ffsm_analysis.optimization.trajectory_optimization as topt

    sc = load_scenario('variant_clearance')
    q = sc.configuration('B')
    task = sc.task(q)
    space = topt.space_for_task(sc.system, task, 120.0, harmonics=2, max_deviation=2.5)
    d_min = float(sc.limits.clearance_min[0])
    off = dataclasses.replace(sc.limits, clearance_min=())
    for limits, keeps in ((sc.limits, True), (off, False)):
        res = topt.optimize_trajectory((sc.system, task, limits), q, space, sc.payload,
                                       sc.search, topt.TrajectorySearch(budget=6, seed=2,
                                                                        sigma0=0.15))
        run = TrajectoryTracker(sc.system, dataclasses.replace(task, ee_trajectory=res.trajectory),
                                off).simulate(sc.payload, res.mlcc.lambda_max, early_exit=False)
        assert run.complete
        d = _coal_series(sc.system, sc.system.geometry, run.base, run.q)
        np.testing.assert_allclose(d, run.clearance(), atol=1e-6)
        assert bool(d.min() >= d_min) is keeps, (limits.clearance_min, d.min())


def test_ffsm_mount_writes_the_spacecraft_body(tmp_path):
    """``ffsm_mount --body box 4 4 4`` puts a geometry section into the scenario skeleton that
    loads as the scene's spacecraft body; a malformed body is refused naming ``--body``."""
    import yaml

    from ffsm_analysis.model import mounting

    arm = Path(__file__).resolve().parents[1] / 'models' / 'SSRMS_Canadarm2.urdf'
    rc = mounting.main([str(arm), '--mass', '4e5', '--inertia', '1e8', '1e8', '2e8',
                        '--body', 'box', '4', '6', '3', '--body-xyz', '0', '0', '-3',
                        '-o', str(tmp_path)])
    assert rc == 0
    (cfg,) = tmp_path.glob('*.yaml')
    body = yaml.safe_load(cfg.read_text())['geometry']['spacecraft']
    assert body['box'] == [4.0, 6.0, 3.0] and body['xyz'] == [0.0, 0.0, -3.0]
    assert mounting.main([str(arm), '--mass', '4e5', '--inertia', '1e8', '1e8', '2e8',
                          '--body', 'box', '4', '6', '-o', str(tmp_path / 'b')]) == 2


def test_the_spacecraft_body_is_a_launch_argument():
    """``ros2 launch ffsm_analysis ffsm.launch.py spacecraft_body_shape:=box
    spacecraft_body_size:='[4, 4, 4]'`` gives both nodes the body parameters, which build the
    same body as the scenario key."""
    import importlib.util

    pytest.importorskip('launch_ros', reason='launch_ros is not installed (make cli)')
    path = Path(__file__).resolve().parents[1] / 'launch' / 'ffsm.launch.py'
    spec = importlib.util.spec_from_file_location('ffsm_launch', path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    args = {name: '' for name, _, _ in mod.ARGUMENTS}
    args.update(scenario='variant_base_inertia', spacecraft_body_shape='box',
                spacecraft_body_size='[4, 4, 4]', spacecraft_body_xyz='[0, 0, -1]')
    common = mod.common_parameters(args)
    assert common['spacecraft_body_shape'] == 'box'
    assert common['spacecraft_body_size'] == [4.0, 4.0, 4.0]
    assert common['spacecraft_body_xyz'] == [0.0, 0.0, -1.0]
    assert 'spacecraft_body_rpy' not in common
