"""Main job: the paper's case study through the ROS 2 services (``make demo``).

Starts an analysis node for the printed case (namespace ``/ffsm``), one for the labelled variant
(``/ffsm_variant``: base inertia x 100) and a planner node, calls ``evaluate_mlcc`` for the
configurations A and B, prints the results beside the paper's, saves the motion figures
(paper Figures 6-9) as PNG and checks that the planner published the motion.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import numpy as np
import rclpy
from trajectory_msgs.msg import JointTrajectory

from ffsm_analysis.model.scene import motion_scene
from ffsm_analysis.motion.estimates import base_rotation_estimate
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.nodes.analysis_node import LATCHED
from ffsm_analysis.nodes.conversions import duration_to_sec
from ffsm_analysis.scenario.config import load_scenario
from ffsm_analysis.study.plots import animate_motion, motion_figures
from ffsm_msgs.msg import MlccResult
from ffsm_msgs.srv import EvaluateMlcc

PAPER = {'A': dict(lam=0.6103, tonnes=18.31, binding='joint_torque', tau=499.43, phi=4.77),
         'B': dict(lam=0.0753, tonnes=2.26, binding='base_attitude', tau=math.nan, phi=4.98)}
SCENARIOS = (('paper', '/ffsm', 'printed case'),
             ('variant_base_inertia', '/ffsm_variant', 'variant: base inertia x100'))


def start_nodes(log_dir: Path) -> list[subprocess.Popen]:
    """Start the nodes as separate processes (as a launch file would)."""
    procs = []
    specs = [('analysis_node', scen, ns) for scen, ns, _ in SCENARIOS]
    specs.append(('planner_node', 'paper', '/ffsm'))
    for exe, scen, ns in specs:
        log = open(log_dir / f'{exe}{ns.replace("/", "_")}.log', 'w')  # noqa: SIM115
        procs.append(subprocess.Popen(
            [sys.executable, '-m', f'ffsm_analysis.nodes.{exe}', '--ros-args',
             '-p', f'scenario:={scen}', '-r', f'__ns:={ns}'],
            stdout=log, stderr=subprocess.STDOUT, env=dict(os.environ, PYTHONUNBUFFERED='1')))
    return procs


def motion_arrays(msg: MlccResult) -> dict[str, np.ndarray]:
    """Arrays for :func:`plots.motion_figures` from the result's MotionPlan."""
    pts = msg.motion.joint_trajectory.points
    return {'t': np.array([duration_to_sec(p.time_from_start) for p in pts]),
            'q': np.array([p.positions for p in pts]),
            'qdot': np.array([p.velocities for p in pts]),
            'tau': np.array([p.effort for p in pts]),
            'euler': np.array(msg.motion.base_attitude_euler).reshape(-1, 3)}


def animation(msg: MlccResult, out: Path) -> Path:
    """GIF of the free-floating arm carrying the payload at lambda_max (variant, B)."""
    sc = load_scenario('variant_base_inertia')
    pts = msg.motion.joint_trajectory.points
    base = np.array([[tf.translation.x, tf.translation.y, tf.translation.z, tf.rotation.x,
                      tf.rotation.y, tf.rotation.z, tf.rotation.w]
                     for tf in (p.transforms[0] for p in msg.motion.base_trajectory.points)])
    scene = motion_scene(sc.system, [duration_to_sec(p.time_from_start) for p in pts],
                         np.array([p.positions for p in pts]), base, sc.payload.com)
    return animate_motion(scene, out / 'variant_motion.gif',
                          f'variant B, lambda_max {msg.lambda_max:.2f} '
                          f'({msg.payload_mass / 1e3:.1f} t)')


def call(node, client, request, timeout: float):
    """Blocking service call with a timeout (the node is spun here)."""
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
    if not future.done():
        raise TimeoutError(f'{client.srv_name}: no answer within {timeout} s')
    return future.result()


def row(label: str, r: MlccResult) -> str:
    """One table row."""
    b = r.binding
    return (f'{label:<28} {r.lambda_max:>9.4f} {r.payload_mass / 1e3:>8.2f}  '
            f'{b.kind_name + " " + b.name:<26} {b.time:>6.1f} {r.tau_max:>8.2f} '
            f'{math.degrees(r.phi_b_max):>7.2f} {duration_to_sec(r.compute_time):>7.2f} '
            f'{r.evaluations:>5d}')


def main(argv: list[str] | None = None) -> int:
    """Run the demo; exit status 0 when every call succeeded."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--output', default='ffsm_output', help='folder for figures and logs')
    ap.add_argument('--timeout', type=float, default=120.0, help='per service call [s]')
    args = ap.parse_args(argv)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    procs = start_nodes(out)
    rclpy.init()
    node = rclpy.create_node('ffsm_demo')
    ok = True
    try:
        results: dict[tuple[str, str], MlccResult] = {}
        for scen, ns, _ in SCENARIOS:
            cli = node.create_client(EvaluateMlcc, f'{ns}/evaluate_mlcc')
            if not cli.wait_for_service(timeout_sec=60.0):
                raise TimeoutError(f'{ns}/evaluate_mlcc did not come up (see {out}/*.log)')
            for conf in ('A', 'B'):
                req = EvaluateMlcc.Request(include_motion=True)
                req.task.named_configuration = conf
                res = call(node, cli, req, args.timeout).result
                if res.error_code != MlccResult.NONE:
                    ok = False
                    print(f'{ns} {conf}: error {res.error_code}: {res.error_msg}')
                results[(scen, conf)] = res
        header = (f'{"case":<28} {"lam_max":>9} {"mass[t]":>8}  {"binding constraint":<26} '
                  f'{"t[s]":>6} {"tau_max":>8} {"phi_b":>7} {"time[s]":>7} {"evals":>5}')
        print('\nMaximum load-carrying capacity, task of Section 5.2 (phi_b in deg)')
        print(header)
        print('-' * len(header))
        for conf, p in PAPER.items():
            tau = '' if math.isnan(p['tau']) else f'{p["tau"]:.2f}'
            print(f'{"paper, " + conf:<28} {p["lam"]:>9.4f} {p["tonnes"]:>8.2f}  '
                  f'{p["binding"]:<26} {"":>6} {tau:>8} {p["phi"]:>7.2f}')
        for (scen, conf), r in results.items():
            label = dict((s, d) for s, _, d in SCENARIOS)[scen]
            print(row(f'{label}, {conf}', r))
        print('\nThe printed case is degenerate (base inertia 7.5e4 kg m^2): see README, '
              '"Results versus the paper".')
        for scen, _, label in SCENARIOS:
            sc = load_scenario(scen)
            tr = TrajectoryTracker(sc.system, sc.task(sc.configuration('A')), sc.limits)
            est = math.degrees(base_rotation_estimate(tr, sc.payload, PAPER['A']['lam']))
            print(f'momentum estimate, {label}: carrying the paper\'s lambda = '
                  f'{PAPER["A"]["lam"]} forces ~{est:.1f} deg of base rotation (limit 5 deg)')
        for scen, _, label in SCENARIOS:
            motions = {f'{c} (lambda = {results[(scen, c)].lambda_max:.4f})':
                       motion_arrays(results[(scen, c)]) for c in ('A', 'B')}
            files = motion_figures(motions, out, scen, limits={
                'qdot': math.radians(1.0), 'tau': 500.0, 'euler': math.radians(5.0)})
            print(f'{label}: figures ' + ', '.join(str(f) for f in files))
        gif = animation(results[('variant_base_inertia', 'B')], out)
        print(f'animation of the variant, B at lambda_max: {gif}')
        # The planner republishes the motion of each /ffsm result on its latched topic.
        got = []
        node.create_subscription(JointTrajectory, '/ffsm/joint_trajectory', got.append, LATCHED)
        deadline = time.monotonic() + 20.0
        while not got and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        if got:
            print(f'planner: /ffsm/joint_trajectory latched with {len(got[-1].points)} points')
        else:
            ok = False
            print('planner: no trajectory received on /ffsm/joint_trajectory')
    except Exception as exc:  # noqa: BLE001 - report and exit non-zero
        print(f'demo failed: {exc}')
        ok = False
    finally:
        node.destroy_node()
        rclpy.shutdown()
        for p in procs:
            p.send_signal(signal.SIGINT)
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
    return 0 if ok else 1


if __name__ == '__main__':
    raise SystemExit(main())
