"""README commands are tests: the `ros2 ...` lines of README.md and of the documentation pages
(``docs/*.md``, in the order of ``mkdocs.yml``'s nav) run verbatim with the real CLI.

The first `ros2 launch` line (the README's) starts the nodes (in its own process group, in a
temporary working folder), every other `ros2 ...` command of the bash blocks runs against them
with a bounded timeout, and the launch is stopped with SIGINT, as Ctrl-C would, and must end
cleanly. Substitutions (the only ones; docs/ros.md says so): the optimization and the sweep
run with ``particles: 4``, ``generations: 2``, ``configurations: 3``, ``lambda_grid_points: 11``
and ``budget: 12``.

Needs the real ``ros2`` (``make test`` installs it from ``../shared/ros2cli``); skipped with the
reason otherwise.
"""

import os
from pathlib import Path
import re
import shlex
import shutil
import signal
import subprocess
import time

from conftest import separate_domain_env
import pytest

README = Path(__file__).resolve().parents[4] / 'README.md'
DOCS = README.parent / 'docs'
ENV = separate_domain_env(1)      # the launched graph and the CLI: a domain of their own
ROS2 = shutil.which('ros2')
SUBSTITUTIONS = [(r'particles: \d+', 'particles: 4'), (r'generations: \d+', 'generations: 2'),
                 (r'configurations: \d+', 'configurations: 3'),
                 (r'lambda_grid_points: \d+', 'lambda_grid_points: 11'),
                 (r'budget: \d+', 'budget: 12')]

pytestmark = pytest.mark.skipif(
    ROS2 is None or not README.is_file(),
    reason='no ros2 CLI: ../shared/ros2cli is absent (make test installs it from there) and no '
           'ros2 is on PATH' if ROS2 is None else f'no README at {README}')


def readme_commands(text: str) -> list[str]:
    """Complete shell commands of the README's bash blocks that start with ``ros2`` or
    ``timeout N ros2`` (continuation lines and multi-line quotes joined, comments dropped)."""
    out = []
    for block in re.findall(r'```bash\n(.*?)```', text, re.S):
        pending = ''
        for line in block.splitlines():
            if not pending and (not line.strip() or line.lstrip().startswith('#')):
                continue
            pending += line + '\n'
            try:
                words = shlex.split(pending, comments=True)
            except ValueError:       # an open quote: the command goes on
                continue
            if pending.rstrip().endswith('\\'):
                continue
            cmd, pending = pending.strip(), ''
            if words[:1] == ['ros2'] or (words[:1] == ['timeout'] and words[2:3] == ['ros2']):
                out.append(cmd)
    return out


def documentation_commands() -> list[str]:
    """The commands of README.md, then of the documentation pages in the site's nav order.

    A page with a ``ros2 launch`` line of its own (the robot of "Analyze your own robot") comes
    after the others: the commands of a page without one run against the README's launch.
    """
    import yaml

    def pages(entries):
        for e in entries:
            for v in e.values():
                yield from (pages(v) if isinstance(v, list) else [v])

    nav = yaml.safe_load((README.parent / 'mkdocs.yml').read_text())['nav']
    per_page = [readme_commands((DOCS / p).read_text()) for p in pages(nav)]
    own = [c for c in per_page if any(x.startswith('ros2 launch ') for x in c)]
    rest = [c for c in per_page if c not in own]
    return [x for c in [readme_commands(README.read_text())] + rest + own for x in c]


def test_readme_commands_found():
    cmds = documentation_commands()
    launches = [c for c in cmds if c.startswith('ros2 launch ')]
    assert launches[0] == 'ros2 launch ffsm_analysis ffsm.launch.py scenario:=variant_base_inertia'
    assert len(launches) == 2 and 'namespace:=mine' in launches[1]     # "Analyze your own robot"
    assert len(cmds) >= 14, cmds
    assert sum('ee_trajectory' in c for c in cmds) == 1
    assert sum(c.startswith('ros2 run ffsm_analysis ffsm_mount ') for c in cmds) == 1
    assert sum('/describe_robot' in c for c in cmds) == 2
    assert sum('ee_displacement' in c for c in cmds) == 1
    assert sum('/capacity_vs_duration' in c for c in cmds) == 1
    assert sum('/optimize_trajectory' in c for c in cmds) == 1
    assert sum('/time_optimal_timing' in c for c in cmds) == 1
    assert sum('/compute_atlas' in c for c in cmds) == 1


def _expect(cmd: str, out: str, cwd: Path) -> None:
    """What each README command must answer (besides exit status 0)."""
    if 'ffsm_mount' in cmd:          # files, no node: the written scenario loads and is mounted
        from ffsm_analysis.scenario.config import load_scenario

        out_dir = cwd / shlex.split(cmd)[-1]
        sc = load_scenario(next(out_dir.glob('*_mounted.yaml')))
        assert sc.system.n == 7 and sc.warnings == [], out[-2000:]
        assert abs(sc.system.model.inertias[1].mass - (418190.0 + 243.66)) < 1e-6, out[-2000:]
        return
    assert 'error_code=0' in out or 'error_code: 0' in out or 'echo' in cmd, out[-2000:]
    if '/ffsm/describe_robot' in cmd:
        assert "configuration='B'" in out and "euler_convention='ZYX" in out, out[-2000:]
        assert "name='joint7', type='revolute'" in out and "q_min_source='scenario'" in out
        # B puts the end effector at the paper's x_e_ini, -4.55 m in x (printed to 0.01 m)
        x = float(re.search(r'ee_pose=geometry_msgs.msg.Pose\(position=geometry_msgs.msg.Point'
                            r'\(x=([-0-9.e]+)', out).group(1))
        assert abs(x + 4.55) < 2e-3, out[-2000:]
    elif '/mine/describe_robot' in cmd:
        assert "end_effector_frame='EE_Link'" in out and "type='continuous'" in out, out[-2000:]
        assert "qdot_max=1.7976931348623157e+308" in out and 'warnings=[' in out, out[-2000:]
    elif '/mine/evaluate_mlcc' in cmd:
        assert 'competent=True' in out and 'payload_mass=134.5' in out, out[-2000:]
    elif '/ffsm/evaluate_mlcc' in cmd:
        assert 'competent=True' in out, out[-2000:]
        lam = float(re.search(r'lambda_max=([-0-9.e]+)', out).group(1))
        assert lam > 0.1, out[-2000:]
        if 'include_motion: true' in cmd:
            assert 'JointTrajectoryPoint(' in out
        if 'base_rate_max' in cmd:
            assert "kind_name='base_rate'" in out, out[-2000:]
        if 'base_control' in cmd:          # issue #22: the wheels bind, h_w reported
            assert "kind_name='wheel_momentum'" in out, out[-2000:]
            assert abs(lam - 0.565) < 0.01 and 'wheel_momentum_peak=' in out, out[-2000:]
        if 'ee_displacement' in cmd:
            assert "kind_name='base_attitude'" in out, out[-2000:]
    elif '/ffsm/capacity_vs_duration' in cmd:
        kinds = re.findall(r"binding=ffsm_msgs.msg.BindingConstraint\(kind=\d+, kind_name='(\w+)'",
                           out)
        assert kinds == ['joint_rate', 'base_attitude', 'base_attitude'], out[-2000:]
        t_min = float(re.search(r'minimum_duration=([-0-9.e]+)', out).group(1))
        assert 70.0 < t_min <= 80.0, out[-2000:]
    elif '/ffsm/time_optimal_timing' in cmd:
        t = float(re.search(r'\bduration=([-0-9.e]+)', out).group(1))
        u = float(re.search(r'uniform_duration=([-0-9.e]+)', out).group(1))
        assert 'feasible=True' in out and 0.0 < t < u, out[-2000:]
    elif '/ffsm/check_payload_feasibility' in cmd:
        assert 'feasible=True' in out, out[-2000:]
    elif '/ffsm/solve_initial_configuration' in cmd:
        assert 'q_ini=array(' in out or 'q_ini=[' in out, out[-2000:]
    elif 'echo' in cmd and '/ffsm/mlcc_result' in cmd:
        assert 'competent: true' in out and 'lambda_max: 0.' in out, out[-2000:]
    elif 'echo' in cmd and '/ffsm/joint_trajectory' in cmd:
        assert 'joint_names:' in out and '- joint1' in out, out[-2000:]
    elif '/ffsm/robot_description' in cmd:
        assert '<robot' in out and 'ee_link' in out, out[-2000:]
    elif '/ffsm/markers' in cmd:
        assert 'ee_path' in out and 'payload' in out, out[-2000:]
    elif 'send_goal' in cmd:
        assert 'Goal accepted' in out and 'Feedback:' in out, out[-2000:]
        assert 'Goal finished with status: SUCCEEDED' in out, out[-2000:]
        if 'optimize_initial_configuration' in cmd and 'include_motion' not in cmd:
            result = out[out.index('Result:'):]           # fits a terminal: no motion in it
            assert 'points: []' in result and len(result.splitlines()) < 300, result[:3000]
        if 'analyze_capacity' in cmd:
            assert (cwd / 'ffsm_output' / 'sweep1' / 'sweep.json').is_file()
        if 'optimize_trajectory' in cmd:
            result = out[out.index('Result:'):]
            assert 'straight_mlcc:' in result and 'evaluations: 12' in result, result[:3000]
            assert result.count('time_from_start:') >= 21, result[:3000]
        if 'compute_atlas' in cmd:                        # 8 cells stored, summary last
            assert (cwd / 'ffsm_output' / 'atlas1' / 'summary.json').is_file()
            assert 'cells_done: 8' in out and 'store_path:' in out, out[-2000:]
    elif '/ffsm/optimize_initial_configuration' in cmd:
        assert 'q_ini=' in out, out[-2000:]


def _text(x) -> str:
    return x.decode(errors='replace') if isinstance(x, bytes) else (x or '')


def _run(cmd: str, cwd: Path, timeout: float, attempts: int = 3) -> str:
    """Run a README command; retry once when its request was lost in DDS discovery.

    Upstream race (rclpy / Fast DDS): ``wait_for_server`` can return before the server has
    matched the client's reply reader, and the first request then never gets an answer (the
    node stays idle; seen under load). A retry is what a user would do; a second loss fails.
    """
    for pattern, repl in SUBSTITUTIONS:
        cmd = re.sub(pattern, repl, cmd)
    for attempt in range(attempts):
        try:
            p = subprocess.run(['bash', '-c', cmd], cwd=cwd, capture_output=True, text=True,
                               timeout=timeout, env=ENV)
            # The CLI daemon's graph cache can lag behind discovery (kit README, known
            # limits): 'does not appear to be published yet' -> retry after a moment.
            if p.returncode != 0 and 'Could not determine the type' in p.stderr and (
                    attempt + 1 < attempts):
                time.sleep(3.0)
                continue
            break
        except subprocess.TimeoutExpired as exc:
            partial = _text(exc.stdout) + _text(exc.stderr)
            lost = ('Sending goal' in partial and 'Goal accepted' not in partial) or (
                'requester: making request' in partial and 'response:' not in partial) or (
                'topic echo' in cmd and not partial.strip())
            if not lost or attempt + 1 == attempts:
                raise AssertionError(f'{cmd}\n-> timed out after {timeout} s\n'
                                     f'{partial[-3000:]}') from exc
    out = p.stdout + p.stderr
    assert p.returncode == 0, f'{cmd}\n-> exit {p.returncode}\n{out[-3000:]}'
    return out


def _default_sigint():
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def segments(cmds: list[str]) -> list[tuple[str, list[str]]]:
    """Each ``ros2 launch`` line with the commands that follow it (until the next launch)."""
    out: list[tuple[str, list[str]]] = []
    for cmd in cmds:
        if cmd.startswith('ros2 launch '):
            out.append((cmd, []))
        else:
            assert out, f'{cmd!r} comes before any launch line'
            out[-1][1].append(cmd)
    return out


@pytest.mark.parametrize('index,scenario', [(0, 'variant_base_inertia'), (1, 'smallsat_6dof')],
                         ids=['variant', 'own_robot'])
def test_readme_commands_against_launch(tmp_path, index, scenario):
    launch, cmds = segments(documentation_commands())[index]
    log = (tmp_path / 'launch.log').open('w')
    env = ENV
    proc = subprocess.Popen(['bash', '-c', f'exec {launch}'], cwd=tmp_path, stdout=log,
                            stderr=subprocess.STDOUT, env=env, start_new_session=True,
                            preexec_fn=_default_sigint)
    try:
        ran = []
        for cmd in cmds:
            t0 = time.monotonic()
            out = _run(cmd, tmp_path, timeout=150)
            _expect(cmd, out, tmp_path)
            ran.append((cmd.split('\n')[0][:60], round(time.monotonic() - t0, 1)))
        print('ran:', *ran, sep='\n  ')
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)     # Ctrl-C in the launch terminal
        try:
            rc = proc.wait(timeout=90)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            rc = proc.wait()
        log.close()
        subprocess.run(['ros2', 'daemon', 'stop'], capture_output=True, timeout=30, env=ENV)
    text = (tmp_path / 'launch.log').read_text()
    assert rc == 0, text[-3000:]
    for node in ('analysis_node-1', 'planner_node-2'):
        assert re.search(rf'\[{node}\]: process has finished cleanly', text), text[-3000:]
    assert f"scenario '{scenario}'" in text
