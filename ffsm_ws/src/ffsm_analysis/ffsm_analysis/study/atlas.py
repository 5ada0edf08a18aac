"""Capacity atlas: lambda_max over a grid of goals x orientations x initial configurations.

A mission planner asks where the arm can carry how much, from which configuration.  An
:class:`AtlasSpec` names the cells: goal positions on a box or shell grid *relative to the start
pose* of each configuration, a set of goal orientations (ZYX Euler angles of a rotation about
inertial axes through the end effector, as ``task.ee_displacement``) and initial configurations
(named ones, and/or random seeds q_r solved by the IK of Eqs. 22-23 to the scenario's x_e_ini).
Every cell is one ordinary straight-line task from q_ini to its goal, evaluated by the MLCC search
(Fig. 2, Eqs. 15-16) and, with ``breakdown``, by the per-family limits of
:func:`ffsm_analysis.capacity.breakdown.evaluate_capacity`.

Determinism and resume: the cells are listed in a fixed order (configuration, orientation, goal),
each with a SHA-256 of its inputs (the system source and the problem, q_ini, the goal, the
search settings); the cells are cut into chunks of ``chunk_size`` (sized once from a measurement,
then written into the store's manifest), each chunk one task of the engine.  Each finished chunk is
written as one Parquet file (atomically: temporary name, then rename) under ``cells/`` of the
output folder; a resumed study skips every chunk whose file exists with the same hash, so the
final table is the same as an uninterrupted run's (each cell's value depends only on its inputs).

Read back in one line: ``pyarrow.parquet.read_table('OUT/cells').to_pandas()`` (or
``pandas.read_parquet('OUT/cells')``, ``duckdb.sql("FROM 'OUT/cells/*.parquet'")``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
import contextlib
from dataclasses import asdict, dataclass, field
import errno
import hashlib
import io
import json
import math
import os
from pathlib import Path
import stat
import time
from typing import Any

import numpy as np

from ffsm_analysis.model.errors import InputError
from ffsm_analysis.model.poses import displaced, pose_from_vector
from ffsm_analysis.motion.constraints import ConstraintKind
from ffsm_analysis.scenario.parallel import (
    EvaluationCanceled,
    Executor,
    SerialExecutor,
    scenario_key,
)
from ffsm_analysis.scenario.problem import Problem, as_problem
from ffsm_analysis.study.outputs import OutputPathError, OutputTarget, _open_dir, _walk
from ffsm_analysis.study.serialization import jsonable

GRID_KINDS = ('box', 'shell')
TARGET_CHUNK_S = 2.0          # seconds of work per engine task (dask costs ~15 ms per task)
STORE_VERSION = 1
MANIFEST = 'atlas.json'
CELLS = 'cells'
MAX_MANIFEST_BYTES = 64 << 20   # a manifest lists the configurations: kilobytes, not gigabytes


class AtlasError(InputError):
    """A bad atlas spec or store; the message names the field."""


class AtlasWriteError(AtlasError):
    """A store file could not be written (disk full, I/O error); nothing partial was left."""


# --- the grid --------------------------------------------------------------------------------
def _vec3(value: Any, name: str) -> tuple[float, float, float]:
    a = np.asarray(value, dtype=float).reshape(-1)
    if a.size != 3 or not np.all(np.isfinite(a)):
        raise AtlasError(f'{name}: expected 3 finite numbers, got {value!r}')
    return tuple(float(x) for x in a)


def fibonacci_directions(n: int) -> np.ndarray:
    """(n, 3) unit vectors spread evenly over the sphere (golden-angle spiral)."""
    i = np.arange(n, dtype=float) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    phi = math.pi * (3.0 - math.sqrt(5.0)) * i
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


@dataclass(frozen=True)
class GoalGrid:
    """Goal positions relative to the start position, inertial axes [m].

    ``box``: ``points[k]`` values evenly spaced on ``[lower[k], upper[k]]`` per axis (x fastest
    varying last: itertools order x, y, z).  ``shell``: ``directions`` Fibonacci unit vectors
    times each radius in ``radii``.
    """

    kind: str = 'box'
    lower: tuple[float, float, float] = (-1.0, -1.0, -1.0)
    upper: tuple[float, float, float] = (1.0, 1.0, 1.0)
    points: tuple[int, int, int] = (3, 3, 3)
    radii: tuple[float, ...] = ()
    directions: int = 0

    def validated(self, max_goals: int | None = None) -> GoalGrid:
        """Check the grid; ``AtlasError`` naming the field."""
        if self.kind not in GRID_KINDS:
            raise AtlasError(f'grid.kind: one of {GRID_KINDS}, got {self.kind!r}')
        lo, hi = _vec3(self.lower, 'grid.lower'), _vec3(self.upper, 'grid.upper')
        if self.kind == 'box':
            pts = tuple(int(p) for p in np.asarray(self.points).reshape(-1))
            if len(pts) != 3 or min(pts) < 1:
                raise AtlasError(f'grid.points: expected 3 integers >= 1, got {self.points!r}')
            if any(a > b for a, b in zip(lo, hi, strict=True)):
                raise AtlasError('grid.lower: must not exceed grid.upper')
            g = GoalGrid('box', lo, hi, pts)
        else:
            radii = tuple(float(r) for r in self.radii)
            if not radii or not all(math.isfinite(r) and r >= 0.0 for r in radii):
                raise AtlasError('grid.radii: expected at least one finite radius >= 0 m')
            if int(self.directions) < 1:
                raise AtlasError(f'grid.directions: must be >= 1, got {self.directions!r}')
            g = GoalGrid('shell', radii=radii, directions=int(self.directions))
        if max_goals is not None and g.size > max_goals:
            raise AtlasError(f'grid: {g.size} goals exceed the bound {max_goals}')
        return g

    @property
    def size(self) -> int:
        """Number of goal positions."""
        if self.kind == 'box':      # Python ints: a numpy int64 product wraps ([2**21] * 3)
            return math.prod(int(p) for p in self.points)
        return len(self.radii) * int(self.directions)

    def offsets(self) -> np.ndarray:
        """(n, 3) goal offsets [m] in the grid's fixed order."""
        if self.kind == 'box':
            axes = [np.linspace(a, b, int(n)) for a, b, n in
                    zip(self.lower, self.upper, self.points, strict=True)]
            mesh = np.meshgrid(*axes, indexing='ij')
            return np.column_stack([m.reshape(-1) for m in mesh])
        d = fibonacci_directions(int(self.directions))
        return np.vstack([r * d for r in self.radii])


# --- the spec and its cells ------------------------------------------------------------------
@dataclass(frozen=True)
class AtlasSpec:
    """What an atlas computes (everything the cells' values depend on).

    ``problem``: the :class:`~ffsm_analysis.scenario.problem.Problem` every cell shares (system
    source,
    task, payload, limits, search, IK; a scenario name/path: its default problem), whose goal
    each cell sets; ``orientations``: goal rotations (phi_1, phi_2, phi_3)
    [rad], R = Rz Ry Rx about inertial axes, applied as ``R_d R_0``; ``configurations``: named
    initial configurations; ``ik_seeds`` random seeds (``numpy.random.default_rng(seed)``,
    uniform in the joint limits) solved by the IK to x_e_ini (failures dropped);
    ``breakdown``: per-family limits and the capacity binding family (about 10x the cost).
    """

    problem: Problem | Any
    grid: GoalGrid = field(default_factory=GoalGrid)
    orientations: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, 0.0),)
    configurations: tuple[str, ...] = ()
    ik_seeds: int = 0
    seed: int = 0
    breakdown: bool = False

    @property
    def scenario(self) -> Any:
        """The system source (the problem's)."""
        return as_problem(self.problem).source

    def validated(self, max_goals: int | None = None) -> AtlasSpec:
        """Check every field (``AtlasError`` naming it) and return the normalized spec."""
        grid = self.grid.validated(max_goals)
        ori = tuple(_vec3(o, f'orientations[{i}]') for i, o in enumerate(self.orientations))
        if not ori:
            raise AtlasError('orientations: at least one (use [0, 0, 0] for the start '
                             'orientation)')
        names = tuple(str(n) for n in self.configurations)
        if len(set(names)) != len(names):
            raise AtlasError('configurations: names repeat')
        if isinstance(self.ik_seeds, bool) or int(self.ik_seeds) < 0 or int(self.seed) < 0:
            raise AtlasError('ik_seeds, seed: must be integers >= 0')
        if not names and not self.ik_seeds:
            raise AtlasError('configurations: give named configurations or ik_seeds > 0')
        task = as_problem(self.problem).task
        if task.ee_trajectory is not None or task.ee_pose_des is not None:
            raise AtlasError('problem.task: the atlas sets the goal of every cell '
                             '(no ee_pose_des / ee_trajectory)')
        # straight lines, also for a waypoint scenario
        problem = as_problem(self.problem).with_task(ee_trajectory=None)
        return AtlasSpec(problem, grid, ori, names, int(self.ik_seeds), int(self.seed),
                         bool(self.breakdown))

    def fingerprint(self) -> str:
        """SHA-256 of everything the cells share (system source, problem, breakdown).

        The problem enters as its flat mapping (:meth:`Problem.overrides`, stored under the
        key ``task_overrides`` as before).  Floats enter as their shortest exact text
        (``jsonable``), so any change of a limit or a payload value changes it.
        """
        over = as_problem(self.problem).overrides()
        try:
            ov = _canonical({k: over[k] for k in sorted(over)})
        except TypeError:                      # pragma: no cover - an object jsonable refuses
            ov = repr(sorted(over.items()))
        text = _canonical({'version': STORE_VERSION, 'breakdown': self.breakdown,
                           'scenario': repr(scenario_key(self.scenario)), 'task_overrides': ov})
        return hashlib.sha256(text.encode()).hexdigest()


def _canonical(obj: Any) -> str:
    return json.dumps(jsonable(obj), sort_keys=True, separators=(',', ':'))


def _hex(values: Sequence[float]) -> list[str]:
    """Exact text of floats (the hash must see every bit)."""
    return [float(v).hex() for v in values]


@dataclass(frozen=True)
class Configuration:
    """One initial configuration of the atlas: a label and q_ini [rad]."""

    label: str
    q_ini: tuple[float, ...]
    q_r: tuple[float, ...] = ()


@dataclass(frozen=True)
class Cell:
    """One atlas cell: indices into the spec's lists, the goal offset and rotation, its hash."""

    index: int
    configuration: int
    orientation: int
    goal: int
    offset: tuple[float, float, float]
    rotation: tuple[float, float, float]
    inputs_hash: str


def resolve_configurations(spec: AtlasSpec) -> tuple[list[Configuration], int]:
    """Named configurations, then the IK-solved seeds (in seed order); and the IK failures."""
    from ffsm_analysis.study.sweeps import random_seeds

    problem = as_problem(spec.problem)
    sc = problem.scenario()
    out = []
    for name in spec.configurations:
        try:
            q = sc.configuration(name)
        except (KeyError, ValueError) as exc:
            raise AtlasError(f'configurations: unknown {name!r}; known: '
                             f'{sorted(sc.named_configurations)}') from exc
        out.append(Configuration(name, tuple(float(x) for x in q)))
    failures = 0
    if spec.ik_seeds:
        seeds = random_seeds(spec.ik_seeds, spec.seed, sc.system.q_min, sc.system.q_max)
        for i, q_r in enumerate(seeds):
            ik, _ = problem.solve_seed(q_r)
            if ik.success:
                out.append(Configuration(f'seed{i}', tuple(float(x) for x in ik.q),
                                         tuple(float(x) for x in q_r)))
            else:
                failures += 1
    return out, failures


def atlas_cells(spec: AtlasSpec, configurations: Sequence[Configuration]) -> list[Cell]:
    """Every cell in the fixed order configuration, orientation, goal; each with its hash."""
    head = spec.fingerprint()
    offsets = spec.grid.offsets()
    cells = []
    for c, conf in enumerate(configurations):
        for o, rot in enumerate(spec.orientations):
            for g, off in enumerate(offsets):
                h = hashlib.sha256(_canonical({'spec': head, 'q_ini': _hex(conf.q_ini),
                                               'offset': _hex(off), 'rotation': _hex(rot)})
                                   .encode()).hexdigest()
                cells.append(Cell(len(cells), c, o, g, tuple(float(x) for x in off), rot, h))
    return cells


def chunk_bounds(n_cells: int, chunk_size: int) -> list[tuple[int, int]]:
    """``[start, stop)`` of each chunk: ``chunk_size`` consecutive cells (the last: fewer)."""
    if chunk_size < 1:
        raise AtlasError(f'chunk_size: must be >= 1, got {chunk_size}')
    return [(a, min(a + chunk_size, n_cells)) for a in range(0, n_cells, chunk_size)]


def chunk_size_for(cell_seconds: float, target_seconds: float = TARGET_CHUNK_S,
                   n_cells: int | None = None, workers: int = 1) -> int:
    """Cells per engine task so that one task takes about ``target_seconds``.

    Never so many that the ``workers`` would idle: at most ``ceil(n_cells / (2 workers))``
    (two chunks per worker or more, so a last short chunk does not leave one waiting long).
    """
    size = max(1, math.ceil(target_seconds / max(cell_seconds, 1e-6)))
    if n_cells is not None:
        size = min(size, max(1, math.ceil(n_cells / (2 * max(workers, 1)))))
    return int(size)


# --- evaluating a cell -----------------------------------------------------------------------
FAMILY_PREFIX = 'limit_'


_FAMILIES: dict[str, list[str]] = {}        # per process: spec fingerprint -> columns


def _family_columns(spec: AtlasSpec) -> list[str]:
    """Per-family limit columns of this spec (empty without ``breakdown``)."""
    if not spec.breakdown:
        return []
    key = spec.fingerprint()
    if key not in _FAMILIES:
        problem = as_problem(spec.problem)
        sc = problem.scenario()
        q = np.clip(np.zeros(sc.system.n), sc.system.q_min, sc.system.q_max)
        names = [f.name for f in problem.tracker(q).families] + ['singularity']
        _FAMILIES[key] = [FAMILY_PREFIX + n for n in names]
    return _FAMILIES[key]


@dataclass
class ChunkJob:
    """Picklable ``[Cell] -> [row dict]``: one engine task (the system built once per worker)."""

    spec: AtlasSpec
    configurations: tuple[Configuration, ...]

    def __call__(self, cells: Sequence[Cell]) -> list[dict[str, Any]]:
        return [evaluate_cell(self.spec, self.configurations[c.configuration], c)
                for c in cells]


def evaluate_cell(spec: AtlasSpec, conf: Configuration, cell: Cell,
                  cancel: Callable[[], bool] | None = None) -> dict[str, Any]:
    """One row: the MLCC (Fig. 2) of the straight-line task from q_ini to the cell's goal.

    The goal is the start pose displaced by the cell's offset and rotation (Eq. 5's x_e_des).
    A task that cannot even be set up (e.g. a goal the trajectory generator refuses) is a row
    with ``status`` 'error' and its message; a goal beyond the arm's reach is 'unreachable'
    (the message gives the distance from joint 1 and the reach, ``model.reach``); an infeasible
    one is 'incompetent', or 'collision'
    when the clearance constraint (issue #30) makes even lambda = 0 infeasible (the message
    names the pair).
    """
    from ffsm_analysis.capacity.breakdown import evaluate_capacity
    from ffsm_analysis.capacity.mlcc import evaluate_mlcc

    problem = as_problem(spec.problem)
    sc = problem.scenario()
    q = np.asarray(conf.q_ini, dtype=float)
    start = sc.system.ee_pose(sc.system.configuration(q, problem.base_pose()))
    goal = displaced(start, pose_from_vector(np.r_[cell.offset, cell.rotation]))
    row: dict[str, Any] = {
        'cell': cell.index, 'configuration': cell.configuration, 'label': conf.label,
        'orientation': cell.orientation, 'goal': cell.goal,
        'dx': cell.offset[0], 'dy': cell.offset[1], 'dz': cell.offset[2],
        'phi_1': cell.rotation[0], 'phi_2': cell.rotation[1], 'phi_3': cell.rotation[2],
        'goal_x': float(goal.translation[0]), 'goal_y': float(goal.translation[1]),
        'goal_z': float(goal.translation[2]),
        'status': 'ok', 'competent': False, 'lambda_max': 0.0, 'binding': '',
        'binding_index': -1, 'binding_time': math.nan, 'evaluations': 0, 'message': '',
        'inputs_hash': cell.inputs_hash}
    for name in _family_columns(spec):
        row[name] = math.nan
    try:
        tracker = problem.with_task(ee_pose_des=goal).tracker(q)
        payload, _, search = problem.resolved()
        m = (evaluate_capacity(tracker, payload, search, cancel=cancel) if spec.breakdown
             else evaluate_mlcc(tracker, payload, search, complete_motion=False,
                                cancel=cancel))
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        row.update(status='error', message=str(exc)[:500])
        return row
    row.update(status='ok' if m.competent else 'unreachable' if m.unreachable else 'incompetent',
               message=m.unreachable, competent=bool(m.competent),
               lambda_max=float(m.lambda_max), binding=m.binding.kind_name,
               binding_index=int(m.binding.index), binding_time=float(m.binding.time),
               evaluations=int(m.evaluations))
    b = m.binding
    if int(b.kind) == int(ConstraintKind.CLEARANCE):      # issue #30: the start or path collides
        row.update(message=f'clearance {b.label}: {b.value:.4g} m at t = {b.time:.1f} s '
                           f'(limit {b.limit:.4g} m)')
        if not m.competent:
            row['status'] = 'collision'
    for f in m.family_limits or []:
        row[FAMILY_PREFIX + f.name] = float(f.lambda_limit)
    return row


def measure_cell_seconds(spec: AtlasSpec, configurations: Sequence[Configuration],
                         cells: Sequence[Cell], cancel: Callable[[], bool] | None = None
                         ) -> float:
    """Wall time of the first cell evaluated here (the faster of two runs: the first warms up).

    Its runs take ``cancel()`` (``RunCanceled`` ends the measurement, issue #31, R4).
    """
    as_problem(spec.problem).scenario()
    best = math.inf
    for _ in range(2):
        t0 = time.perf_counter()
        evaluate_cell(spec, configurations[cells[0].configuration], cells[0], cancel)
        best = min(best, time.perf_counter() - t0)
    return best


# --- the store -------------------------------------------------------------------------------
_MANIFEST_TYPES = {'version': int, 'cells_digest': str, 'chunk_size': int, 'n_cells': int}


def read_manifest(fd_dir: int, where: Path) -> dict[str, Any] | None:
    """``atlas.json`` in the folder ``fd_dir`` (shown as ``where``), checked; None when absent.

    Only a regular file is read (a FIFO, device or symbolic link is refused before it is
    opened, and it is opened non-blocking, so nothing can hang the reader); it must be a JSON
    object of this store version with an integer ``chunk_size`` >= 1 and the cells' digest.
    Anything else is an :class:`AtlasError` naming the file and the reason.
    """
    path = where / MANIFEST
    try:
        st = os.stat(MANIFEST, dir_fd=fd_dir, follow_symlinks=False)
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise AtlasError(f'output: {path} cannot be read ({exc.strerror or exc})') from exc
    if not stat.S_ISREG(st.st_mode):
        raise AtlasError(f'output: {path} is not a regular file (a symbolic link, FIFO or '
                         'device); refused')
    if st.st_size > MAX_MANIFEST_BYTES:
        raise AtlasError(f'output: {path} has {st.st_size} bytes, more than a manifest '
                         f'({MAX_MANIFEST_BYTES}); refused')
    try:
        fd = os.open(MANIFEST, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW | os.O_CLOEXEC,
                     dir_fd=fd_dir)
        try:
            if not stat.S_ISREG(os.fstat(fd).st_mode):      # swapped since the stat
                raise AtlasError(f'output: {path} is not a regular file; refused')
            with os.fdopen(os.dup(fd), 'rb') as f:
                raw = f.read(MAX_MANIFEST_BYTES + 1)
        finally:
            os.close(fd)
    except OSError as exc:
        raise AtlasError(f'output: {path} cannot be read ({exc.strerror or exc})') from exc
    return _checked_manifest(raw, path)


def _checked_manifest(raw: bytes, path: Path) -> dict[str, Any]:
    """The manifest's JSON object with the types run_atlas relies on (``AtlasError`` if not)."""
    try:
        manifest = json.loads(raw.decode('utf-8'))
    except (ValueError, RecursionError) as exc:
        raise AtlasError(f'output: {path} is not a JSON manifest ({str(exc)[:200]})') from exc
    if not isinstance(manifest, dict):
        raise AtlasError(f'output: {path} holds a JSON {type(manifest).__name__}, not the '
                         'manifest object; refused')
    for key, kind in _MANIFEST_TYPES.items():
        value = manifest.get(key)
        if isinstance(value, bool) or not isinstance(value, kind):
            raise AtlasError(f'output: {path}: {key} must be a {kind.__name__}, got '
                             f'{str(value)[:80]!r}; refused')
    if manifest['version'] != STORE_VERSION:
        raise AtlasError(f"output: {path}: store version {manifest['version']}, this is "
                         f'version {STORE_VERSION}; choose another output')
    if manifest['chunk_size'] < 1 or manifest['n_cells'] < 0:
        raise AtlasError(f"output: {path}: chunk_size must be >= 1 and n_cells >= 0, got "
                         f"{manifest['chunk_size']}, {manifest['n_cells']}; refused")
    return manifest


def check_store(target: Any, resume: bool) -> dict[str, Any] | None:
    """What a goal may be told before anything runs: the store's manifest, checked, or None.

    ``target``: an :class:`~ffsm_analysis.study.outputs.OutputTarget` or a folder; nothing
    is created.  An existing store without ``resume`` and an unreadable manifest are refused
    (``AtlasError`` naming the reason), as :func:`run_atlas` would refuse them.
    """
    where = target.path if isinstance(target, OutputTarget) else Path(target)
    try:
        if isinstance(target, OutputTarget):
            with _open_dir(target.root) as root_fd, _walk(root_fd, target.parts, target.field,
                                                          create=False) as fd:
                manifest = read_manifest(fd, where)
        else:
            fd = os.open(where, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
            try:
                manifest = read_manifest(fd, where)
            finally:
                os.close(fd)
    except (OSError, OutputPathError) as exc:
        if isinstance(exc.__cause__ or exc, FileNotFoundError):
            return None                  # the folder does not exist yet: a fresh store
        if isinstance(exc, OutputPathError):
            raise
        raise AtlasError(f'output: {where} is not a folder or is a symbolic link '
                         f'({exc.strerror or exc}); refused') from exc
    if manifest is not None and not resume:
        raise AtlasError(f'output: {where} holds an atlas already; resume it or choose '
                         'another output')
    return manifest


class AtlasStore:
    """Output folder: ``atlas.json`` (manifest) and ``cells/chunk-NNNNNN-HASH.parquet``.

    Every file is written under a temporary name, synced, then renamed (a reader or a resumed
    study never sees a partial chunk); nothing follows a symbolic link inside the folder.
    ``output``: a folder, or an :class:`~ffsm_analysis.study.outputs.OutputTarget` (the node's
    ``output_root`` / ``output_name``), whose every segment is then opened from the root
    without following a link at each write (a folder swapped for a link mid-run is refused).
    """

    def __init__(self, output: Any) -> None:
        self.target = output if isinstance(output, OutputTarget) else None
        self.path = Path(self.target.path if self.target is not None else output)
        self.cells_path = self.path / CELLS
        if self.target is None:
            self.path.mkdir(parents=True, exist_ok=True)
            if self.cells_path.is_symlink():
                raise AtlasError(f'output: {self.cells_path} is a symbolic link; refused')
        os.close(self._open(self.cells_path))

    def _open(self, folder: Path) -> int:
        """A file descriptor of ``folder`` (the store or its cells/), created if missing."""
        if self.target is None:
            if folder == self.cells_path:
                with contextlib.suppress(FileExistsError):
                    os.mkdir(folder)
            return os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
        parts = self.target.parts + ((CELLS,) if folder == self.cells_path else ())
        with _open_dir(self.target.root) as root_fd, _walk(root_fd, parts, self.target.field,
                                                          create=True) as fd:
            return os.dup(fd)

    def _write_atomic(self, folder: Path, name: str, data: bytes) -> Path:
        try:
            fd_dir = self._open(folder)
        except OSError as exc:
            raise AtlasError(f'output: {folder} is not a folder or is a symbolic link '
                             f'({exc.strerror or exc}); refused') from exc
        tmp = f'.tmp-{os.getpid()}-{name}'
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW, 0o644,
                         dir_fd=fd_dir)
            try:
                view = memoryview(data)
                while view:
                    view = view[os.write(fd, view):]
                os.fsync(fd)
            finally:
                os.close(fd)
            os.replace(tmp, name, src_dir_fd=fd_dir, dst_dir_fd=fd_dir)
        except OSError as exc:         # disk full, quota, I/O error: no partial file stays
            with contextlib.suppress(OSError):
                os.unlink(tmp, dir_fd=fd_dir)
            what = 'the disk is full' if exc.errno in (errno.ENOSPC, errno.EDQUOT) else (
                exc.strerror or str(exc))
            raise AtlasWriteError(f'output: writing {folder / name} failed: {what}') from exc
        finally:
            os.close(fd_dir)
        return folder / name

    def manifest(self) -> dict[str, Any] | None:
        """The manifest, or None for a fresh folder (``AtlasError`` when it is not usable)."""
        fd_dir = self._open(self.path)
        try:
            return read_manifest(fd_dir, self.path)
        finally:
            os.close(fd_dir)

    def write_manifest(self, manifest: Mapping[str, Any]) -> None:
        """Write ``atlas.json`` (atomically)."""
        self._write_atomic(self.path, MANIFEST, json.dumps(
            jsonable(manifest), indent=1, sort_keys=True, allow_nan=False).encode())

    @staticmethod
    def chunk_name(index: int, cells: Sequence[Cell]) -> str:
        """File name of chunk ``index``: its number and the hash of its cells' hashes."""
        h = hashlib.sha256(''.join(c.inputs_hash for c in cells).encode()).hexdigest()[:16]
        return f'chunk-{index:06d}-{h}.parquet'

    def remove_stale(self) -> int:
        """Delete temporary files left by a writer that was killed (its process is gone)."""
        removed = 0
        for name in os.listdir(self.cells_path):
            if not name.startswith('.tmp-'):
                continue
            try:
                pid = int(name.split('-')[1])
                os.kill(pid, 0)
                continue                         # its writer still runs
            except (ValueError, IndexError, ProcessLookupError):
                pass
            except PermissionError:              # pragma: no cover - another user's process
                continue
            (self.cells_path / name).unlink(missing_ok=True)
            removed += 1
        return removed

    def remove_foreign(self, names: set[str]) -> int:
        """Delete chunk files that are not among ``names`` (those of the manifest's chunking).

        A chunk of another chunking (a changed ``chunk_size``, or a store whose manifest was
        replaced) holds cells that other chunks hold too: read together they would repeat rows.
        """
        removed = 0
        for name in self.finished() - names:
            (self.cells_path / name).unlink(missing_ok=True)
            removed += 1
        return removed

    def finished(self) -> set[str]:
        """Names of the chunk files present."""
        return {n for n in os.listdir(self.cells_path)
                if n.startswith('chunk-') and n.endswith('.parquet')}

    def write_chunk(self, name: str, rows: Sequence[Mapping[str, Any]]) -> Path:
        """One chunk's rows as one Parquet file."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        buf = io.BytesIO()
        pq.write_table(pa.Table.from_pylist([dict(r) for r in rows]), buf)
        return self._write_atomic(self.cells_path, name, buf.getvalue())

    def read(self) -> Any:
        """The cells table (pyarrow), sorted by cell."""
        return read_atlas(self.path)


def read_atlas(path: str | os.PathLike) -> Any:
    """The cells of an atlas folder as one pyarrow table, sorted by cell index."""
    import pyarrow.parquet as pq

    folder = Path(path) / CELLS
    files = sorted(str(p) for p in folder.glob('chunk-*.parquet'))
    if not files:
        raise AtlasError(f'output: no chunk files in {folder}')
    import pyarrow as pa

    table = pa.concat_tables([pq.read_table(f) for f in files])
    return table.sort_by('cell')


def same_cells(a: Any, b: Any) -> bool:
    """Two cells tables are the same: same columns and types, every value equal (NaN = NaN).

    Floats are compared exactly (``==``), so this is bit-for-bit apart from the sign of zero.
    """
    if not a.schema.equals(b.schema) or a.num_rows != b.num_rows:
        return False

    def eq(x: Any, y: Any) -> bool:
        return x == y or (isinstance(x, float) and isinstance(y, float)
                          and math.isnan(x) and math.isnan(y))

    return all(eq(ra[k], rb[k]) for ra, rb in zip(a.to_pylist(), b.to_pylist(), strict=True)
               for k in ra)


# --- running an atlas ------------------------------------------------------------------------
# progress(done_cells, total_cells, best_lambda_max, elapsed_s, computed_cells) after each chunk
# stored (done includes resumed cells, computed only this run's)
AtlasProgress = Callable[[int, int, float, float, int], Any]


@dataclass
class AtlasResult:
    """Outcome of :func:`run_atlas`."""

    path: Path
    n_cells: int
    cells_done: int               # cells in the store (finished before or now)
    cells_computed: int           # computed by this run (not resumed)
    chunks: int
    chunk_size: int
    canceled: bool
    wall_time: float
    ik_failures: int
    best_lambda: float = math.nan
    summary: dict[str, Any] = field(default_factory=dict)


def plan_atlas(spec: AtlasSpec, max_cells: int | None = None
               ) -> tuple[AtlasSpec, list[Configuration], list[Cell], int]:
    """Validate the spec, solve its configurations and list its cells (nothing evaluated)."""
    spec = spec.validated()
    as_problem(spec.problem).validate()
    confs, failures = resolve_configurations(spec)
    if not confs:
        raise AtlasError(f'configurations: none usable ({failures} IK failures)')
    n = len(confs) * len(spec.orientations) * spec.grid.size
    if max_cells is not None and n > max_cells:
        raise AtlasError(f'cells: {n} cells exceed the bound {max_cells}')
    return spec, confs, atlas_cells(spec, confs), failures


def _prepare_store(store: AtlasStore, spec: AtlasSpec, confs: Sequence[Configuration],
                   cells: Sequence[Cell], failures: int, resume: bool, chunk_size: int | None,
                   task_seconds: float, ex: Executor,
                   cancel: Callable[[], bool] | None = None) -> int:
    """The chunk size of the store: its manifest's (resume), or a fresh manifest's."""
    manifest = store.manifest()
    digest = hashlib.sha256(''.join(c.inputs_hash for c in cells).encode()).hexdigest()
    if manifest is not None:
        if not resume:
            raise AtlasError(f'output: {store.path} holds an atlas already; resume it or '
                             'choose another output')
        if manifest['cells_digest'] != digest or manifest['n_cells'] != len(cells):
            raise AtlasError(f'output: the atlas in {store.path} has other inputs (a different '
                             'spec); choose another output')
        store.remove_stale()
        return int(manifest['chunk_size'])
    if chunk_size is None:
        cell_s = measure_cell_seconds(spec, confs, cells, cancel)
        size = chunk_size_for(cell_s, task_seconds, n_cells=len(cells),
                              workers=max(int(getattr(ex, 'workers', 1) or 1), 1))
    else:
        size = int(chunk_size)
    chunk_bounds(len(cells), size)                          # validates size
    store.write_manifest({
        'version': STORE_VERSION, 'fingerprint': spec.fingerprint(), 'cells_digest': digest,
        'n_cells': len(cells), 'chunk_size': size, 'ik_failures': failures,
        'scenario': str(getattr(scenario_key(spec.scenario), 'scenario',
                                scenario_key(spec.scenario)))[:300],
        'grid': asdict(spec.grid),
        'orientations': spec.orientations, 'breakdown': spec.breakdown,
        'configurations': [asdict(c) for c in confs],
        'task_overrides': jsonable(as_problem(spec.problem).overrides())})
    return size


def run_atlas(spec: AtlasSpec, output: Any, executor: Executor | None = None,
              *, resume: bool = False, chunk_size: int | None = None,
              progress: AtlasProgress | None = None, cancel: Callable[[], bool] | None = None,
              plan: tuple | None = None, task_seconds: float = TARGET_CHUNK_S) -> AtlasResult:
    """Compute (or finish) the atlas of ``spec`` into the store ``output`` (see AtlasStore).

    A fresh folder gets a manifest with the spec fingerprint, the cells' hashes and the chunk
    size (``chunk_size``, default :func:`chunk_size_for` a measured cell and ``task_seconds``
    per task); an existing one is
    refused unless ``resume``, and resumed only when its manifest matches the spec; chunk files
    of another chunking are removed (their cells would repeat).  Chunks not yet stored go to
    ``executor`` (default serial), one task each, and are stored as they finish.  ``cancel()``
    stops within one chunk (finished chunks stay stored).  A write that fails (disk full) is an
    :class:`AtlasWriteError` and leaves no partial file; what was stored stays resumable.
    """
    t0 = time.perf_counter()
    spec, confs, cells, failures = plan if plan is not None else plan_atlas(spec)
    ex = executor or SerialExecutor()
    store = AtlasStore(output)
    size = _prepare_store(store, spec, confs, cells, failures, resume,
                          chunk_size, task_seconds, ex, cancel)
    bounds = chunk_bounds(len(cells), size)
    names = [store.chunk_name(i, cells[a:b]) for i, (a, b) in enumerate(bounds)]
    store.remove_foreign(set(names))            # another chunking's rows would repeat cells
    have = store.finished()
    todo = [i for i, n in enumerate(names) if n not in have]
    done = sum(b - a for i, (a, b) in enumerate(bounds) if names[i] in have)
    job = ChunkJob(spec, tuple(confs))
    computed, best, canceled = 0, math.nan, False
    try:
        for k, rows in ex.imap(job, [cells[slice(*bounds[i])] for i in todo], cancel):
            store.write_chunk(names[todo[k]], rows)
            computed += len(rows)
            done += len(rows)
            lams = [r['lambda_max'] for r in rows if r['competent']]
            if lams:
                best = max(lams) if math.isnan(best) else max(best, *lams)
            if progress is not None:
                progress(done, len(cells), best, time.perf_counter() - t0, computed)
    except EvaluationCanceled:
        canceled = True
    except AtlasWriteError as exc:
        raise AtlasWriteError(f'{exc}; {done} of {len(cells)} cells stored (free space, then '
                              'resume)') from exc
    summary: dict[str, Any] = {}
    if done == len(cells):
        table = store.read()
        summary = write_summaries(store, table, spec)
        best = summary['best_lambda_max']
    return AtlasResult(store.path, len(cells), done, computed, len(bounds), size, canceled,
                       time.perf_counter() - t0, failures, best, summary)


# --- summaries -------------------------------------------------------------------------------
def goal_summary(table: Any) -> Any:
    """Per (orientation, goal): the best lambda_max over configurations and which one gives it.

    Returns a pyarrow table: orientation, goal, dx, dy, dz, lambda_max (0 where no
    configuration is competent), best_label, competent_configurations.
    """
    import pyarrow as pa

    cols = {k: table.column(k).to_pylist() for k in
            ('orientation', 'goal', 'dx', 'dy', 'dz', 'lambda_max', 'competent', 'label')}
    best: dict[tuple[int, int], dict[str, Any]] = {}
    for i in range(table.num_rows):
        key = (cols['orientation'][i], cols['goal'][i])
        b = best.setdefault(key, {'orientation': key[0], 'goal': key[1], 'dx': cols['dx'][i],
                                  'dy': cols['dy'][i], 'dz': cols['dz'][i], 'lambda_max': 0.0,
                                  'best_label': '', 'competent_configurations': 0})
        if cols['competent'][i]:
            b['competent_configurations'] += 1
            if cols['lambda_max'][i] > b['lambda_max'] or not b['best_label']:
                b['lambda_max'], b['best_label'] = cols['lambda_max'][i], cols['label'][i]
    return pa.Table.from_pylist([best[k] for k in sorted(best)])


def write_summaries(store: Any, table: Any, spec: AtlasSpec) -> dict[str, Any]:
    """``goals.parquet`` (max over configurations per goal), ``summary.json`` and a heatmap.

    ``store``: an :class:`AtlasStore` (or its folder).
    """
    import pyarrow.parquet as pq

    goals = goal_summary(table)
    store = store if isinstance(store, AtlasStore) else AtlasStore(store)
    buf = io.BytesIO()
    pq.write_table(goals, buf)
    store._write_atomic(store.path, 'goals.parquet', buf.getvalue())
    lam = np.asarray(table.column('lambda_max').to_pylist(), dtype=float)
    comp = np.asarray(table.column('competent').to_pylist(), dtype=bool)
    status = table.column('status').to_pylist()
    binding = table.column('binding').to_pylist()
    families: dict[str, int] = {}
    for b, c in zip(binding, comp, strict=True):
        if c and b:
            families[b] = families.get(b, 0) + 1
    glam = np.asarray(goals.column('lambda_max').to_pylist(), dtype=float)
    summary = {
        'cells': int(table.num_rows), 'competent': int(comp.sum()),
        'errors': int(sum(s == 'error' for s in status)),
        'unreachable': int(sum(s == 'unreachable' for s in status)),
        'best_lambda_max': float(lam[comp].max()) if comp.any() else 0.0,
        'median_lambda_max': float(np.median(lam[comp])) if comp.any() else 0.0,
        'goals': int(goals.num_rows), 'goals_reachable': int((glam > 0).sum()),
        'binding_families': families}
    files = []
    try:
        png = io.BytesIO()
        plot_atlas_slice(goals, spec.grid, png)
        files = [str(store._write_atomic(store.path, 'atlas_slice.png', png.getvalue()))]
    except (ImportError, ValueError):      # no matplotlib, or a grid without a planar slice
        pass
    summary['figures'] = files
    store._write_atomic(store.path, 'summary.json',
                        json.dumps(jsonable(summary), indent=1, allow_nan=False).encode())
    return summary


def plot_atlas_slice(goals: Any, grid: GoalGrid, path: Any, orientation: int = 0) -> Any:
    """Heatmap of max-over-configurations lambda_max over (dx, dy), at the middle dz plane.

    ``path``: a file name or a binary file object (PNG).  Box grids only (a shell has no plane
    to slice).
    """
    if grid.kind != 'box':
        raise ValueError('plot_atlas_slice: box grids only')
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    nx, ny, nz = grid.points
    rows = [r for r in goals.to_pylist() if r['orientation'] == orientation]
    lam = np.zeros((nx, ny, nz))
    for r in rows:
        g = int(r['goal'])
        lam[g // (ny * nz), (g // nz) % ny, g % nz] = r['lambda_max']
    k = nz // 2
    zs = np.linspace(grid.lower[2], grid.upper[2], nz)
    fig, ax = plt.subplots(figsize=(5.0, 4.0))
    # A single row or column of goals (lower == upper) gets a unit-wide cell, not a zero span.
    ext = [v for i in (0, 1) for v in ((grid.lower[i] - 0.5, grid.upper[i] + 0.5)
                                      if grid.lower[i] == grid.upper[i]
                                      else (grid.lower[i], grid.upper[i]))]
    sl = lam[:, :, k]
    # A goal at (or next to) the start pose carries up to lambda_upper: colours up to the
    # 95th percentile, so that one such cell does not flatten the rest of the map.
    top = float(np.percentile(sl, 95)) if sl.size > 4 else float(sl.max())
    im = ax.imshow(sl.T, origin='lower', extent=ext, aspect='auto', cmap='viridis', vmin=0.0,
                   vmax=top if top > 0 else None)
    fig.colorbar(im, ax=ax, label='lambda_max (max over configurations)',
                 extend='max' if sl.max() > top else 'neither')
    ax.set_xlabel('goal dx from start [m]')
    ax.set_ylabel('goal dy from start [m]')
    ax.set_title(f'capacity atlas, dz = {zs[k]:+.2f} m, orientation {orientation}')
    fig.tight_layout()
    fig.savefig(path, dpi=110, format='png')
    plt.close(fig)
    return path


def iter_rows(table: Any) -> Iterator[dict[str, Any]]:
    """The rows of a cells table as dicts."""
    yield from table.to_pylist()
