"""Core safeguards: output paths, request bounds, cancellable executors, workers, models."""

import itertools
import os
from pathlib import Path
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest

from ffsm_analysis.model.description import ModelError, build_model_from_urdf
from ffsm_analysis.nodes.bounds import BoundError, RequestBounds
from ffsm_analysis.optimization.pso import particle_swarm
from ffsm_analysis.scenario.parallel import EvaluationCanceled, ProcessExecutor, SerialExecutor
from ffsm_analysis.study.outputs import OutputPathError, output_target, resolve_output_dir

URDF = Path(__file__).resolve().parents[1] / 'models' / 'paper_7dof.urdf'


def test_output_dir_inside_root(tmp_path):
    root = tmp_path / 'root'
    out = resolve_output_dir(root, 'a/b')
    assert out == (root / 'a' / 'b').resolve() and out.is_dir()
    fresh = resolve_output_dir(root, '')
    assert fresh.parent == root.resolve() and fresh.name.startswith('sweep-')
    (tmp_path / 'elsewhere').mkdir()
    (root / 'esc').symlink_to(tmp_path / 'elsewhere')
    (root / 'f').write_text('x')
    for name, reason in [('/abs', 'relative'), ('..', "'..'"), ('a/../../x', "'..'"),
                         ('esc', 'outside'), ('esc/deeper', 'outside'), ('f', 'not a folder'),
                         ('.git', 'segment'), ('a\\b', 'invalid'), ('~root', 'relative'),
                         ('a/b/c/d/e', 'segments')]:
        with pytest.raises(OutputPathError, match=reason):
            resolve_output_dir(root, name)
    assert list((tmp_path / 'elsewhere').iterdir()) == []
    with pytest.raises(OutputPathError, match='output root'):
        resolve_output_dir(root / 'f', 'x')            # the root itself is a file


def test_folder_swapped_for_a_link_during_the_work_is_refused(tmp_path):
    """N4: validated before the work, swapped for a symlink to outside while it runs."""
    root, outside = tmp_path / 'root', tmp_path / 'outside'
    outside.mkdir()
    target = output_target(root, 'runs/first')
    assert target.path.is_dir()

    def produce(folder):
        (folder / 'sweep.json').write_text('{}')
        shutil.rmtree(root / 'runs')                     # the race: folder -> link outside
        (root / 'runs').symlink_to(outside)
        return [folder / 'sweep.json']

    with pytest.raises(OutputPathError, match='symbolic link'):
        target.write(produce, last='sweep.json')
    assert list(outside.iterdir()) == []                  # nothing written outside the root
    assert [p.name for p in root.iterdir()] == ['runs']   # no staging folder left behind


def test_partial_outputs_never_look_complete(tmp_path):
    root = tmp_path / 'root'
    target = output_target(root, 'run')

    def fails(folder):
        (folder / 'sweep_curves.csv').write_text('a,b\n')
        raise OSError(28, 'No space left on device')

    with pytest.raises(OutputPathError, match='No space left'):
        target.write(fails, last='sweep.json')
    assert list(target.path.iterdir()) == [] and sorted(p.name for p in root.iterdir()) == ['run']

    def works(folder):
        for name in ('sweep.json', 'a.csv', 'b.png'):
            (folder / name).write_text(name)

    assert target.write(works, last='sweep.json') == target.path
    assert sorted(p.name for p in target.path.iterdir()) == ['a.csv', 'b.png', 'sweep.json']
    assert sorted(p.name for p in root.iterdir()) == ['run']



def test_staging_folders_of_killed_writers_are_removed_at_the_next_start(tmp_path):
    """A node killed inside ``OutputTarget.write`` leaves ``.partial-*``: the next one cleans."""
    root = tmp_path / 'root'
    root.mkdir()
    dead = 2 ** 22 + 1                                    # > pid_max: no such process
    old = time.time() - 86400.0                           # a day: abandoned (a write takes s)
    made = {}
    for name in (f'.partial-{dead}-ab12', '.partial-x7k2m9q0',          # killed; pre-pid name
                 f'.partial-{os.getpid()}-live', f'.partial-{dead}-young'):
        (root / name).mkdir()
        (root / name / 'sweep_curves.csv').write_text('a,b\n')
        made[name] = root / name
    for name in (f'.partial-{dead}-ab12', '.partial-x7k2m9q0', f'.partial-{os.getpid()}-live'):
        os.utime(made[name], (old, old))
    (tmp_path / 'keep').mkdir()
    (root / '.partial-link').symlink_to(tmp_path / 'keep')   # never followed, never removed
    target = output_target(root, 'run')                    # a sweep's start
    left = sorted(p.name for p in root.iterdir())
    # the live writer (this process) and a young folder (maybe another PID namespace's) stay
    assert left == sorted([f'.partial-{os.getpid()}-live', f'.partial-{dead}-young',
                           '.partial-link', 'run']), left
    assert (tmp_path / 'keep').is_dir()
    target.write(lambda d: (d / 'sweep.json').write_text('{}'), last='sweep.json')
    assert (target.path / 'sweep.json').is_file()

def test_request_bounds():
    b = RequestBounds()
    assert b.max_workers >= 1                          # 0 resolves to the core count
    b.search(0.02, 15, 1.0)
    with pytest.raises(BoundError, match='search.initial_step'):
        b.search(1e-6, 15, 1.0)
    with pytest.raises(BoundError, match='max_search_evaluations'):
        RequestBounds(max_search_evaluations=50).search(0.02, 15, 1.0)   # 51 + 1 + 30 runs
    assert b.samples(80.0, 0.1) == 801
    with pytest.raises(BoundError, match='max_task_samples'):
        b.samples(80.0, 1e-6)
    with pytest.raises(BoundError, match='pso.particles'):
        b.count(10**6, 'pso.particles', 'max_particles')
    assert RequestBounds.from_mapping({'max_particles': 7, 'other': 1}).max_particles == 7
    with pytest.raises(BoundError, match='max_particles'):
        RequestBounds(max_particles=-1)
    with pytest.raises(BoundError, match='min_search_step'):
        RequestBounds(min_search_step=0.0)


def _slow(path_and_index):
    folder, i = path_and_index
    time.sleep(0.3)
    Path(folder, f'{i}.done').write_text('x')
    return i


def test_process_executor_cancels_within_one_evaluation(tmp_path):
    polls = itertools.count()
    with ProcessExecutor(2) as ex:
        assert ex.map(_slow, [(tmp_path, -1)]) == [-1]
        with pytest.raises(EvaluationCanceled):
            ex.map(_slow, [(tmp_path, i) for i in range(20)], lambda: next(polls) > 3)
    done = len(list(tmp_path.glob('*.done'))) - 1
    assert 0 < done < 20                 # the running ones finished, the rest never started
    polls = itertools.count()
    with pytest.raises(EvaluationCanceled):
        SerialExecutor().map(abs, [1, 2, 3], lambda: next(polls) >= 2)


def test_particle_swarm_stops_inside_a_generation():
    calls = itertools.count()

    def map_fn(fn, xs):
        if next(calls) == 2:             # initial swarm + one generation, then canceled
            raise EvaluationCanceled
        return [fn(x) for x in xs]

    r = particle_swarm(lambda x: float(np.sum(x ** 2)), [-1, -1], [1, 1],
                       {'particles': 5, 'generations': 10}, map_fn=map_fn)
    assert r.canceled and r.generations_done == 2 and r.evaluations == 10
    r = particle_swarm(lambda x: 0.0, [-1], [1], {'particles': 3, 'generations': 3},
                       map_fn=lambda fn, xs: (_ for _ in ()).throw(EvaluationCanceled))
    assert r.canceled and r.generations_done == 0 and r.evaluations == 0


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:                                 # a zombie is dead for our purpose
        with open(f'/proc/{pid}/stat') as f:
            return f.read().split()[2] != 'Z'
    except OSError:
        return False


def test_workers_die_with_a_killed_parent(tmp_path):
    script = textwrap.dedent(f'''
        import os, time
        from ffsm_analysis.scenario.parallel import ProcessExecutor
        ex = ProcessExecutor(2)
        futures = [ex._pool.submit(time.sleep, 1.0) for _ in range(2)]
        [f.result() for f in futures]
        pids = list(ex._pool._processes)
        busy = [ex._pool.submit(time.sleep, 40.0) for _ in range(2)]   # workers mid-task
        time.sleep(0.5)
        open({str(tmp_path / 'pids')!r}, 'w').write(' '.join(map(str, pids)))
        time.sleep(60)
    ''')
    proc = subprocess.Popen([sys.executable, '-c', script])
    pid_file = tmp_path / 'pids'
    deadline = time.monotonic() + 60
    while not pid_file.exists() or not pid_file.read_text():
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.1)
    pids = [int(p) for p in pid_file.read_text().split()]
    assert all(_alive(p) for p in pids)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    deadline = time.monotonic() + 10
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(p) for p in pids), 'worker processes outlived their parent'


def _square_slowly(x):
    time.sleep(0.4)
    return x * x


@pytest.mark.parametrize('how', [signal.SIGSTOP, signal.SIGKILL], ids=['SIGSTOP', 'SIGKILL'])
def test_a_frozen_or_killed_worker_is_replaced_and_its_items_redone(how):
    """N10: a worker stopped or killed mid-map no longer blocks the map or fails it (99).

    The watchdog kills a stopped worker; a lost worker breaks the pool, which is replaced, and
    only the unfinished items run again: the result equals the serial one.
    """
    with ProcessExecutor(2) as ex:
        assert ex.map(_square_slowly, [1, 2]) == [1, 4]          # the pool is up
        victim = next(iter(ex._pool._processes))
        timer = threading.Timer(0.6, os.kill, (victim, how))
        timer.start()
        t0 = time.monotonic()
        out = ex.map(_square_slowly, list(range(12)))
        timer.join()
        assert out == [x * x for x in range(12)]
        assert ex.restarts == 1 and not _alive(victim)
        assert time.monotonic() - t0 < 60.0                       # 12 x 0.4 s on 2 workers
        assert ex.map(_square_slowly, [3]) == [9]                  # and it keeps working


def test_a_stopped_worker_dies_with_its_parent(tmp_path):
    """N10: an orphan that is stopped (SIGSTOP) cannot run its own parent watch: the kernel's
    parent-death signal (SIGKILL) ends it when the node is killed."""
    script = textwrap.dedent(f'''
        import os, signal, time
        from ffsm_analysis.scenario.parallel import ProcessExecutor
        ex = ProcessExecutor(1)
        ex._pool.submit(time.sleep, 0.5).result()
        pid = list(ex._pool._processes)[0]
        os.kill(pid, signal.SIGSTOP)
        open({str(tmp_path / 'pid')!r}, 'w').write(str(pid))
        time.sleep(60)
    ''')
    proc = subprocess.Popen([sys.executable, '-c', script])
    pid_file = tmp_path / 'pid'
    deadline = time.monotonic() + 60
    while not pid_file.exists() or not pid_file.read_text():
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.1)
    pid = int(pid_file.read_text())
    assert _alive(pid)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    deadline = time.monotonic() + 20
    while _alive(pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _alive(pid), 'a stopped worker outlived its parent'


def _urdf_with(old: str, new: str) -> str:
    text = URDF.read_text()
    assert old in text
    return text.replace(old, new, 1)


def test_unphysical_urdf_bodies_are_refused():
    text = URDF.read_text()
    build_model_from_urdf(text)                          # the shipped model is fine
    # Negative principal moment on link 2.
    i = text.index('<link name="link2">')
    j = text.index('ixx="', i) + len('ixx="')
    bad = text[:j] + '-' + text[j:]
    with pytest.raises(ModelError, match='physical|positive'):
        build_model_from_urdf(bad)
    # Massless last link: nothing to fuse the payload with, singular at lambda = 0.
    i = text.index('<link name="link7">')
    j = text.index('<mass value="', i) + len('<mass value="')
    k = text.index('"', j)
    with pytest.raises(ModelError, match='last link'):
        build_model_from_urdf(text[:j] + '0' + text[k:])


@pytest.mark.parametrize('edit,field', [
    (('<mass value="30"/>', '<mass value="nan"/>'), "link 'link1' <inertial>: <mass value>"),
    (('<mass value="30"/>', '<mass value="inf"/>'), '<mass value>'),
    (('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>'), '<axis xyz>'),
    (('<axis xyz="0 0 1"/>', '<axis xyz="0 nan 1"/>'), '<axis xyz>'),
    (('<link name="link1">', '<link name="ee">'), "link 'ee': the name is reserved"),
])
def test_malformed_urdf_values_are_refused_in_one_line(edit, field):
    """N11-N12, N14: NaN inertials (a massless link before), a zero or NaN axis (accepted
    before), a link named 'ee' (a traceback at start-up before): one ModelError naming it."""
    text = URDF.read_text()
    old, new = edit
    assert old in text
    bad = text.replace(old, new, 1).replace('"link1"', '"ee"') if 'ee' in new else text.replace(
        old, new, 1)
    with pytest.raises(ModelError, match=re.escape(field)) as err:
        build_model_from_urdf(bad)
    assert '\n' not in str(err.value)


@pytest.mark.parametrize('frame', ['universe', 'base_link'])
def test_end_effector_frame_must_move_with_the_arm(frame):
    """N13: the inertial frame or the base as end effector was accepted (a J* of zeros)."""
    with pytest.raises(ModelError, match='does not move with the arm'):
        build_model_from_urdf(URDF.read_text(), frame)
