"""The backend boundary of a tracking run: what goes in, where it runs, what comes out (issue #23).

A run of :meth:`TrajectoryTracker.simulate
<ffsm_analysis.motion.tracking.TrajectoryTracker.simulate>`
is split as in Pinocchio and crocoddyl (``Model``/``Data``):

* :class:`RunSpec`: the run's immutable inputs (frozen): the manipulator, the sampled path, the
  initial state, the constraint families, the task terms the backends choose by, and the payload
  as an *input*: the last link's spatial inertia with the payload fused at lambda (Eq. 5,
  :meth:`FreeFloatingManipulator.fused_last_link
  <ffsm_analysis.model.free_floating.FreeFloatingManipulator.fused_last_link>`), lambda and early
  exit.
* :class:`RunData`: the mutable state a run writes, one per tracker: a private copy of the
  system's ``pin.Model`` (its last link holds the fused body of the current run), its
  ``pin.Data`` and the compiled kernel's workspace.  The system's shared model is never written
  by a run, so trackers with different lambda on one system do not interfere.
* :class:`Backend`: ``run(spec, data) -> RunRecord``.  Two implementations: the Python loop
  (``tracking.PythonLoop``, the reference) and the compiled kernel (``kernel.COMPILED``);
  :func:`ffsm_analysis.motion.kernel.select` is the one place that chooses between them.
* :class:`RunRecord`: the arrays and the first violation of one run, from which the tracker
  builds its :class:`~ffsm_analysis.motion.tracking.TrackingResult`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import pinocchio as pin

from ffsm_analysis.model.free_floating import FreeFloatingManipulator
from ffsm_analysis.motion.constraints import Constraint, Violation
from ffsm_analysis.motion.trajectory import CartesianPath

__all__ = ['Backend', 'RunData', 'RunRecord', 'RunSource', 'RunSpec']


@dataclass(frozen=True, eq=False)
class RunSpec:
    """The immutable inputs of one tracking run (Sections 3.1 and 3.3 (4); SI units, radians).

    ``mode`` is the tracking mode number, ``closed_loop`` whether its rows of Eq. 10 feed back
    the end-effector error, ``momentum`` the initial momentum [P; L_G] (None: zero, Eq. 2),
    ``redundancy`` the name of the resolution of Eq. 10 and ``base_control`` the base attitude
    control mode (``'free_floating'``: the paper).  ``last_link`` is the last link's spatial
    inertia with the payload fused at ``lam`` (Eq. 5), the only way the payload enters a run.
    """

    system: FreeFloatingManipulator
    path: CartesianPath
    q0: np.ndarray
    dt: float
    families: tuple[Constraint, ...]
    needs_ee_error: bool
    mode: int
    closed_loop: bool
    momentum: np.ndarray | None
    redundancy: str
    base_control: str
    last_link: pin.Inertia
    lam: float
    early_exit: bool
    cancel: Callable[[], bool] | None = None

    @property
    def samples(self) -> int:
        """Number of path samples k."""
        return self.path.samples


class RunSource(Protocol):
    """What builds run specs (a :class:`~ffsm_analysis.motion.tracking.TrajectoryTracker`)."""

    def run_spec(self, payload: object = None, lam: float = 0.0,
                 early_exit: bool = True) -> RunSpec:
        """The :class:`RunSpec` of one run with ``payload`` at ``lam``."""
        ...


class RunData:
    """The mutable state of a tracker's runs (crocoddyl's ``Data``; one run at a time).

    ``model`` is a private copy of the system's model (built once, ~10 us): each run writes its
    fused last link there (:meth:`fuse`), never into ``system.model``.  ``data`` is its
    ``pin.Data`` (built on first use, by the Python loop); ``compiled`` holds what the compiled
    kernel keeps between runs (its motion workspace on ``model`` and its constraint checks),
    built by the kernel on first use.
    Pickling keeps only the shared model (a reference the pickle shares with the system) and
    builds the rest again, so trackers stay picklable and small.
    """

    def __init__(self, system: FreeFloatingManipulator) -> None:
        self.system = system
        self.model = system.model.copy()
        self.last_joint = system.last_joint
        self.compiled: object | None = None
        self._data: pin.Data | None = None
        self._scene_data: dict[int, tuple[Any, Any]] = {}

    @property
    def data(self) -> pin.Data:
        """The ``pin.Data`` of ``model`` (built on first use: compiled runs keep their own)."""
        if self._data is None:
            self._data = self.model.createData()
        return self._data

    def __reduce__(self) -> tuple:
        return RunData, (self.system,)

    def scene_data(self, scene: Any) -> Any:
        """The distance queries' mutable data of collision ``scene`` (issue #30; one per scene)."""
        got = self._scene_data.get(id(scene))
        if got is None or got[0] is not scene:
            if len(self._scene_data) > 8:
                self._scene_data.clear()
            got = (scene, scene.create_data())
            self._scene_data[id(scene)] = got
        return got[1]

    def fuse(self, body: pin.Inertia) -> None:
        """The run's last link with its payload (Eq. 5) into the private model."""
        self.model.inertias[self.last_joint] = body


@dataclass
class RunRecord:
    """What a backend returns: the first ``done`` samples of a run's arrays and its violation.

    ``qfull`` (k, 7 + n) configurations, ``v`` (k, 6 + n) velocities (local base twist; joint
    rates), ``qdd``/``tau`` (k, n), ``euler`` (k, 3) base attitude Phi_b; optional
    ``ee_error`` (k, 2) and the wheels' momentum and torque (k, 3; issue #22).
    """

    violation: Violation | None
    done: int
    qfull: np.ndarray
    v: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    euler: np.ndarray
    ee_error: np.ndarray | None = None
    wheel_momentum: np.ndarray | None = None
    wheel_torque: np.ndarray | None = None


class Backend(Protocol):
    """Where a tracking run is computed: ``run`` returns the same record on every backend."""

    name: str

    def run(self, spec: RunSpec, data: RunData) -> RunRecord:
        """One run of ``spec`` with the workspace ``data``."""
        ...
