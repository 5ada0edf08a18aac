"""Load-carrying capacity analysis (Section 5.3, Figures 10-13) against independent runs.

Curves use the scenario's own 0.1 s control period (a full run is ~25 ms); the sweep uses
``dt = 0.5 s`` (161 samples) to stay cheap.
"""

import dataclasses
import itertools
import json

import numpy as np
import pytest

from ffsm_analysis.config import load_scenario
from ffsm_analysis.constraints import ConstraintKind
from ffsm_analysis.curves import (
    STATUSES,
    InertiaScaledPayload,
    classify_run,
    constraint_curves,
    inertia_sensitivity,
    lambda_grid,
)
from ffsm_analysis.figures import (
    plot_attainable,
    plot_constraint_curves,
    plot_inertia_sensitivity,
    plot_pso_history,
)
from ffsm_analysis.initial_configuration import solve_seed
from ffsm_analysis.intervals import contains
from ffsm_analysis.mlcc import evaluate_mlcc
from ffsm_analysis.parallel import ProcessExecutor
from ffsm_analysis.payload import Payload
from ffsm_analysis.study import main
from ffsm_analysis.sweeps import configuration_sweep, random_seeds
from ffsm_analysis.tracking import TrajectoryTracker

SCEN = 'variant_base_inertia'
FAST = {'dt': 0.5}
SWEEP_LAMBDAS = np.linspace(0.0, 1.0, 6)
N_SWEEP = 12
PNG = b'\x89PNG\r\n\x1a\n'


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
    r = configuration_sweep(SCEN, N_SWEEP, 1, SWEEP_LAMBDAS, task_overrides=FAST,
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
    with pytest.raises(ValueError, match='task_overrides'):
        constraint_curves(variant, 'A', [0.0], task_overrides={'bogus': 1})
    with pytest.raises(ValueError, match='rate_factor'):
        constraint_curves(variant, 'A', [0.0], rate_factor=0.5)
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
        ik, tr = solve_seed(variant, seeds[c.index], FAST)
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
        p = configuration_sweep(SCEN, N_SWEEP, 1, SWEEP_LAMBDAS, ex, task_overrides=FAST,
                                chunk_size=5)
    assert p.workers == 2
    assert p.attainable == r.attainable and p.allowable == r.allowable
    for a, b in zip(r.configurations, p.configurations, strict=True):
        assert a.index == b.index and a.lambda_max == b.lambda_max
        assert np.array_equal(a.q_ini, b.q_ini)
        assert a.binding == b.binding
        for key in ('tau_max', 'phi_b_max', 'feasible'):
            assert np.array_equal(getattr(a.curves, key), getattr(b.curves, key))


def test_sweep_cancel_ik_failures_and_validation():
    # cancel() is polled before every configuration: the third poll stops the sweep after two.
    polls = itertools.chain([False, False], itertools.repeat(True))
    r = configuration_sweep(SCEN, 5, 2, [0.0, 0.5], task_overrides=FAST, chunk_size=3,
                            cancel=lambda: next(polls))
    assert r.canceled and r.done == 0 and r.configurations == []   # the 3-chunk is discarded
    polls = itertools.chain([False, False], itertools.repeat(True))
    r = configuration_sweep(SCEN, 5, 2, [0.0, 0.5], task_overrides=FAST, chunk_size=2,
                            cancel=lambda: next(polls))
    assert r.canceled and r.done == 2 and len(r.configurations) == 2
    far = {'ee_pose_ini': [100.0, 0.0, 0.0, 0.0, 0.0, 0.0], **FAST}
    f = configuration_sweep(SCEN, 3, 1, [0.0, 0.5], task_overrides=far)
    assert f.ik_failures == 3 and f.failed_indices == [0, 1, 2]
    assert f.configurations == [] and f.attainable == [] and f.allowable == []
    for kw, name in [(dict(n_configurations=0), 'n_configurations'),
                     (dict(seed=-1), 'seed'), (dict(lambdas=[]), 'lambdas'),
                     (dict(task_overrides={'bogus': 1}), 'task_overrides'),
                     (dict(chunk_size=0), 'chunk_size'), (dict(cluster_gap=-1), 'cluster_gap')]:
        args = dict(scenario_name=SCEN, n_configurations=2, seed=1, lambdas=[0.0])
        args.update(kw)
        with pytest.raises(ValueError, match=name):
            configuration_sweep(**args)


def test_inertia_sensitivity_against_explicit_payloads(variant):
    q_a = variant.configuration('A')
    ks = [0.05, 0.5, 1.0]
    r = inertia_sensitivity(variant, 'A', None, ks, task_overrides=FAST)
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
    inert = {'A': inertia_sensitivity(variant, 'A', 0.2, [0.1, 0.5, 1.0], task_overrides=FAST)}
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
    assert len((out / 'curves.csv').read_text().splitlines()) == 7
    check_png(out / 'curves_fig10_phi_b_max.png')
    assert main(['sweep', '--configurations', '2', '--workers', '1', *common]) == 0
    text = capsys.readouterr().out
    assert 'attainable lambda_max' in text and 'allowable payload range' in text
    assert json.loads((out / 'sweep.json').read_text())['done'] == 2
    check_png(out / 'sweep_attainable.png')
    assert main(['inertia', '--configuration', 'B', '--lambda', '0.3', '--coefficients',
                 '0.1', '1', *common]) == 0
    check_png(out / 'inertia_fig13_tau_max.png')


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
