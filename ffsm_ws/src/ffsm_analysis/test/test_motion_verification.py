"""Every sample of a received motion is checked against the model (issue #31, R1).

The forgeries of the issue passed the old check (momentum at 40 evenly spaced samples): each
test shows that first (``momentum_drift(..., samples=40)`` within the tolerance), then that
:func:`verify_motion` refuses it, naming where.  The genuine motion is a tracking run of the
model itself (variant_base_inertia, configuration B, lambda 0.3: 801 samples, feasible).
"""

import time

import numpy as np
import pytest

from ffsm_analysis.capacity.mlcc import check_feasibility
from ffsm_analysis.motion.plan_check import (
    MOMENTUM_TOLERANCE,
    MotionRejected,
    momentum_drift,
    verify_motion,
)
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.scenario.config import load_scenario

LAM = 0.3


@pytest.fixture(scope='module')
def genuine():
    sc = load_scenario('variant_base_inertia')
    task = sc.task(sc.configuration('B'))
    res = check_feasibility(TrajectoryTracker(sc.system, task, sc.limits), sc.payload, LAM)
    assert res.complete and res.feasible and res.times.size == 801
    return {'system': sc.system, 'payload': sc.payload.inertia_of(LAM), 'times': res.times,
            'q': res.q.copy(), 'qdot': res.qdot.copy(), 'base': res.base.copy(),
            'base_twist': res.base_velocity()}


def _copy(m):
    return {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in m.items()}


def _old_check_passes(m):
    """The check before the fix: momentum at 40 evenly spaced samples."""
    drift = momentum_drift(m['system'], m['base'], m['q'], m['qdot'], m['base_twist'],
                           m['payload'], samples=40)
    return drift <= MOMENTUM_TOLERANCE


def _verify(m):
    return verify_motion(m['system'], m['times'], m['q'], m['qdot'], m['base'],
                         m['base_twist'], m['payload'])


def _unchecked_by_the_old_check(k):
    picks = set(np.unique(np.linspace(0, k - 1, 40).round().astype(int)).tolist())
    return np.array([i for i in range(k) if i not in picks])


def test_the_genuine_motion_passes_every_sample(genuine):
    t0 = time.perf_counter()
    errors = _verify(genuine)
    elapsed = time.perf_counter() - t0
    # Rounding only (the tracking integrates exactly what is checked): ~1e-14 each.
    assert max(errors.values()) < 1e-10, errors
    assert elapsed < 10.0            # a generous bound; 0.26-0.34 s measured (2 cores at load 7)


def test_zero_velocities_that_move_are_rejected(genuine):
    m = _copy(genuine)
    m['qdot'][:] = 0.0
    m['base_twist'][:] = 0.0
    assert _old_check_passes(m)                     # drift 0: accepted before the fix
    with pytest.raises(MotionRejected, match='not those of the positions'):
        _verify(m)


def test_samples_beyond_the_checked_40_are_checked(genuine):
    k = genuine['times'].size
    others = _unchecked_by_the_old_check(k)
    assert others.size == k - 40
    m = _copy(genuine)
    m['q'][others] += 0.02                           # a different motion at 761 samples
    assert _old_check_passes(m)
    with pytest.raises(MotionRejected, match='Eq. 11'):
        _verify(m)
    b = _copy(genuine)                               # the base path alone altered
    b['base'][others, :3] += 0.01
    assert _old_check_passes(b)
    with pytest.raises(MotionRejected, match='Eq. 13'):
        _verify(b)


def test_momentum_is_checked_where_the_steps_cannot_see(genuine):
    """The last sample's velocity enters no step (Eq. 11): its momentum is still checked."""
    m = _copy(genuine)
    m['qdot'][-1, 2] += 1e-3
    with pytest.raises(MotionRejected, match='momentum not conserved'):
        _verify(m)


def test_joint_values_outside_the_limits_are_rejected(genuine):
    m = _copy(genuine)
    i = int(_unchecked_by_the_old_check(m['times'].size)[100])
    m['q'][i, 3] = 100.0
    assert _old_check_passes(m)
    with pytest.raises(MotionRejected, match=r"joint 'joint4' = 100 rad is outside its limits"):
        _verify(m)
    m['q'][i, 3] = np.nan
    with pytest.raises(MotionRejected, match='finite'):
        _verify(m)
