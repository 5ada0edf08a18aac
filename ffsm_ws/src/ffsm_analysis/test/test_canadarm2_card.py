"""doc/canadarm2_card.py (docs/robots.md, "Canadarm2 on the ISS: capacity card") on its quick set.

The card's figures are checked against laws they must obey, each independent of the search:

* torque-bound (1 m): the payload torque is ``m a L`` with ``a = 16 d / (3 T^2)`` (trapezoid),
  so the capacity scales as T^2 (30 s -> 60 s: x4, within 2 %: the arm's own inertia and the
  velocity terms are under 1 % of the limit) and equals the first-order estimate with the lever
  of the binding joint's axis (within 3 %);
* attitude-bound (10 m): zero momentum makes the station's rotation a function of the path, not
  of the speed, so the capacity is the same at 120 s and 240 s (0.5 %), and the momentum
  estimate of the rotation (no inverse kinematics) matches the simulation (2 %);
* the reported binding family is the one with the smallest capacity alone (one search each);
* the documentation's table (docs/robots.md) holds the figures the script prints (0.2 %).
"""

import importlib.util
from pathlib import Path
import re
import sys

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / 'doc' / 'canadarm2_card.py'
README = Path(__file__).resolve().parents[4] / 'docs' / 'robots.md'   # the card's page


def _load():
    spec = importlib.util.spec_from_file_location('ffsm_canadarm2_card', SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


card = _load()


@pytest.fixture(scope='module')
def quick():
    return card.run(card.QUICK)


def _row(out, d, t):
    return next(r for r in out['rows'] if r['distance'] == d and r['duration'] == t)


def test_binding_family_is_the_smallest_family_alone(quick):
    for r in quick['rows']:
        fam = r['family_t']
        smallest = min(fam, key=fam.get)
        assert r['binding'].startswith(smallest), r
        assert r['capacity_t'] == pytest.approx(fam[smallest], rel=2e-3)


def test_one_metre_is_torque_bound_and_scales_with_duration_squared(quick):
    short, long_ = _row(quick, 1.0, 30.0), _row(quick, 1.0, 60.0)
    for r in (short, long_):
        assert r['binding'] == 'joint_torque Shoulder_Yaw'
    assert long_['capacity_t'] / short['capacity_t'] == pytest.approx(4.0, rel=0.02)
    for f in quick['first_order']:
        assert f['capacity_estimate_t'] == pytest.approx(f['capacity_measured_t'], rel=0.03)
        assert f['payload_torque_Nm'] == pytest.approx(f['payload_torque_estimate_Nm'],
                                                       rel=0.03)
        assert f['arm_own_torque_Nm'] < 0.02 * 2332.0


def test_ten_metres_is_attitude_bound_whatever_the_duration(quick):
    a, b = _row(quick, 10.0, 120.0), _row(quick, 10.0, 240.0)
    for r in (a, b):
        assert r['binding'].startswith('base_attitude')
        assert r['phi_b_max_deg'] == pytest.approx(5.0, abs=0.01)
        assert r['rotation_est_deg'] == pytest.approx(r['rotation_sim_deg'], rel=0.02)
    assert a['capacity_t'] == pytest.approx(b['capacity_t'], rel=5e-3)


def test_rated_payload_over_one_metre_matches_the_first_order_time(quick):
    measured = quick['rated_1m_s']
    estimate = quick['rated_1m_estimate_s']['trapezoid, lever of the model']
    assert 30.0 < measured < 60.0
    assert measured == pytest.approx(estimate, rel=0.03)


def test_documented_card_holds_the_measured_figures(quick):
    text = README.read_text()
    section = text[text.index('## Canadarm2 on the ISS: capacity card'):]
    for r in quick['rows']:
        m = re.search(rf"\| {r['distance']:g} m \| {r['duration']:g} s \| ([0-9.]+) t \|",
                      section)
        assert m, f"docs/robots.md card has no row for {r['distance']} m, {r['duration']} s"
        assert float(m.group(1)) == pytest.approx(r['capacity_t'], rel=2e-3)
    m = re.search(r'116 t over 1 m[^\n]*?([0-9.]+) s', section)
    assert m and float(m.group(1)) == pytest.approx(quick['rated_1m_s'], abs=0.5)
