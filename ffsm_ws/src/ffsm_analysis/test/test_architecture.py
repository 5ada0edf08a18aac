"""Architecture checks (issue #23): layer contracts and no import circles in ffsm_analysis.

* ``.importlinter`` (import-linter): the ROS-free core (the layer subpackages model, motion,
  capacity, scenario, optimization, study, cli) imports neither ROS packages nor the node layer,
  and each layer imports only the layers below it; every module sits in a layer.
* No import circle between the package's modules (direct imports, function-level and
  ``TYPE_CHECKING`` imports included, as grimp sees them).
* The core's entry points take a :class:`~ffsm_analysis.scenario.problem.Problem`: no function,
method or
  dataclass of a core module has a ``task_overrides`` parameter (override mappings end at the
  request layer).
"""

import configparser
from pathlib import Path
import subprocess
import sys

import pytest

PACKAGE_DIR = Path(__file__).resolve().parents[1]
CONFIG = PACKAGE_DIR / '.importlinter'
APPLICATIONS = {'demo'}          # ROS applications beside the node layer (they start nodes)

grimp = pytest.importorskip('grimp', reason='import-linter (grimp) not installed')


def _core_modules() -> set[str]:
    """Every module of the ROS-free core (the layer subpackages but nodes)."""
    root = PACKAGE_DIR / 'ffsm_analysis'
    return {f'ffsm_analysis.{d.name}.{f.stem}' for d in root.iterdir()
            if (d / '__init__.py').is_file() and d.name != 'nodes'
            for f in d.glob('*.py') if f.stem != '__init__'}


def _layers_on_disk() -> set[str]:
    root = PACKAGE_DIR / 'ffsm_analysis'
    return {d.name for d in root.iterdir() if (d / '__init__.py').is_file()}


def test_every_module_sits_in_a_layer_under_the_contracts():
    """No flat core module: every module is in a layer subpackage (or is an application), and
    the subpackages on disk are exactly the layers of the contracts (a new layer is listed)."""
    cp = configparser.ConfigParser()
    cp.read(CONFIG)
    core = {m.removeprefix('ffsm_analysis.')
            for m in cp['importlinter:contract:core-without-ros']['source_modules'].split()}
    layers = [m.removeprefix('ffsm_analysis.')
              for m in cp['importlinter:contract:layers']['layers'].split()]
    flat = {f.stem for f in (PACKAGE_DIR / 'ffsm_analysis').glob('*.py')} - {'__init__'}
    assert flat == APPLICATIONS, f'move into a layer subpackage: {sorted(flat - APPLICATIONS)}'
    assert set(layers) == _layers_on_disk() | APPLICATIONS, layers
    assert core == _layers_on_disk() - {'nodes'}, core
    assert layers[:2] == ['demo', 'nodes']           # the ROS layer and its application on top


def test_import_linter_contracts_hold():
    exe = Path(sys.executable).with_name('lint-imports')
    cmd = [str(exe)] if exe.exists() else [sys.executable, '-m', 'importlinter.cli']
    out = subprocess.run([*cmd, '--config', str(CONFIG), '--no-cache'], cwd=PACKAGE_DIR,
                         capture_output=True, text=True, timeout=300, check=False)
    assert out.returncode == 0, out.stdout + out.stderr
    assert 'Contracts: 2 kept, 0 broken' in out.stdout, out.stdout


def _cycles(graph, modules):
    adj = {m: {x for x in graph.find_modules_directly_imported_by(m) if x in modules}
           for m in modules}
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in adj[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for m in sorted(modules):
        if m not in index:
            visit(m)
    return out


def test_no_import_circles():
    graph = grimp.build_graph('ffsm_analysis')
    modules = {m for m in graph.modules if m.startswith('ffsm_analysis')}
    assert _cycles(graph, modules) == []
    # The detector finds a circle when there is one (a two-module circle injected).
    mlcc, tracking = 'ffsm_analysis.capacity.mlcc', 'ffsm_analysis.motion.tracking'
    graph.add_import(importer=mlcc, imported=tracking)
    graph.add_import(importer=tracking, imported=mlcc)
    assert [mlcc, tracking] in _cycles(graph, modules)


# Functions over MAX_FUNCTION_LINES (issue #23, item 5): the ones that were longer when the
# check came in, at their length then.  They may shrink (then lower or drop the entry), never
# grow; a new long function fails.  Splitting these is open work of issue #23
# (``TrajectoryTracker.simulate``, once 134 lines, is split: tracking.PythonLoop / _LoopRun).
MAX_FUNCTION_LINES = 60
LONG_FUNCTIONS = {
    ('demo.py', 'main'): 79,
    ('nodes/analysis_node.py', '__init__'): 86,
    ('optimization/pso.py', 'particle_swarm'): 73,
    ('study/sweeps.py', 'configuration_sweep'): 62,
    ('capacity/time_optimal.py', 'time_optimal_timing'): 73,
    ('motion/tracking.py', 'check'): 64,
}


def _function_lengths() -> dict[tuple[str, str], int]:
    import ast

    root = PACKAGE_DIR / 'ffsm_analysis'
    out: dict[tuple[str, str], int] = {}
    for path in sorted(root.rglob('*.py')):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                key = (path.relative_to(root).as_posix(), node.name)
                out[key] = max(out.get(key, 0), node.end_lineno - node.lineno + 1)
    return out


def test_no_function_grows_past_the_length_limit():
    lengths = _function_lengths()
    long = {k: n for k, n in lengths.items() if n > MAX_FUNCTION_LINES}
    new = {k: n for k, n in long.items() if k not in LONG_FUNCTIONS}
    assert not new, f'functions over {MAX_FUNCTION_LINES} lines (split them): {new}'
    grown = {k: (n, LONG_FUNCTIONS[k]) for k, n in long.items() if n > LONG_FUNCTIONS[k]}
    assert not grown, f'listed long functions grew (now, listed): {grown}'
    stale = {k: v for k, v in LONG_FUNCTIONS.items() if lengths.get(k, 0) <= MAX_FUNCTION_LINES}
    assert not stale, f'no longer long or gone: remove them from LONG_FUNCTIONS: {stale}'


def _core_callables(module):
    """Functions, methods and classes defined in ``module`` (imported names excluded)."""
    import inspect

    for name, obj in vars(module).items():
        if getattr(obj, '__module__', None) != module.__name__:
            continue
        if inspect.isfunction(obj):
            yield name, obj
        elif inspect.isclass(obj):
            yield name, obj
            for attr, member in vars(obj).items():
                fn = member.__func__ if isinstance(member, (classmethod, staticmethod)) else member
                if inspect.isfunction(fn):
                    yield f'{name}.{attr}', fn


def test_no_core_signature_takes_task_overrides():
    """Issue #23, item 1: the Problem is the currency below the request layer."""
    import importlib
    import inspect

    bad, seen = [], 0
    for mod_name in sorted(_core_modules()):
        module = importlib.import_module(mod_name)
        for name, obj in _core_callables(module):
            try:
                params = inspect.signature(obj).parameters
            except (TypeError, ValueError):
                continue
            seen += 1
            if any('overrides' in p and p != 'overrides' or p == 'task_overrides'
                   for p in params):
                bad.append(f'{mod_name}.{name}{inspect.signature(obj)}')
    assert seen > 300                     # the walk reaches the core's functions and methods
    assert not bad, f'override mappings below the request layer: {bad}'
    # The check sees a parameter where there is one.
    assert 'task_overrides' in inspect.signature(_example_with_overrides).parameters


def _example_with_overrides(problem, task_overrides=None):
    return problem, task_overrides
