"""Load-carrying capacity analysis (Section 5.3, Figures 10-13) against independent runs.

Curves use the scenario's own 0.1 s control period (a full run is ~25 ms); the sweep uses
``dt = 0.5 s`` (161 samples) to stay cheap.
"""

import dataclasses
import itertools
import json
import math
import pickle

import numpy as np
import pytest

from ffsm_analysis.capacity.mlcc import evaluate_mlcc
from ffsm_analysis.cli.study import main
from ffsm_analysis.model.payload import Payload
from ffsm_analysis.motion.constraints import ConstraintKind
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.optimization.initial_configuration import solve_seed
from ffsm_analysis.scenario.config import load_scenario
from ffsm_analysis.scenario.parallel import ProcessExecutor
from ffsm_analysis.scenario.problem import Problem
from ffsm_analysis.study.curves import (
    STATUSES,
    ConstraintCurves,
    CurvePoint,
    InertiaScaledPayload,
    LimitLines,
    PeakCurves,
    PeakValues,
    SensitivityResult,
    SingularBounds,
    classify_run,
    constraint_curves,
    inertia_sensitivity,
    lambda_grid,
    run_point,
)
from ffsm_analysis.study.figures import (
    plot_attainable,
    plot_constraint_curves,
    plot_inertia_sensitivity,
    plot_pso_history,
)
from ffsm_analysis.study.intervals import contains
from ffsm_analysis.study.results_io import jsonable, write_sweep_outputs
from ffsm_analysis.study.sweeps import (
    ConfigurationRecord,
    configuration_sweep,
    evaluate_configuration,
    random_seeds,
)

SCEN = 'variant_base_inertia'
FAST = {'dt': 0.5}


def fast(source, overrides=FAST):
    """The problem of ``source`` with the test's shortened control period."""
    return Problem.from_overrides(source, overrides)
SWEEP_LAMBDAS = np.linspace(0.0, 1.0, 6)
N_SWEEP = 12
PNG = b'\x89PNG\r\n\x1a\n'

# The on-disk keys of the JSON files as written before the results became dataclasses.
SWEEP_KEYS = ['scenario', 'seed', 'n_requested', 'done', 'canceled', 'ik_failures',
              'failed_indices', 'incompetent', 'workers', 'wall_time_s', 'task_overrides',
              'lambdas', 'cluster_gap', 'attainable', 'allowable', 'configurations']
CONFIGURATION_KEYS = ['index', 'q_r', 'ik_ok', 'ik_message', 'q_ini', 'competent', 'lambda_max',
                      'binding', 'binding_index', 'binding_time', 'mlcc_tau_max',
                      'mlcc_phi_b_max', 'mlcc_evaluations', 'feasible_set', 'curves']
SERIES_KEYS = ['lambda', 'phi_b_max', 'tau_max', 'qdot_max', 'joint_angle_margin', 'feasible',
               'status', 'violation', 'violation_time', 'raw', 'limits']
CURVES_KEYS = [*SERIES_KEYS, 'intervals', 'q_ini']
INERTIA_KEYS = [*SERIES_KEYS, 'coefficient', 'lambda_value', 'lambda_source', 'mass', 'q_ini']
RAW_KEYS = ['phi_b_max', 'tau_max', 'qdot_max', 'joint_angle_margin']
LIMIT_KEYS = ['phi_b_max', 'tau_max', 'qdot_max']
CSV_HEADER = ('configuration,lambda,phi_b_max_deg,tau_max_Nm,qdot_max_deg_s,'
              'joint_angle_margin_deg,feasible,status,violation')


@pytest.fixture(scope='module')
def variant():
    return load_scenario(SCEN)


@pytest.fixture(scope='module')
def paper():
    return load_scenario('paper')


def tracker(sc, q_ini, **kw):
    return TrajectoryTracker(sc.system, sc.task(q_ini, **kw), sc.limits)


@pytest.fixture(scope='module')
def curves_ab(variant):
    """Curves of A and B on an 11-point grid plus each configuration's lambda_max."""
    out = {}
    for name in 'AB':
        mlcc = evaluate_mlcc(tracker(variant, variant.configuration(name)), variant.payload,
                             variant.search)
        lam = np.unique(np.r_[np.linspace(0.0, 1.0, 11), mlcc.lambda_max])
        out[name] = (mlcc, constraint_curves(variant, name, lam))
    return out


@pytest.fixture(scope='module')
def sweep_serial():
    calls = []
    r = configuration_sweep(fast(SCEN), N_SWEEP, 1, SWEEP_LAMBDAS,
                            progress=lambda d, t, e: calls.append((d, t, e)))
    return r, calls


def test_curves_agree_with_single_runs(variant, curves_ab):
    for name, (_, c) in curves_ab.items():
        tr = tracker(variant, variant.configuration(name))
        for i, lam in enumerate(c.lambdas):
            full = tr.simulate(variant.payload, lam, early_exit=False)
            quick = tr.simulate(variant.payload, lam, early_exit=True)
            assert c.feasible[i] == full.feasible == quick.feasible
            assert c.tau_max[i] == pytest.approx(full.tau_max, rel=1e-12)
            assert c.phi_b_max[i] == pytest.approx(full.phi_b_max, rel=1e-12)
            assert c.qdot_max[i] == pytest.approx(np.abs(full.qdot).max(), rel=1e-12)
            assert c.joint_angle_margin[i] == pytest.approx(
                full.margins()['joint_angle'].min(), rel=1e-12)
            kind = '' if full.violation is None else full.violation.kind.name.lower()
            assert c.violation[i] == kind
            assert c.status[i] == ('ok' if full.feasible else 'infeasible')


def test_curves_contain_the_mlcc(curves_ab):
    expected = {'A': (0.24, 'joint_rate'), 'B': (0.57, 'joint_torque')}
    for name, (mlcc, c) in curves_ab.items():
        lam_max = mlcc.lambda_max
        assert lam_max == pytest.approx(expected[name][0], abs=1e-9)
        assert contains(c.intervals, lam_max)
        # the feasible set on the grid is [0, lambda_max]: feasibility is monotone here
        assert c.intervals == [(0.0, pytest.approx(lam_max))]
        above = c.lambdas > lam_max + 1e-12
        assert not np.any(c.feasible[above])
        assert c.violation[int(np.argmax(above))] == expected[name][1]
        # physics: more payload -> more torque and more base attitude disturbance (Figs. 10-11)
        assert np.all(np.diff(c.tau_max) > 0) and np.all(np.diff(c.phi_b_max) > 0)


def test_singular_points_are_labelled_on_the_printed_case(paper):
    c = constraint_curves(paper, 'A', [0.0, 0.02, 0.1, 0.5])
    assert c.status[0] == 'ok' and c.status[1] == 'infeasible'
    assert c.status[2:] == ['singular', 'singular']
    assert np.all(np.isnan(c.tau_max[2:])) and np.all(np.isnan(c.phi_b_max[2:]))
    assert np.all(c.raw.qdot_max[2:] > 100 * c.limits.qdot_max)
    assert not np.any(c.feasible[1:]) and c.intervals == [(0.0, 0.0)]
    assert set(c.status) <= set(STATUSES)


def test_classify_run_flags(variant):
    tr = tracker(variant, variant.configuration('A'), **FAST)
    ok = tr.simulate(variant.payload, 0.1, early_exit=False)
    lim = tr.limits
    assert classify_run(ok, lim) == 'ok'
    bad_tau = dataclasses.replace(ok, tau=ok.tau * 0 + 2e4 * lim.tau_max, feasible=False)
    assert classify_run(bad_tau, lim) == 'singular'
    nan_q = dataclasses.replace(ok, qdot=ok.qdot.copy())
    nan_q.qdot[3, 2] = np.nan
    assert classify_run(nan_q, lim) == 'singular'
    v = dataclasses.replace(tr.simulate(variant.payload, 0.9).violation,
                            kind=ConstraintKind.SINGULARITY)
    assert classify_run(dataclasses.replace(ok, violation=v, feasible=False), lim) == 'singular'
    assert classify_run(tr.simulate(variant.payload, 0.9, early_exit=False), lim) == 'infeasible'


def test_curves_validation(variant):
    with pytest.raises(ValueError, match='q_ini'):
        constraint_curves(variant, 'Z', [0.0])
    with pytest.raises(ValueError, match='q_ini'):
        constraint_curves(variant, np.zeros(3), [0.0])
    with pytest.raises(ValueError, match='lambdas'):
        constraint_curves(variant, 'A', [0.2, 0.1])
    with pytest.raises(ValueError, match='lambdas'):
        constraint_curves(variant, 'A', [0.0, 1.5])
    with pytest.raises(ValueError, match='task.bogus'):
        constraint_curves(fast(variant, {'bogus': 1}), 'A', [0.0])
    with pytest.raises(ValueError, match='rate_factor'):
        constraint_curves(variant, 'A', [0.0], singular=SingularBounds(rate_factor=0.5))
    with pytest.raises(ValueError, match='torque_factor'):
        SingularBounds(torque_factor=math.nan)
    with pytest.raises(ValueError, match='lambda_points'):
        lambda_grid(1)


def test_sweep_matches_independent_evaluation(variant, sweep_serial):
    r, calls = sweep_serial
    seeds = random_seeds(N_SWEEP, 1, variant.system.q_min, variant.system.q_max)
    assert np.all(seeds >= variant.system.q_min) and np.all(seeds <= variant.system.q_max)
    assert r.done == N_SWEEP and not r.canceled and r.ik_failures == 0
    assert [c.index for c in r.configurations] == list(range(N_SWEEP))
    assert [d for d, _, _ in calls] == list(range(1, N_SWEEP + 1))
    assert all(t == N_SWEEP for _, t, _ in calls)
    competent = [c for c in r.configurations if c.competent]
    assert 0 < len(competent) < N_SWEEP and r.incompetent == N_SWEEP - len(competent)
    for c in (r.configurations[0], competent[0]):
        assert np.array_equal(c.q_r, seeds[c.index])
        ik, tr = solve_seed(fast(variant), seeds[c.index])
        assert np.allclose(ik.q, c.q_ini)
        m = evaluate_mlcc(tr, variant.payload, variant.search)
        assert (m.lambda_max, m.competent) == (c.lambda_max, c.competent)
        for i, lam in enumerate(SWEEP_LAMBDAS):
            assert c.curves.feasible[i] == tr.simulate(variant.payload, lam).feasible
    # seed 1, configuration 11 is infeasible without payload (joint angle limit) but feasible
    # from lambda = 0.2: feasible sets need not start at 0, so the allowable range is a union
    # of the real feasible sets, not of [0, lambda_max]
    c11 = r.configurations[11]
    assert c11.competent and c11.curves.violation[0] == 'joint_angle'
    assert c11.curves.intervals[0][0] == pytest.approx(0.2)
    for c in r.configurations:                     # union logic against the pieces
        if c.competent:
            assert contains(r.attainable, c.lambda_max)
            assert contains(c.feasible_set, c.lambda_max)
            assert contains(r.allowable, c.lambda_max)
        for lo, hi in c.curves.intervals:
            assert contains(r.allowable, lo) and contains(r.allowable, hi)
    json.dumps(r.to_dict(), allow_nan=False)


def test_sweep_serial_equals_process_pool(sweep_serial):
    r, _ = sweep_serial
    with ProcessExecutor(2, scenario=SCEN) as ex:
        p = configuration_sweep(fast(SCEN), N_SWEEP, 1, SWEEP_LAMBDAS, ex, chunk_size=5)
    assert p.workers == 2
    assert p.attainable == r.attainable and p.allowable == r.allowable
    for a, b in zip(r.configurations, p.configurations, strict=True):
        assert a.index == b.index and a.lambda_max == b.lambda_max
        assert np.array_equal(a.q_ini, b.q_ini)
        assert a.binding == b.binding
        for key in ('tau_max', 'phi_b_max', 'feasible'):
            assert np.array_equal(getattr(a.curves, key), getattr(b.curves, key))


def test_sweep_json_and_csv_keep_their_keys(sweep_serial, tmp_path):
    """Users' files do not change: the keys of sweep.json and the CSV header are the old ones."""
    r, _ = sweep_serial
    write_sweep_outputs(r, tmp_path)
    data = json.loads((tmp_path / 'sweep.json').read_text())
    assert list(data) == SWEEP_KEYS
    assert data['done'] == N_SWEEP and len(data['configurations']) == N_SWEEP
    for d, c in zip(data['configurations'], r.configurations, strict=True):
        assert list(d) == CONFIGURATION_KEYS
        assert list(d['curves']) == CURVES_KEYS
        assert list(d['curves']['raw']) == RAW_KEYS
        assert list(d['curves']['limits']) == LIMIT_KEYS
        # ... holding the record's values (NaN as null)
        assert (d['index'], d['lambda_max'], d['binding']) == (c.index, c.lambda_max, c.binding)
        assert d['ik_ok'] is True and d['q_ini'] == c.q_ini.tolist()
        assert d['feasible_set'] == [list(iv) for iv in c.feasible_set]
        assert d['curves']['lambda'] == SWEEP_LAMBDAS.tolist()
        assert d['curves']['feasible'] == c.curves.feasible.tolist()
        assert d['curves']['status'] == c.curves.status
        assert d['curves']['violation_time'] == [None if math.isnan(t) else t
                                                 for t in c.curves.violation_time]
        assert d['curves']['limits']['qdot_max'] == c.curves.limits.qdot_max
        assert d['curves']['intervals'] == [list(iv) for iv in c.curves.intervals]
    summary = r.to_dict(include_curves=False)
    assert [list(d) for d in summary['configurations']] == [CONFIGURATION_KEYS[:-1]] * N_SWEEP
    rows = (tmp_path / 'sweep_curves.csv').read_text().splitlines()
    assert rows[0] == CSV_HEADER and len(rows) == 1 + N_SWEEP * SWEEP_LAMBDAS.size
    assert rows[1].startswith('#0,0,')


def test_results_round_trip_through_pickle(sweep_serial, curves_ab, variant):
    """Process pools and dask workers send the records back pickled."""
    r, _ = sweep_serial
    inert = inertia_sensitivity(fast(variant), 'A', 0.2, [0.5, 1.0])
    point = run_point(tracker(variant, variant.configuration('A'), **FAST), variant.payload, 0.1)
    far = fast(SCEN, {'ee_pose_ini': [100.0, 0.0, 0.0, 0.0, 0.0, 0.0], **FAST})
    failed = evaluate_configuration(far, 7, np.zeros(variant.system.n), [0.0, 0.5])
    assert not failed.ik_ok and failed.curves is None and failed.q_ini is None
    assert failed.index == 7 and failed.ik_message and not failed.competent
    objs = {ConfigurationRecord: [r.configurations[0], r.configurations[11], failed],
            ConstraintCurves: [curves_ab['A'][1], r.configurations[3].curves],
            SensitivityResult: [inert], CurvePoint: [point], type(r): [r]}
    for cls, items in objs.items():
        for obj in items:
            assert type(obj) is cls and dataclasses.is_dataclass(obj)
            back = pickle.loads(pickle.dumps(obj))
            assert type(back) is cls and back is not obj
            assert jsonable(back) == jsonable(obj) and json.dumps(jsonable(back))
    c = pickle.loads(pickle.dumps(curves_ab['B'][1]))
    assert isinstance(c.raw, PeakCurves) and isinstance(c.limits, LimitLines)
    assert np.array_equal(c.tau_max, curves_ab['B'][1].tau_max) and c.intervals
    assert pickle.loads(pickle.dumps(point)).raw == point.raw   # scalar fields: equality


def test_curve_point_reports_no_values_at_singular_points(paper):
    tr = tracker(paper, paper.configuration('A'))
    ok, sing = (run_point(tr, paper.payload, lam) for lam in (0.0, 0.5))
    assert isinstance(ok.raw, PeakValues) and ok.status == 'ok' and ok.values == ok.raw
    assert ok.violation == '' and math.isnan(ok.violation_time) and ok.lam == 0.0
    assert sing.status == 'singular' and not sing.feasible and sing.violation
    assert all(math.isnan(getattr(sing.values, k)) for k in RAW_KEYS)
    assert sing.raw.qdot_max > 100 * tr.limits.qdot_max.min()     # measured, kept in raw
    full = tr.simulate(paper.payload, 0.0, early_exit=False)
    assert ok.raw.tau_max == full.tau_max and ok.raw.phi_b_max == full.phi_b_max


def test_sweep_cancel_ik_failures_and_validation():
    # cancel() is polled before every configuration: the third poll stops the sweep after two.
    polls = itertools.chain([False, False], itertools.repeat(True))
    r = configuration_sweep(fast(SCEN), 5, 2, [0.0, 0.5], chunk_size=3,
                            cancel=lambda: next(polls))
    assert r.canceled and r.done == 0 and r.configurations == []   # the 3-chunk is discarded
    polls = itertools.chain([False, False], itertools.repeat(True))
    r = configuration_sweep(fast(SCEN), 5, 2, [0.0, 0.5], chunk_size=2,
                            cancel=lambda: next(polls))
    assert r.canceled and r.done == 2 and len(r.configurations) == 2
    far = fast(SCEN, {'ee_pose_ini': [100.0, 0.0, 0.0, 0.0, 0.0, 0.0], **FAST})
    f = configuration_sweep(far, 3, 1, [0.0, 0.5])
    assert f.ik_failures == 3 and f.failed_indices == [0, 1, 2]
    assert f.configurations == [] and f.attainable == [] and f.allowable == []
    for kw, name in [(dict(n_configurations=0), 'n_configurations'),
                     (dict(seed=-1), 'seed'), (dict(lambdas=[]), 'lambdas'),
                     (dict(problem=fast(SCEN, {'total_time': -1.0})), 'task.total_time'),
                     (dict(chunk_size=0), 'chunk_size'), (dict(cluster_gap=-1), 'cluster_gap')]:
        args = dict(problem=SCEN, n_configurations=2, seed=1, lambdas=[0.0])
        args.update(kw)
        with pytest.raises(ValueError, match=name):
            configuration_sweep(**args)


def test_inertia_sensitivity_against_explicit_payloads(variant):
    q_a = variant.configuration('A')
    ks = [0.05, 0.5, 1.0]
    r = inertia_sensitivity(fast(variant), 'A', None, ks)
    tr = tracker(variant, q_a, **FAST)
    lam = evaluate_mlcc(tr, variant.payload, variant.search).lambda_max
    assert r.lambda_source == 'mlcc' and r.lambda_value == lam
    assert r.mass == pytest.approx(lam * variant.payload.mass)
    p = variant.payload
    for i, k in enumerate(ks):
        # an independently built Payload with the principal moments scaled by k
        explicit = Payload(p.mass, k * p.principal_inertia, p.com, p.rotation, p.coefficients)
        run = tr.simulate(explicit, lam, early_exit=False)
        assert r.tau_max[i] == pytest.approx(run.tau_max, rel=1e-9)
        assert r.phi_b_max[i] == pytest.approx(run.phi_b_max, rel=1e-9)
        assert r.feasible[i] == run.feasible
    full = tr.simulate(variant.payload, lam, early_exit=False)
    assert r.tau_max[-1] == pytest.approx(full.tau_max, rel=1e-12)
    assert np.all(np.diff(r.tau_max) > 0)             # less inertia, less torque
    w = InertiaScaledPayload(p, 0.3)
    assert np.allclose(w.inertia_matrix_of(0.4), 0.3 * p.inertia_matrix_of(0.4))
    assert w.mass_of(0.4) == p.mass_of(0.4) and w.inertia_of(0.0) is None
    with pytest.raises(ValueError, match='coefficients'):
        inertia_sensitivity(variant, 'A', 0.1, [-1.0])
    with pytest.raises(ValueError, match='lam'):
        inertia_sensitivity(variant, 'A', 1.5, [1.0])


def check_png(path, min_bytes=5000):
    data = path.read_bytes()
    assert data[:8] == PNG and len(data) > min_bytes, path


def test_figures(tmp_path, curves_ab, variant, paper):
    curves = {k: c for k, (_, c) in curves_ab.items()}
    curves['paper A'] = constraint_curves(paper, 'A', curves['A'].lambdas)   # singular marks
    files = plot_constraint_curves(curves, tmp_path, 'c')
    files += plot_constraint_curves(curves, tmp_path, 'u', shade='union')
    inert = {'A': inertia_sensitivity(fast(variant), 'A', 0.2, [0.1, 0.5, 1.0])}
    files += plot_inertia_sensitivity(inert, tmp_path)
    files.append(plot_pso_history({'max': [0.1, 0.2, 0.2, 0.3], 'min': [0.5, 0.4, 0.4, 0.3]},
                                  tmp_path / 'pso.png'))
    files.append(plot_attainable([0.08, 0.1, 0.4, 0.45, 0.6], [(0.08, 0.1), (0.4, 0.45),
                                                                (0.6, 0.6)],
                                 [(0.0, 0.1), (0.38, 0.6)], tmp_path / 'att.png'))
    assert len(files) == 8
    for f in files:
        check_png(f)
    with pytest.raises(ValueError, match='shade'):
        plot_constraint_curves(curves, tmp_path, shade='x')


def test_cli_runs_and_writes_outputs(tmp_path, capsys):
    out = tmp_path / 'o'
    common = ['--lambda-points', '6', '--dt', '0.5', '--output', str(out), '--quiet']
    assert main(['curves', '--configuration', 'A', *common]) == 0
    assert 'A: lambda_max' in capsys.readouterr().out
    data = json.loads((out / 'curves.json').read_text())
    assert len(data['curves']['A']['lambda']) == 6
    assert list(data) == ['scenario', 'task_overrides', 'summary', 'curves']
    assert list(data['curves']['A']) == CURVES_KEYS
    assert list(data['summary']['A']) == ['lambda_max', 'competent', 'binding', 'intervals',
                                          'singular_points']
    assert (out / 'curves.csv').read_text().splitlines()[0] == CSV_HEADER
    assert len((out / 'curves.csv').read_text().splitlines()) == 7
    check_png(out / 'curves_fig10_phi_b_max.png')
    assert main(['sweep', '--configurations', '2', '--workers', '1', *common]) == 0
    text = capsys.readouterr().out
    assert 'attainable lambda_max' in text and 'allowable payload range' in text
    sweep = json.loads((out / 'sweep.json').read_text())
    assert sweep['done'] == 2 and list(sweep) == SWEEP_KEYS
    assert [list(c) for c in sweep['configurations']] == [CONFIGURATION_KEYS] * 2
    check_png(out / 'sweep_attainable.png')
    assert main(['inertia', '--configuration', 'B', '--lambda', '0.3', '--coefficients',
                 '0.1', '1', *common]) == 0
    check_png(out / 'inertia_fig13_tau_max.png')
    inert = json.loads((out / 'inertia.json').read_text())
    assert list(inert) == ['scenario', 'task_overrides', 'results']
    assert list(inert['results']['B']) == INERTIA_KEYS
    assert list(inert['results']['B']['raw']) == RAW_KEYS
    assert inert['results']['B']['coefficient'] == [0.1, 1.0]


@pytest.mark.parametrize('argv, message', [
    (['curves', '--lambda-points', '1'], 'lambda-points'),
    (['curves', '--configuration', 'Z'], "unknown 'Z'"),
    (['curves', '--scenario', 'no_such_scenario'], 'scenario'),
    (['sweep', '--workers', '-1'], 'workers'),
    (['sweep', '--configurations', 'many'], 'configurations'),
    (['inertia', '--lambda', '2'], 'lambda'),
    (['frobnicate'], 'invalid choice'),
    ([], 'required'),
])
def test_cli_bad_arguments(argv, message, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main([*argv, '--output', str(tmp_path)] if argv and argv[0] != 'frobnicate' else argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err and 'Traceback' not in err


def test_cli_runtime_error_is_a_message(tmp_path, capsys):
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    rc = main(['curves', '--configuration', 'A', '--lambda-points', '2', '--dt', '0.5',
               '--output', str(blocker / 'sub')])
    assert rc == 2 and 'ffsm_study: error' in capsys.readouterr().err
