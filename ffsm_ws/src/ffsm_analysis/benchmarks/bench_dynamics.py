"""Cost of one free-floating kinematics + dynamics step of the paper's 7-DOF arm, with breakdown.

Run from the package root: ``python benchmarks/bench_dynamics.py [--repeats N]``.  Prints the
median wall time of each operation in microseconds (no assertions).
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
import time

import numpy as np
import pinocchio as pin
from scipy.linalg import cho_factor, cho_solve

ROOT = Path(__file__).resolve().parents[1]
try:
    import ffsm_analysis  # noqa: F401
except ImportError:
    sys.path.insert(0, str(ROOT))

from ffsm_analysis.model.description import build_model, load_description  # noqa: E402
from ffsm_analysis.model.free_floating import FreeFloatingManipulator  # noqa: E402
from ffsm_analysis.model.payload import paper_payload  # noqa: E402

Q_A_DEG = [-43.64, -30.52, -8.78, -80.62, 95.05, -155.86, 53.02]


def median_us(fn, repeats: int, inner: int = 20) -> float:
    """Median over ``repeats`` batches of the per-call time of ``fn`` (microseconds)."""
    fn()
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        samples.append((time.perf_counter() - t0) / inner)
    return 1e6 * float(np.median(samples))


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--repeats', type=int, default=200, help='timed batches per operation')
    args = ap.parse_args(argv)

    s = FreeFloatingManipulator(build_model(load_description(ROOT / 'models' / 'paper_7dof.yaml')))
    s.set_payload(paper_payload(), 0.5)
    model, data, ee = s.model, s.data, s.ee_id
    rng = np.random.default_rng(0)
    q = s.configuration(np.deg2rad(Q_A_DEG))
    qd = rng.uniform(-0.02, 0.02, s.n)
    qdd = rng.uniform(-0.01, 0.01, s.n)
    v = s.velocity(q, qd)
    dt = 0.01

    m = pin.crba(model, data, q).copy()
    j = pin.computeFrameJacobian(model, data, q, ee, pin.LOCAL_WORLD_ALIGNED).copy()
    j_bm = -cho_solve(cho_factor(m[:6, :6]), m[:6, 6:])
    j_star = j[:, 6:] + j[:, :6] @ j_bm
    h = pin.nonLinearEffects(model, data, q, v).copy()
    x_dot = rng.normal(size=6)

    def normal_equation():
        return j_star.T @ np.linalg.solve(j_star @ j_star.T, x_dot)

    def id_solve():
        a_b = -np.linalg.solve(m[:6, :6], m[:6, 6:] @ qdd + h[:6])
        return m[6:, :6] @ a_b + m[6:, 6:] @ qdd + h[6:]

    rows = [
        ('pin.crba', lambda: pin.crba(model, data, q)),
        ('pin.computeFrameJacobian (LWA)',
         lambda: pin.computeFrameJacobian(model, data, q, ee, pin.LOCAL_WORLD_ALIGNED)),
        ('J* solve (cho_factor/cho_solve + product)',
         lambda: j[:, 6:] + j[:, :6] @ -cho_solve(cho_factor(m[:6, :6]), m[:6, 6:])),
        ('pinv: np.linalg.pinv(J*) @ xdot', lambda: np.linalg.pinv(j_star) @ x_dot),
        ('pinv: normal equation J*^T (J* J*^T)^-1 xdot', normal_equation),
        ('pin.nonLinearEffects', lambda: pin.nonLinearEffects(model, data, q, v)),
        ('ID solve (base acc + torques)', id_solve),
        ('pin.integrate', lambda: pin.integrate(model, q, v * dt)),
        ('s.generalized_jacobian(q) [whole]', lambda: s.generalized_jacobian(q)),
        ('s.inverse_dynamics(q, v, qdd) [whole]', lambda: s.inverse_dynamics(q, v, qdd)),
        ('s.velocity(q, qd) [whole]', lambda: s.velocity(q, qd)),
        ('s.forward_dynamics (ABA) [whole]', lambda: s.forward_dynamics(q, v, qdd)),
    ]
    print(f'ffsm_analysis dynamics benchmark: {model.name}, n = {s.n}, nv = {model.nv}, '
          f'payload lambda = 0.5, {args.repeats} x 20 calls, pinocchio {pin.__version__}')
    print(f'{"operation":<48} {"median [us]":>12}')
    print('-' * 61)
    times = {}
    for name, fn in rows:
        times[name] = median_us(fn, args.repeats)
        print(f'{name:<48} {times[name]:>12.2f}')
    print('-' * 61)
    step = sum(times[k] for k, _ in rows[:3]) + times[rows[4][0]] + sum(
        times[k] for k, _ in rows[5:8])
    print(f'{"sum of one step (crba..integrate, normal eq.)":<48} {step:>12.2f}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
