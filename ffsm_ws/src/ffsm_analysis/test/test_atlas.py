"""Capacity atlas (ffsm_analysis.study.atlas): grid, cells and hashes, cell values, store, resume.

Cells use the paper scenario with ``dt = 0.5 s`` (161 samples, about 40 ms per MLCC) so a
whole atlas of a few cells takes a second.  Equalities of stored tables are exact: the same
cell inputs on the same machine give the same floats (that is what resume relies on).
"""

import json
import math
import os
import re

import numpy as np
import pinocchio as pin
import pyarrow.parquet as pq
import pytest

from ffsm_analysis.capacity.mlcc import evaluate_mlcc
from ffsm_analysis.cli.atlas import main as atlas_main
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.scenario.config import load_scenario
from ffsm_analysis.scenario.parallel import EvaluationCanceled, SerialExecutor
from ffsm_analysis.scenario.problem import Problem
from ffsm_analysis.study.atlas import (
    AtlasError,
    AtlasSpec,
    AtlasStore,
    GoalGrid,
    atlas_cells,
    chunk_bounds,
    chunk_size_for,
    evaluate_cell,
    fibonacci_directions,
    goal_summary,
    plan_atlas,
    read_atlas,
    run_atlas,
    same_cells,
)

SCEN = 'paper'
FAST = {'dt': 0.5}
GRID = GoalGrid('box', (-1.0, -0.5, 0.0), (1.0, 0.5, 0.0), (2, 2, 1))


def small_spec(**kw):
    args = dict(problem=Problem.from_overrides(SCEN, kw.pop('overrides', FAST)), grid=GRID,
                configurations=('A', 'B'))
    args.update(kw)
    return AtlasSpec(**args)


@pytest.fixture(scope='module')
def serial_atlas(tmp_path_factory):
    out = tmp_path_factory.mktemp('atlas') / 'full'
    r = run_atlas(small_spec(), out, chunk_size=3)
    return r, read_atlas(out)


# --- grid and cells --------------------------------------------------------------------------
def test_box_grid_is_the_cartesian_product_of_the_axes():
    g = GoalGrid('box', (-1, 0, 2), (1, 1, 2), (3, 2, 1)).validated()
    off = g.offsets()
    assert g.size == 6 and off.shape == (6, 3)
    expected = [(x, y, 2.0) for x in (-1.0, 0.0, 1.0) for y in (0.0, 1.0)]
    assert [tuple(r) for r in off] == expected      # x slowest, z fastest (ij order)


def test_shell_grid_points_lie_on_their_spheres_and_spread_evenly():
    g = GoalGrid('shell', radii=(0.5, 2.0), directions=200).validated()
    off = g.offsets()
    r = np.linalg.norm(off, axis=1)
    np.testing.assert_allclose(r[:200], 0.5, rtol=1e-12)
    np.testing.assert_allclose(r[200:], 2.0, rtol=1e-12)
    d = fibonacci_directions(200)
    # Evenly spread: the centroid of n golden-spiral points is O(1/n) from the centre, and
    # each octant holds about n/8 of them (a cap would hold them all in one hemisphere).
    assert np.linalg.norm(d.mean(axis=0)) < 0.02
    octants = np.unique((d > 0) @ np.array([1, 2, 4]), return_counts=True)[1]
    assert octants.size == 8 and octants.min() >= 20 and octants.max() <= 30


@pytest.mark.parametrize('grid, field', [
    (GoalGrid('cube'), 'grid.kind'),
    (GoalGrid('box', points=(0, 1, 1)), 'grid.points'),
    (GoalGrid('box', lower=(1, 0, 0), upper=(0, 0, 0)), 'grid.lower'),
    (GoalGrid('box', lower=(math.nan, 0, 0)), 'grid.lower'),
    (GoalGrid('shell', radii=(), directions=3), 'grid.radii'),
    (GoalGrid('shell', radii=(1.0,), directions=0), 'grid.directions'),
])
def test_bad_grids_are_refused_naming_the_field(grid, field):
    with pytest.raises(AtlasError, match=field.replace('.', r'\.')):
        grid.validated()


def test_bad_specs_are_refused_naming_the_field():
    with pytest.raises(AtlasError, match='configurations'):
        AtlasSpec(SCEN, GRID).validated()
    with pytest.raises(AtlasError, match=r'orientations\[1\]'):
        small_spec(orientations=((0, 0, 0), (0, 1))).validated()
    with pytest.raises(AtlasError, match='ee_pose_des'):
        small_spec(overrides={'ee_pose_des': [0, 0, 0, 0, 0, 0]}).validated()
    with pytest.raises(AtlasError, match="configurations: unknown 'Z'"):
        plan_atlas(small_spec(configurations=('A', 'Z')))
    with pytest.raises(AtlasError, match='cells: 8 cells exceed the bound 7'):
        plan_atlas(small_spec(), max_cells=7)


def test_cell_hashes_are_stable_and_change_with_exactly_their_inputs():
    spec, confs, cells, _ = plan_atlas(small_spec())
    again = plan_atlas(small_spec())[2]
    assert [c.inputs_hash for c in cells] == [c.inputs_hash for c in again]
    assert len({c.inputs_hash for c in cells}) == len(cells) == 8
    # One more orientation: the first orientation's cells keep their hashes.
    more = plan_atlas(small_spec(orientations=((0, 0, 0), (0.0, 0.0, 0.3))))[2]
    first = [c.inputs_hash for c in more if c.orientation == 0]
    assert first == [c.inputs_hash for c in cells]
    # Another control period changes every cell; so does a q_ini one ulp away.
    other = plan_atlas(small_spec(overrides={'dt': 0.25}))[2]
    assert not {c.inputs_hash for c in other} & {c.inputs_hash for c in cells}
    q = np.nextafter(np.array(confs[0].q_ini), 10.0)
    moved = atlas_cells(spec, [type(confs[0])('A', tuple(q))] + confs[1:])
    assert [c.inputs_hash == d.inputs_hash for c, d in zip(cells, moved, strict=True)] == \
        [False] * 4 + [True] * 4


def test_chunking_is_deterministic_and_sized_from_the_measured_cell():
    assert chunk_bounds(7, 3) == [(0, 3), (3, 6), (6, 7)]
    assert chunk_bounds(6, 3) == [(0, 3), (3, 6)]
    with pytest.raises(AtlasError, match='chunk_size'):
        chunk_bounds(6, 0)
    assert chunk_size_for(0.03) == math.ceil(2.0 / 0.03) == 67   # ~2 s of 30 ms cells
    assert chunk_size_for(5.0) == 1                               # a cell is a task already
    assert chunk_size_for(0.03, n_cells=100, workers=4) == 13     # >= 2 chunks per worker


def test_ik_seed_configurations_solve_to_the_start_pose():
    spec, confs, cells, failures = plan_atlas(small_spec(configurations=(), ik_seeds=3, seed=5))
    assert len(confs) + failures == 3 and confs
    sc = load_scenario(SCEN)
    for c in confs:
        pose = sc.system.ee_pose(sc.system.configuration(np.array(c.q_ini), sc.base_pose_ini))
        assert np.linalg.norm(pose.translation - sc.ee_pose_ini.translation) < 1e-3 * 10
        assert c.label.startswith('seed') and len(c.q_r) == sc.system.n


# --- cell values -----------------------------------------------------------------------------
def test_a_cell_is_the_mlcc_of_the_ordinary_task_to_its_goal():
    spec, confs, cells, _ = plan_atlas(small_spec())
    sc = load_scenario(SCEN)
    cell = cells[5]                                      # configuration B, goal 1
    q = np.array(confs[cell.configuration].q_ini)
    start = sc.system.ee_pose(sc.system.configuration(q, sc.base_pose_ini))
    goal = pin.SE3(start.rotation, start.translation + np.array(cell.offset))
    tracker = TrajectoryTracker(sc.system, sc.task(q, ee_pose_des=goal, dt=0.5), sc.limits)
    m = evaluate_mlcc(tracker, sc.payload, sc.search)
    row = evaluate_cell(spec, confs[cell.configuration], cell)
    assert row['label'] == 'B' and row['status'] == 'ok'
    assert row['lambda_max'] == m.lambda_max and row['evaluations'] == m.evaluations
    assert row['binding'] == m.binding.kind.name.lower()
    np.testing.assert_allclose([row['goal_x'], row['goal_y'], row['goal_z']],
                               goal.translation, atol=1e-12)


def test_a_goal_at_the_start_pose_carries_up_to_lambda_upper():
    # No motion: no joint rate, torque or base rotation, so nothing binds (Eqs. 17-19).
    spec = small_spec(grid=GoalGrid('box', (0, 0, 0), (0, 0, 0), (1, 1, 1)),
                      configurations=('A',))
    spec, confs, cells, _ = plan_atlas(spec)
    row = evaluate_cell(spec, confs[0], cells[0])
    assert row['competent'] and row['binding'] == 'none'
    assert row['lambda_max'] == pytest.approx(load_scenario(SCEN).search.lambda_upper)


def test_breakdown_limits_bound_the_mlcc_and_its_family_binds():
    spec = small_spec(breakdown=True, configurations=('A',),
                      grid=GoalGrid('box', (1.0, 0, 0), (1.0, 0, 0), (1, 1, 1)))
    spec, confs, cells, _ = plan_atlas(spec)
    row = evaluate_cell(spec, confs[0], cells[0])
    limits = {k[len('limit_'):]: v for k, v in row.items() if k.startswith('limit_')}
    assert {'joint_rate', 'base_attitude', 'singularity'} <= set(limits)
    # The MLCC checks every family at once: it cannot exceed any family's own limit (each is
    # refined to initial_step 2^-D, tol), the binding family is the one with the smallest
    # limit, and the MLCC stops within its Eq. 21 tolerance below it (S_2: a fraction of the
    # constraint value, here 0.3 %; 1 % allowed).
    st = load_scenario(SCEN).search
    tol = st.initial_step * 2.0 ** -st.max_refinements * 2
    assert all(row['lambda_max'] <= v + tol for v in limits.values())
    assert limits[row['binding']] == min(limits.values())
    assert row['lambda_max'] == pytest.approx(limits[row['binding']], rel=0.01)


# --- store and resume ------------------------------------------------------------------------
def test_store_holds_every_cell_once_with_its_hash_and_reads_back_in_one_line(
        serial_atlas, tmp_path):
    r, table = serial_atlas
    assert r.cells_done == r.cells_computed == r.n_cells == 8 and r.chunks == 3
    read = pq.read_table(r.path / 'cells')                # the README's one line
    assert read.num_rows == 8 and sorted(read.column('cell').to_pylist()) == list(range(8))
    cells = plan_atlas(small_spec())[2]
    assert table.column('inputs_hash').to_pylist() == [c.inputs_hash for c in cells]
    files = sorted(p.name for p in (r.path / 'cells').iterdir())
    assert len(files) == 3 and all(f.startswith('chunk-') for f in files)
    manifest = json.loads((r.path / 'atlas.json').read_text())
    assert manifest['chunk_size'] == 3 and manifest['n_cells'] == 8
    summary = json.loads((r.path / 'summary.json').read_text())
    assert summary['cells'] == 8 and summary['best_lambda_max'] == max(
        table.column('lambda_max').to_pylist())
    assert (r.path / 'atlas_slice.png').read_bytes()[:4] == b'\x89PNG'


def test_goal_summary_is_the_max_over_configurations(serial_atlas):
    _, table = serial_atlas
    goals = goal_summary(table).to_pylist()
    rows = table.to_pylist()
    assert len(goals) == 4
    for g in goals:
        same = [r for r in rows if r['goal'] == g['goal'] and r['competent']]
        assert g['lambda_max'] == max(r['lambda_max'] for r in same)
        assert g['best_label'] in ('A', 'B') and g['competent_configurations'] == len(same)


def test_a_canceled_atlas_resumes_without_recomputing_and_equals_the_full_run(
        serial_atlas, tmp_path):
    _, full = serial_atlas
    out = tmp_path / 'part'
    seen = []
    stop = run_atlas(small_spec(), out, chunk_size=3, cancel=lambda: len(seen) >= 1,
                     progress=lambda *a: seen.append(a))
    assert stop.canceled and stop.cells_done == 3 and stop.summary == {}
    assert len(list((out / 'cells').iterdir())) == 1
    with pytest.raises(AtlasError, match='holds an atlas already'):
        run_atlas(small_spec(), out, chunk_size=3)
    again = run_atlas(small_spec(), out, resume=True)     # chunk size from the manifest
    assert again.chunk_size == 3 and again.cells_computed == 5 and again.cells_done == 8
    assert same_cells(read_atlas(out), full)


def test_resume_refuses_a_store_of_other_inputs(serial_atlas):
    r, _ = serial_atlas
    with pytest.raises(AtlasError, match='other inputs'):
        run_atlas(small_spec(configurations=('A',)), r.path, resume=True)


def test_a_half_written_chunk_is_invisible_and_recomputed(serial_atlas, tmp_path):
    _, full = serial_atlas
    out = tmp_path / 'torn'
    run_atlas(small_spec(), out, chunk_size=3, cancel=lambda: True)   # manifest only
    # A writer killed mid-file leaves its temporary name (pid 2**22 + 1 > pid_max: gone).
    torn = out / 'cells' / f'.tmp-{2**22 + 1}-chunk-000000-x.parquet'
    torn.write_bytes(b'PAR1 torn')
    assert pq.read_table(out / 'cells').num_rows == 0      # readers skip hidden files
    r = run_atlas(small_spec(), out, resume=True)
    assert r.cells_computed == 8 and not torn.exists()
    assert same_cells(read_atlas(out), full)


def test_store_refuses_a_symlinked_cells_folder(tmp_path):
    (tmp_path / 'elsewhere').mkdir()
    (tmp_path / 'out').mkdir()
    (tmp_path / 'out' / 'cells').symlink_to(tmp_path / 'elsewhere')
    with pytest.raises(AtlasError, match='symbolic link'):
        AtlasStore(tmp_path / 'out')


def test_same_cells_is_exact_and_takes_nan_as_equal(serial_atlas):
    import pyarrow as pa

    _, table = serial_atlas
    assert same_cells(table, table)
    nan = pa.table({'x': [math.nan, 1.0]})
    assert same_cells(nan, pa.table({'x': [math.nan, 1.0]}))
    assert not same_cells(nan, pa.table({'x': [math.nan, float(np.nextafter(1.0, 2.0))]}))
    assert not same_cells(nan, pa.table({'y': [math.nan, 1.0]}))


def test_serial_imap_cancels_between_items():
    calls = []
    it = SerialExecutor().imap(abs, [-1, -2, -3], lambda: len(calls) >= 2)
    with pytest.raises(EvaluationCanceled):
        for i, y in it:
            calls.append((i, y))
    assert calls == [(0, 1), (1, 2)]


# --- command line ----------------------------------------------------------------------------
def test_cli_writes_the_same_table_and_resumes_a_finished_store(serial_atlas, tmp_path, capsys):
    _, full = serial_atlas
    out = tmp_path / 'cli'
    args = ['--scenario', SCEN, '--output', str(out), '--lower=-1,-0.5,0', '--upper',
            '1,0.5,0', '--points', '2,2,1', '--configuration', 'A', 'B', '--dt', '0.5',
            '--chunk-size', '3', '--quiet']
    assert atlas_main(args) == 0
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert report['cells'] == 8 and report['cells_computed'] == 8
    assert same_cells(read_atlas(out), full)
    assert atlas_main(args) == 1                                   # exists, no --resume
    assert 'holds an atlas already' in capsys.readouterr().err
    assert atlas_main(args + ['--resume']) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])['cells_computed'] == 0


def test_a_shell_atlas_with_breakdown_stores_the_family_limits_of_every_cell(tmp_path):
    spec = small_spec(grid=GoalGrid('shell', radii=(0.5,), directions=2),
                      configurations=('A',), ik_seeds=1, seed=5, breakdown=True)
    r = run_atlas(spec, tmp_path / 'shell', chunk_size=1)
    table = read_atlas(tmp_path / 'shell')
    rows = table.to_pylist()
    assert r.cells_done == table.num_rows == 2 * (1 + (1 - r.ik_failures))
    for row in rows:
        assert math.hypot(row['dx'], row['dy'], row['dz']) == pytest.approx(0.5, rel=1e-12)
        limits = [v for k, v in row.items() if k.startswith('limit_')]
        assert len(limits) >= 5 and all(math.isfinite(v) for v in limits)
        assert row['lambda_max'] <= min(limits) + 1e-5          # see the breakdown test
    assert {row['label'] for row in rows} <= {'A', 'seed0'}
    assert r.summary['figures'] == []                            # no plane to slice in a shell
    manifest = json.loads((tmp_path / 'shell' / 'atlas.json').read_text())
    assert manifest['breakdown'] and manifest['grid']['kind'] == 'shell'


# --- the store as untrusted input (issue #31, lower findings) --------------------------------
TINY = GoalGrid('box', (-0.5, 0.0, 0.0), (0.5, 0.0, 0.0), (3, 1, 1))       # 3 goals x A


def tiny_spec():
    return small_spec(grid=TINY, configurations=('A',))


@pytest.fixture(scope='module')
def tiny_atlas(tmp_path_factory):
    out = tmp_path_factory.mktemp('tiny') / 'full'
    run_atlas(tiny_spec(), out, chunk_size=1)
    return out, read_atlas(out)


def test_cell_counts_are_exact_integers_that_never_wrap():
    # [2**21] * 3 goals: 2**63, which a numpy int64 product wraps to -2**63 (under any bound).
    big = GoalGrid('box', (0.0, 0.0, 0.0), (1.0, 1.0, 1.0), (2 ** 21,) * 3)
    assert big.size == 2 ** 63 and type(big.size) is int
    with pytest.raises(AtlasError, match=f'{2 ** 63} goals exceed the bound 100000'):
        big.validated(max_goals=100000)
    assert GoalGrid('box', points=(2 ** 32, 2 ** 32, 1)).size == 2 ** 64


def _manifest(out, text):
    (out / 'atlas.json').unlink()
    (out / 'atlas.json').write_text(text)


def _copy_store(src, dst):
    import shutil

    shutil.copytree(src, dst)
    return dst


@pytest.mark.parametrize('text, words', [
    ('[99]', 'JSON list, not the manifest object'),
    ('{"version": 1, "cells_digest": "x", "chunk_size": "3", "n_cells": 3}',
     'chunk_size must be a int'),
    ('{"version": 1, "cells_digest": "x", "chunk_size": 0, "n_cells": 3}', 'chunk_size must be'),
    ('{"version": 1, "cells_digest": 7, "chunk_size": 1, "n_cells": 3}', 'cells_digest must be'),
    ('{"version": true, "cells_digest": "x", "chunk_size": 1, "n_cells": 3}', 'version must be'),
    ('{"version": 1, "cells_digest": ' * 1, 'not a JSON manifest'),
    ('[' * 100000 + ']' * 100000, 'not a JSON manifest'),
])
def test_a_malformed_manifest_is_refused_naming_the_reason(tiny_atlas, tmp_path, text, words):
    out = _copy_store(tiny_atlas[0], tmp_path / 'store')
    _manifest(out, text)
    with pytest.raises(AtlasError, match=re.escape(words)):
        run_atlas(tiny_spec(), out, resume=True)


def test_a_manifest_that_is_a_fifo_a_device_or_a_link_is_refused_without_blocking(
        tiny_atlas, tmp_path):
    import threading

    out = _copy_store(tiny_atlas[0], tmp_path / 'store')
    secret = tmp_path / 'secret.json'
    secret.write_text((out / 'atlas.json').read_text())
    cases = {'fifo': lambda p: os.mkfifo(p), 'device': lambda p: p.symlink_to('/dev/zero'),
             'link': lambda p: p.symlink_to(secret)}
    for kind, make in cases.items():
        (out / 'atlas.json').unlink()
        make(out / 'atlas.json')
        caught = []

        def resume(caught=caught):
            try:
                run_atlas(tiny_spec(), out, resume=True)
            except Exception as exc:      # noqa: BLE001 - recorded and checked below
                caught.append(exc)

        t = threading.Thread(target=resume, daemon=True)
        t.start()
        t.join(30)
        if t.is_alive():                  # unblock the reader so the test run can go on
            with open(out / 'atlas.json', 'wb'):
                pass
            t.join(5)
            pytest.fail(f'{kind}: reading the manifest blocked')
        assert len(caught) == 1 and isinstance(caught[0], AtlasError), (kind, caught)
        assert 'not a regular file' in str(caught[0]), (kind, caught[0])


def test_chunks_of_another_chunking_are_never_merged(tiny_atlas, tmp_path):
    src, full = tiny_atlas
    out = _copy_store(src, tmp_path / 'store')
    assert len(list((out / 'cells').glob('chunk-*.parquet'))) == 3       # chunk_size 1
    manifest = json.loads((out / 'atlas.json').read_text())
    manifest['chunk_size'] = 3                                            # chunking changed
    (out / 'atlas.json').write_text(json.dumps(manifest))
    r = run_atlas(tiny_spec(), out, resume=True)
    assert r.chunk_size == 3 and r.cells_done == 3
    table = read_atlas(out)
    assert table.num_rows == 3 and table.column('cell').to_pylist() == [0, 1, 2]
    assert same_cells(table, full)
    assert len(list((out / 'cells').glob('chunk-*.parquet'))) == 1
    assert json.loads((out / 'summary.json').read_text())['cells'] == 3


def test_a_full_disk_is_a_clear_error_that_leaves_no_partial_chunk(tiny_atlas, tmp_path,
                                                                   monkeypatch):
    import errno

    out = tmp_path / 'full-disk'
    real_write, state = os.write, {'chunks': 0}
    original = AtlasStore.write_chunk

    def write_chunk(self, name, rows):
        state['chunks'] += 1
        return original(self, name, rows)

    def write(fd, data):
        if state['chunks'] >= 2:                       # the second chunk hits a full disk
            raise OSError(errno.ENOSPC, 'No space left on device')
        return real_write(fd, data)

    monkeypatch.setattr(AtlasStore, 'write_chunk', write_chunk)
    monkeypatch.setattr(os, 'write', write)
    with pytest.raises(AtlasError, match=r'the disk is full; 1 of 3 cells stored') as info:
        run_atlas(tiny_spec(), out, chunk_size=1)
    monkeypatch.undo()
    assert isinstance(info.value, ValueError)           # a node answers INVALID_REQUEST (1)
    assert 'cells/chunk-000001' in str(info.value)
    left = sorted(p.name for p in (out / 'cells').iterdir())
    assert len(left) == 1 and left[0].startswith('chunk-000000-'), left   # no .tmp-* file
    assert not (out / 'summary.json').exists()
    r = run_atlas(tiny_spec(), out, resume=True)        # space freed: resume finishes it
    assert r.cells_computed == 2 and same_cells(read_atlas(out), tiny_atlas[1])
