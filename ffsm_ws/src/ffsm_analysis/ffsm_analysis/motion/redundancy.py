"""Redundancy resolution of Eq. 10: the paper's minimum-norm solution and null-space schemes.

Eq. 10 takes the minimum-norm solution ``qdot_0 = A^+ b`` of ``A qdot = b``.  A redundant arm
(n joints > rank A rows) has a self-motion ``qdot_0 + Z w`` with ``Z`` an orthonormal basis of
the null space of ``A`` (``A Z = 0``): the tracked quantities, and with them the end-effector
velocity, do not change, and the base still moves by ``J_bm qdot`` so the momentum stays zero.
A :class:`NullSpaceObjective` chooses the self-motion that minimizes an objective over it; the
quadratic ones ``|C qdot|^2`` (gradient projection solved in closed form at each sample) as::

    w* = -(C Z)^+ C qdot_0,        qdot = qdot_0 + k Z w*,    0 <= k <= 1 (``gain``)

``k = 1`` is the minimizer within the null space, smaller ``k`` a partial step.  Objectives:

* ``base_reaction``: ``C = J_bm,w`` -- the base angular rate |w_b| caused by the arm (Eq. 12),
  i.e. the attitude disturbance of Eq. 17 that the self-motion can remove;
* ``kinetic_energy``: ``C = L^T`` with ``L L^T = H* = H_m - H_bm^T H_b^-1 H_bm`` -- the kinetic
  energy of the free-floating system at zero momentum, which lowers the joint-torque demand
  (the dynamically consistent inverse);
* ``joint_rate``: the largest joint rate over its limit, ``max_i |qdot_i| / qdot_max_i`` -- the
  quantity Eq. 19 bounds (an infinity norm, so not of the quadratic form; solved exactly).

With no redundancy (rank A = n) every scheme is the minimum-norm solution.

A new scheme is one class with a ``name`` and ``resolve`` (a :class:`NullSpaceObjective`
subclass takes ``gain`` and ``qdot_max``) and :func:`register_scheme`: it is then a valid
``task.redundancy_resolution`` (YAML), ``TaskSpec.redundancy`` and
``TaskDefinition.redundancy_resolution`` (requests); the kernel's decision sends it to the
Python loop.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import ClassVar

import numpy as np
from scipy.linalg import cho_factor, null_space

from ffsm_analysis.model.errors import InputError

SCHEMES = ('min_norm', 'base_reaction', 'kinetic_energy', 'joint_rate')    # the shipped ones


class RedundancyError(InputError):
    """Invalid redundancy-resolution settings; the message names the field."""


@dataclass
class MinimumNorm:
    """The paper's Eq. 10: ``qdot = A^+ b``."""

    name: ClassVar[str] = 'min_norm'
    gain: float = 0.0

    def resolve(self, qdot0: np.ndarray, a: np.ndarray, m: np.ndarray,
                j_bm: np.ndarray) -> np.ndarray:
        """``qdot`` from the minimum-norm solution ``qdot0`` (unchanged)."""
        return qdot0


@dataclass
class NullSpaceObjective(MinimumNorm):
    """Minimum-norm solution plus the self-motion minimizing ``|C qdot|^2`` (module docstring)."""

    gain: float = 1.0
    qdot_max: np.ndarray | None = None

    def weight(self, m: np.ndarray, j_bm: np.ndarray) -> np.ndarray:
        """The objective's matrix ``C`` at this sample."""
        raise NotImplementedError

    def null_basis(self, a: np.ndarray) -> np.ndarray:
        """Orthonormal basis ``Z`` of the null space of ``A`` (n x r, possibly r = 0)."""
        return null_space(a, rcond=1e-10)

    def resolve(self, qdot0: np.ndarray, a: np.ndarray, m: np.ndarray,
                j_bm: np.ndarray) -> np.ndarray:
        z = self.null_basis(a)
        if z.shape[1] == 0 or self.gain == 0.0:
            return qdot0
        c = self.weight(m, j_bm)
        cz = c @ z
        u, s, vt = np.linalg.svd(cz, full_matrices=False)
        keep = s > 1e-12 * max(1.0, float(np.linalg.norm(c, 2)))
        if not np.any(keep):
            return qdot0                         # the objective does not see the self-motion
        w = -(vt[keep].T / s[keep]) @ (u[:, keep].T @ (c @ qdot0))
        return qdot0 + self.gain * (z @ w)


class BaseReaction(NullSpaceObjective):
    """Minimize the base angular rate ``|J_bm,w qdot|`` (Eq. 12)."""

    name = 'base_reaction'

    def weight(self, m: np.ndarray, j_bm: np.ndarray) -> np.ndarray:
        return j_bm[3:]


class KineticEnergy(NullSpaceObjective):
    """Minimize ``qdot^T H* qdot`` with ``H* = H_m - H_bm^T H_b^-1 H_bm``."""

    name = 'kinetic_energy'

    def weight(self, m: np.ndarray, j_bm: np.ndarray) -> np.ndarray:
        h_star = m[6:, 6:] + m[6:, :6] @ j_bm          # j_bm = -H_b^-1 H_bm
        c, _ = cho_factor(0.5 * (h_star + h_star.T), lower=True)
        return np.tril(c).T


class JointRateBalance(NullSpaceObjective):
    """Minimize the largest joint rate over its limit, ``max_i |qdot_i| / qdot_max_i``.

    The objective of Eq. 19 itself (the minimum-norm solution minimizes the 2-norm instead).
    Over a one-dimensional null space ``qdot_0 + w z`` it is a convex piecewise-linear function
    of ``w`` whose minimum lies where two of the lines ``+-(qdot_0,i + w z_i) / qdot_max_i``
    cross: found exactly among those crossings.  Larger null spaces use a linear program.
    """

    name = 'joint_rate'

    def resolve(self, qdot0: np.ndarray, a: np.ndarray, m: np.ndarray,
                j_bm: np.ndarray) -> np.ndarray:
        z = self.null_basis(a)
        if z.shape[1] == 0 or self.gain == 0.0:
            return qdot0
        c, d = qdot0 / self.qdot_max, z / self.qdot_max[:, None]
        if z.shape[1] == 1:
            w = _minimax_1d(c, d[:, 0])
            return qdot0 + self.gain * w * z[:, 0]
        return qdot0 + self.gain * (z @ _minimax_lp(c, d))


def _minimax_1d(c: np.ndarray, d: np.ndarray) -> float:
    """``argmin_w max_i |c_i + w d_i|`` (exact: the optimum is a crossing of two lines)."""
    lines_a = np.r_[c, -c]
    lines_b = np.r_[d, -d]
    live = np.abs(lines_b) > 1e-15
    if not np.any(live):
        return 0.0
    ai, bi = lines_a[:, None], lines_b[:, None]
    with np.errstate(divide='ignore', invalid='ignore'):
        w = (lines_a[None, :] - ai) / (bi - lines_b[None, :])
    cand = np.r_[0.0, w[np.isfinite(w)]]
    f = np.max(lines_a[None, :] + cand[:, None] * lines_b[None, :], axis=1)
    return float(cand[int(np.argmin(f))])


def _minimax_lp(c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """``argmin_w max_i |c_i + (d w)_i|`` by linear programming (HiGHS)."""
    from scipy.optimize import linprog

    n, r = d.shape
    # variables [w (r), s]; minimize s subject to +-(c + d w) <= s.
    a_ub = np.block([[d, -np.ones((n, 1))], [-d, -np.ones((n, 1))]])
    b_ub = np.r_[-c, c]
    res = linprog(np.r_[np.zeros(r), 1.0], A_ub=a_ub, b_ub=b_ub,
                  bounds=[(None, None)] * (r + 1), method='highs')
    return res.x[:r] if res.success else np.zeros(r)


_SHIPPED = (MinimumNorm, BaseReaction, KineticEnergy, JointRateBalance)
_CLASSES: dict[str, type[MinimumNorm]] = {c.name: c for c in _SHIPPED}


def registered_schemes() -> tuple[str, ...]:
    """The names of every registered scheme (the shipped :data:`SCHEMES` first)."""
    return tuple(_CLASSES)


def register_scheme(cls: type[MinimumNorm]) -> type[MinimumNorm]:
    """Add scheme ``cls`` under ``cls.name`` (a new identifier); usable as a decorator.

    ``cls`` is a :class:`MinimumNorm` subclass built as ``cls(gain=..., qdot_max=...)`` (a
    :class:`NullSpaceObjective` subclass) whose ``resolve`` adds its null-space term.
    """
    if not (isinstance(cls, type) and issubclass(cls, MinimumNorm)):
        raise TypeError(f'redundancy scheme {cls!r}: must subclass MinimumNorm')
    name = getattr(cls, 'name', '')
    if not (isinstance(name, str) and name.isidentifier()) or name in _CLASSES:
        raise ValueError(f'redundancy scheme {name!r}: taken or not an identifier')
    _CLASSES[name] = cls
    return cls


def unregister_scheme(name: str) -> None:
    """Remove a scheme added by :func:`register_scheme` (the shipped ones stay)."""
    if name in SCHEMES or name not in _CLASSES:
        raise ValueError(f'redundancy scheme {name!r}: not a registered extra scheme')
    del _CLASSES[name]


def redundancy_resolution(name: str, gain: float = 1.0,
                          qdot_max: np.ndarray | None = None) -> MinimumNorm:
    """The scheme called ``name`` (one of :func:`registered_schemes`) with gain ``gain``."""
    if name not in _CLASSES:
        raise RedundancyError(f'task.redundancy_resolution: unknown scheme {name!r}; one of '
                              f'{list(_CLASSES)}')
    if name == 'min_norm':
        return MinimumNorm()
    if not (math.isfinite(gain) and 0.0 <= gain <= 1.0):
        raise RedundancyError(f'task.redundancy_gain: must be in [0, 1], got {gain}')
    qd = None
    if name == 'joint_rate':
        qd = np.asarray(qdot_max, dtype=float)
        if not np.all(np.isfinite(qd)) or np.any(qd <= 0.0):
            raise RedundancyError('task.redundancy_resolution: joint_rate needs a finite rate '
                                  'limit (limits.qdot_max) for every joint')
    return _CLASSES[name](gain=gain, qdot_max=qd)  # type: ignore[call-arg]
