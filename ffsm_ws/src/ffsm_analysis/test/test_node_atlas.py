"""/ffsm/compute_atlas through the in-process ROS graph (issue #24): the stored table equals the
core's, feedback, cancel and resume, and requests refused naming the field.

The node runs serially (``max_workers`` 1) on the paper scenario; the equality with the core
(:func:`ffsm_analysis.study.atlas.run_atlas`, itself checked against ordinary MLCC tasks in
``test_atlas.py``) is exact: same inputs, same floats.
"""

from builtin_interfaces.msg import Duration
import pytest
from ros_graph import Rejected, ros_graph, run_action

from ffsm_analysis.scenario.problem import Problem
from ffsm_analysis.study.atlas import AtlasSpec, GoalGrid, read_atlas, run_atlas, same_cells
from ffsm_msgs.action import ComputeAtlas

SCENARIO = 'paper'
NS = 'ffsm_atlas'
CELLS_COLUMNS = ['cell', 'label', 'dx', 'dy', 'dz', 'status', 'competent', 'lambda_max',
                 'binding', 'binding_index', 'binding_time', 'evaluations']
# (inputs_hash differs: the node's cells name its ScenarioSource and every resolved default)


@pytest.fixture(scope='module')
def ros(tmp_path_factory):
    with ros_graph(SCENARIO, tmp_path_factory.mktemp('atlas_root'), namespace=NS,
                   max_workers=1, max_atlas_cells=40) as g:
        yield g


def _goal(name, dt_s=0.5, points=(2, 2, 1), **kw):
    g = ComputeAtlas.Goal(box_lower=[-1.0, -0.5, 0.0], box_upper=[1.0, 0.5, 0.0],
                          box_points=list(points), configurations=['A', 'B'], output_name=name)
    g.task.control_period = Duration(sec=int(dt_s), nanosec=int(round(dt_s % 1 * 1e9)))
    for k, v in kw.items():
        setattr(g, k, v)
    return g


def _core(tmp_path, dt, points=(2, 2, 1)):
    spec = AtlasSpec(Problem.from_overrides(SCENARIO, {'dt': dt}),
                     GoalGrid('box', (-1.0, -0.5, 0.0), (1.0, 0.5, 0.0), points),
                     configurations=('A', 'B'))
    run_atlas(spec, tmp_path / 'core', chunk_size=4)
    return read_atlas(tmp_path / 'core')


def test_atlas_action_stores_the_core_table_with_feedback(ros, tmp_path):
    feedback = []
    res = run_action(ros, ComputeAtlas, f'/{NS}/compute_atlas', _goal('maps/a1'),
                     timeout=300, feedback=feedback).result
    assert res.error_code == 0, res.error_msg
    assert res.store_path == str(ros['output_root'].resolve() / 'maps' / 'a1')
    assert res.cells_total == res.cells_done == res.cells_computed == 8
    got = read_atlas(res.store_path)
    core = _core(tmp_path, 0.5)
    assert same_cells(got.select(CELLS_COLUMNS), core.select(CELLS_COLUMNS))
    assert len(set(got.column('inputs_hash').to_pylist())) == 8
    lam = core.column('lambda_max').to_pylist()
    assert res.best_lambda_max == max(lam) and res.competent == 8
    assert feedback and feedback[-1].cells_done == 8 and feedback[-1].cells_total == 8
    assert all(f.cells_per_second > 0 for f in feedback)
    assert [f.cells_done for f in feedback] == sorted(f.cells_done for f in feedback)
    # The same store again: rejected at goal time without resume (issue #31: not accepted and
    # then aborted), nothing computed with it.
    again = run_action(ros, ComputeAtlas, f'/{NS}/compute_atlas', _goal('maps/a1'), timeout=60)
    assert isinstance(again, Rejected) and 'holds an atlas already' in again.reason, again
    done = run_action(ros, ComputeAtlas, f'/{NS}/compute_atlas',
                      _goal('maps/a1', resume=True), timeout=120).result
    assert done.error_code == 0 and done.cells_computed == 0 and done.cells_done == 8


def test_a_canceled_atlas_resumes_to_the_full_table(ros, tmp_path):
    # 18 cells of ~0.2 s (the scenario's 0.1 s period): two chunks of ~2 s; a cancel sent at
    # the first chunk's feedback lands before the second chunk is done (a cancel sent at once
    # lands in the chunk-size measurement, issue #31 R4: nothing stored yet).
    goal = _goal('maps/cancel', dt_s=0.1, points=(3, 3, 1))
    res = run_action(ros, ComputeAtlas, f'/{NS}/compute_atlas', goal, timeout=300,
                     cancel_after_feedback=True).result
    assert res.error_code == ComputeAtlas.Result.CANCELED, res.error_msg
    assert res.cells_done < 18 and 'resume' in res.error_msg
    goal.resume = True
    done = run_action(ros, ComputeAtlas, f'/{NS}/compute_atlas', goal, timeout=300).result
    assert done.error_code == 0, done.error_msg
    assert done.cells_computed == 18 - res.cells_done and done.cells_done == 18
    core = _core(tmp_path, 0.1, (3, 3, 1))
    assert same_cells(read_atlas(done.store_path).select(CELLS_COLUMNS),
                      core.select(CELLS_COLUMNS))


@pytest.mark.parametrize('change, field', [
    (dict(box_points=[2, 2]), 'box_points'),
    (dict(box_upper=[1e6, 0.0, 0.0]), 'box_upper'),
    (dict(grid_kind='cube'), 'grid_kind'),
    (dict(grid_kind='shell', shell_radii=[1.0], shell_directions=0), 'shell_directions'),
    (dict(orientations=[0.0, 0.1, 0.2, 0.3]), 'orientations'),
    (dict(orientations=[0.0, float('nan'), 0.0]), 'orientations'),
    (dict(configurations=['A', 'nope']), 'configurations'),
    (dict(configurations=[]), 'configurations'),
    (dict(output_name='../escape'), 'output_name'),
    (dict(output_name=''), 'output_name'),
    (dict(box_points=[5, 5, 1]), 'max_atlas_cells'),          # 50 cells > 40
    # issue #31: 2**63 cells, which an int64 product wraps to -2**63 (under every bound)
    (dict(box_points=[2 ** 21] * 3), f'{2 ** 64} exceeds the bound 40'),
    (dict(configurations=['A', 'A']), "configurations: 'A' is named twice"),
])
def test_bad_atlas_goals_are_rejected_naming_the_field(ros, change, field):
    res = run_action(ros, ComputeAtlas, f'/{NS}/compute_atlas', _goal('maps/bad', **change),
                     timeout=60)
    assert isinstance(res, Rejected) and field in res.reason, res


def test_an_atlas_goal_with_a_goal_pose_is_rejected(ros):
    from geometry_msgs.msg import Pose

    goal = _goal('maps/bad2')
    goal.task.ee_displacement = [Pose()]
    res = run_action(ros, ComputeAtlas, f'/{NS}/compute_atlas', goal, timeout=60)
    assert isinstance(res, Rejected) and 'task.ee_displacement' in res.reason


def test_an_atlas_store_behind_a_symlink_out_of_the_root_is_refused(ros, tmp_path):
    outside = tmp_path / 'outside'
    outside.mkdir()
    (ros['output_root'] / 'maps').mkdir(exist_ok=True)
    (ros['output_root'] / 'maps' / 'link').symlink_to(outside)
    res = run_action(ros, ComputeAtlas, f'/{NS}/compute_atlas', _goal('maps/link'), timeout=60)
    assert isinstance(res, Rejected) and 'output_name' in res.reason, res
    assert list(outside.iterdir()) == []


@pytest.mark.parametrize('make, words', [
    (lambda p: p.write_text('[99]'), 'JSON list'),
    (lambda p: p.write_text('{"version": 1, "cells_digest": "x", "chunk_size": "9", '
                            '"n_cells": 8}'), 'chunk_size must be'),
    (lambda p: __import__('os').mkfifo(p), 'not a regular file'),
])
def test_a_store_with_an_unusable_manifest_is_rejected_at_goal_time(ros, make, words):
    """Issue #31: a FIFO manifest used to hang the job lock, a JSON list to end in 99."""
    store = ros['output_root'] / 'maps' / f'bad-manifest-{abs(hash(words))}'
    (store / 'cells').mkdir(parents=True)
    make(store / 'atlas.json')
    res = run_action(ros, ComputeAtlas, f'/{NS}/compute_atlas',
                     _goal(str(store.relative_to(ros['output_root'])), resume=True), timeout=60)
    assert isinstance(res, Rejected) and words in res.reason, res
