"""Constraints of the MLCC (Eqs. 17-19), their Eq. 21 tolerances, and the optional extra kinds.

One vocabulary (issue #23): a *quantity* is a (k, m) series of the motion (joint rates, joint
angles, base Euler angles, ...) with its units and how it is read from a run and from a block of
samples (:class:`Quantity`, :data:`QUANTITY_REGISTRY`); a *constraint family* is one class that
declares its name, kind code (``ffsm_msgs/BindingConstraint``), quantity, labels and its limit
fields (:class:`LimitField`: units, YAML keys incl. ``_deg``, default, validation, Eq. 21
tolerance).  Everything that reads constraints -- the block checker of a tracking run, margins,
the Eq. 21 boundary test, the binding, YAML and message conversion, the kernel's codes -- loops
over the registered families (:func:`registered_families`), in the order a sample is checked
(Section 3.3 (4): J* -> qdot -> q -> Phi_b -> tau, then the optional kinds).  A new family is one
class plus :func:`register_family` (and, when shipped, its ``KIND_*`` constant in the msg).

A family is either two-sided (``lo <= x <= hi``, :class:`RangeConstraint`) or on a magnitude
(``|x| <= max``, :class:`MagnitudeConstraint`).  Quantities sampled after the step
(``q_{j+1}``, ``Phi_b(t_{j+1})``) have ``after_step = True``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, fields
from enum import IntEnum
import math
from typing import Any, ClassVar

import numpy as np

from ffsm_analysis.model.errors import InputError

AXIS_NAMES = ('alpha_b (z)', 'beta_b (y)', 'gamma_b (x)')
EE_ERROR_NAMES = ('position', 'orientation')
WHEEL_AXIS_NAMES = ('x_b', 'y_b', 'z_b')      # base-frame axes of the wheel (CMG) array


class ConstraintKind(IntEnum):
    """Constraint families, numbered as in ``ffsm_msgs/BindingConstraint``."""

    NONE = 0
    JOINT_RATE = 1
    JOINT_ANGLE = 2
    BASE_ATTITUDE = 3
    JOINT_TORQUE = 4
    SINGULARITY = 5
    BASE_RATE = 6
    EE_TRACKING_ERROR = 7
    WHEEL_MOMENTUM = 8
    WHEEL_TORQUE = 9
    CLEARANCE = 10


class LimitsError(InputError):
    """Invalid limits; the message names the field."""


def _vec(value: object, n: int, name: str, positive: bool = False,
         unbounded: bool = False) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.size == 1 and n > 1:
        arr = np.full(n, float(arr[0]))
    if arr.shape != (n,):
        raise LimitsError(f'limits.{name}: expected {n} values, got {arr.size}')
    if np.any(np.isnan(arr)) or (not unbounded and not np.all(np.isfinite(arr))):
        raise LimitsError(f'limits.{name}: must be finite')
    if positive and np.any(arr <= 0.0):
        raise LimitsError(f'limits.{name}: must be > 0')
    return arr


def _off_or_positive(value: object, name: str) -> float:
    v = float(value)
    if not math.isfinite(v) or v < 0.0:
        raise LimitsError(f'limits.{name}: must be finite and >= 0 (0 = off), got {v}')
    return v


def _axis_limits(value: object, name: str) -> np.ndarray:
    """Per-base-axis device limit: empty (off) or 3 values > 0 (inf: that axis unbounded)."""
    arr = np.atleast_1d(np.asarray(value if value is not None else (), dtype=float)).ravel()
    if arr.size == 0:
        return np.zeros(0)
    if arr.size == 1:
        arr = np.full(3, float(arr[0]))
    if arr.shape != (3,):
        raise LimitsError(f'limits.{name}: expected 3 values (base axes x, y, z) or none (off), '
                          f'got {arr.size}')
    if np.any(np.isnan(arr)) or np.any(arr <= 0.0):
        raise LimitsError(f'limits.{name}: must be > 0 per axis (inf: unbounded), got '
                          f'{arr.tolist()}')
    return arr


def _optional_value(value: object, name: str) -> np.ndarray:
    """An optional limit: empty (off) or one finite value (any sign)."""
    arr = np.atleast_1d(np.asarray(value if value is not None else (), dtype=float)).ravel()
    if arr.size > 1:
        raise LimitsError(f'limits.{name}: expected one value or none (off), got {arr.size}')
    if arr.size and not np.all(np.isfinite(arr)):
        raise LimitsError(f'limits.{name}: must be finite, got {arr.tolist()}')
    return arr


def _tolerance(tol: object, limit: float, name: str) -> float:
    """Eq. 21 tolerance of an optional kind: given (> 0), or 1 % of the limit when 0."""
    t = float(tol)
    if not math.isfinite(t) or t < 0.0:
        raise LimitsError(f'limits.{name}: must be finite and >= 0 (0 = 1 % of the limit)')
    return t if t > 0.0 else 0.01 * limit


# --- quantities ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Quantity:
    """A (k, m) series of the motion that constraint families read.

    ``of_run`` reads it from a :class:`~ffsm_analysis.motion.tracking.TrackingResult` (k samples),
    ``of_block`` from a :class:`~ffsm_analysis.motion.tracking.SampleBlock` of the block checker
    (its
    rows); a derived quantity (a norm of the base twist, ...) computes itself from the fields of
    either.  ``kernel_code`` is its code in the compiled kernel's ``enum Quantity`` (None: the
    kernel does not compute it, and runs that check it take the Python loop).
    """

    name: str
    units: str
    of_run: Callable[[Any], np.ndarray]
    of_block: Callable[[Any], np.ndarray]
    kernel_code: int | None = None


QUANTITY_REGISTRY: dict[str, Quantity] = {}


def register_quantity(quantity: Quantity) -> Quantity:
    """Add ``quantity`` to :data:`QUANTITY_REGISTRY` (a name already taken by another: error)."""
    old = QUANTITY_REGISTRY.get(quantity.name)
    if old is not None and old != quantity:
        raise ValueError(f'quantity {quantity.name!r} is already registered')
    QUANTITY_REGISTRY[quantity.name] = quantity
    return quantity


def _or_zeros(x: np.ndarray | None, rows: int, m: int) -> np.ndarray:
    return x if x is not None else np.zeros((rows, m))


def _clearance_of_block(block: Any) -> np.ndarray:
    raise LimitsError('clearance: measured on the whole motion by the collision scene '
                      '(posthoc), not by the block checker')


def _rate_norm(twist: np.ndarray | None, rows: int, part: slice) -> np.ndarray:
    """(rows, 1) norm of ``twist[:, part]`` (zeros without a twist)."""
    if twist is None:
        return np.zeros((rows, 1))
    return np.linalg.norm(twist[:, part], axis=1)[:, None]


for _q in (
        Quantity('qdot', 'rad/s', lambda r: r.qdot, lambda b: b.qdot, 0),
        Quantity('q', 'rad', lambda r: r.q, lambda b: b.q, 1),
        Quantity('euler', 'rad', lambda r: r.base_euler, lambda b: b.euler, 2),
        Quantity('tau', 'N m', lambda r: r.tau, lambda b: b.tau, 3),
        # |w_b| (Eq. 12): the local base twist's angular part has the inertial twist's norm.
        Quantity('base_rate', 'rad/s',
                 lambda r: _rate_norm(r.base_twist_local, r.times.size, slice(3, 6)),
                 lambda b: _rate_norm(b.base_twist, b.rows, slice(3, 6)), 4),
        Quantity('ee_error', 'm, rad', lambda r: r.ee_error, lambda b: b.ee_error),
        Quantity('wheel_momentum', 'N m s',
                 lambda r: _or_zeros(r.wheel_momentum, r.times.size, 3),
                 lambda b: b.wheel_momentum),
        Quantity('wheel_torque', 'N m', lambda r: _or_zeros(r.wheel_torque, r.times.size, 3),
                 lambda b: b.wheel_torque),
        # Issue #30: signed distance of every active collision pair (m), on q_j (base pose
        # included); measured by the run's collision scene after the motion (``posthoc``).
        Quantity('clearance', 'm', lambda r: r.clearance(), _clearance_of_block)):
    register_quantity(_q)


def kernel_quantity_codes() -> dict[str, int]:
    """Quantity name -> code of the compiled kernel's ``enum Quantity`` (the kernel's subset)."""
    return {q.name: q.kernel_code for q in QUANTITY_REGISTRY.values()
            if q.kernel_code is not None}


# --- limit fields -------------------------------------------------------------------------------

_SHAPES = ('joints', 'xyz', 'scalar', 'axes', 'optional')
_CHECKS = ('bound', 'rate', 'positive', 'off', 'tolerance', 'axes', 'finite')


@dataclass(frozen=True)
class LimitField:
    """One limit (or Eq. 21 tolerance) field of a family: its name in YAML, msgs and SI units.

    ``shape``: ``'joints'`` (n values; one broadcasts), ``'xyz'`` (3, per Euler axis),
    ``'scalar'``, ``'axes'`` (3 per base axis, or none = off) or ``'optional'`` (none = off, or
    one value).  ``check``: ``'bound'``
    (finite or an outward inf), ``'rate'`` (> 0, inf: unbounded), ``'positive'`` (finite > 0),
    ``'off'`` (>= 0, 0 = off), ``'tolerance'`` (>= 0, 0 = 1 % of the field ``of``), ``'axes'``
    (none, or 3 values > 0), ``'finite'`` (none, or one finite value).  ``angle``: YAML also
    takes ``NAME_deg`` / ``NAME_deg_s`` in degrees.  ``default``: the YAML default (degrees
    when ``angle``); None: the model's value.
    """

    name: str
    shape: str
    check: str
    units: str
    angle: bool = False
    default: float | None = 0.0
    of: str = ''

    def __post_init__(self) -> None:
        if self.shape not in _SHAPES or self.check not in _CHECKS:
            raise ValueError(f'LimitField {self.name}: shape in {_SHAPES}, check in {_CHECKS}')

    @property
    def unset(self) -> Any:
        """The value of a field nobody set: its default in SI (none for ``'axes'``).

        Broadcast on validation; a field without a default (None: the model's) is required.
        """
        if self.shape in ('axes', 'optional'):
            return np.zeros(0)
        if self.default is None:
            raise LimitsError(f'limits.{self.name}: required')
        return math.radians(self.default) if self.angle else float(self.default)

    def validate(self, value: Any, n: int, done: dict[str, Any]) -> Any:
        """The checked value (``done``: the fields validated before, for a tolerance's limit)."""
        if self.check == 'off':
            return _off_or_positive(value, self.name)
        if self.check == 'tolerance':
            return _tolerance(value, done[self.of], self.name)
        if self.check == 'axes':
            return _axis_limits(value, self.name)
        if self.check == 'finite':
            return _optional_value(value, self.name)
        if self.shape == 'scalar':
            return float(_vec(value, 1, self.name, positive=self.check != 'bound',
                              unbounded=self.check != 'positive')[0])
        size = n if self.shape == 'joints' else 3
        return _vec(value, size, self.name, positive=self.check != 'bound',
                    unbounded=self.check != 'positive')

    def from_yaml(self, section: dict, n: int, model: dict[str, Any]) -> Any:
        """This field from a scenario's ``limits`` section (SI key, or ``_deg`` keys)."""
        deg = (self.name + '_deg', self.name + '_deg_s') if self.angle else ()
        if self.shape == 'optional':
            return section.get(self.name, ()) if section.get(self.name) is not None else ()
        if self.name in section:
            v = section[self.name]
        elif any(k in section for k in deg):
            v = np.radians(np.asarray(section.get(deg[0], section.get(deg[1])), dtype=float))
        elif self.default is None:
            return model[self.name]
        else:
            v = math.radians(self.default) if self.angle else self.default
        if self.shape == 'axes':
            return v or ()
        if self.shape == 'optional':
            return () if v is None else v
        if self.shape == 'scalar':
            return float(np.broadcast_to(np.asarray(v, dtype=float), (1,))[0])
        size = n if self.shape == 'joints' else 3
        return np.broadcast_to(np.asarray(v, dtype=float), (size,)).astype(float)


# --- limits -------------------------------------------------------------------------------------


@dataclass
class ConstraintLimits:
    """Per-joint limits (rad, rad/s, N m), base attitude limit per Euler axis (rad), Eq. 21 tols.

    Eq. 18 allows an asymmetric torque range [tau_min, tau_max]; Eq. 17 bounds |alpha_b|, |beta_b|,
    |gamma_b| separately.  Joint limits may be infinite (unbounded: continuous joints, URDF
    placeholders); the nodes require finite rate and torque limits for an analysis.

    Beyond the paper, off (0) by default: ``base_rate_max`` bounds the magnitude of the base
    angular velocity |w_b| (rad/s; spacecraft bound their attitude rate), ``ee_position_error_max``
    (m) and ``ee_orientation_error_max`` (rad) the end-effector deviation from the desired path
    (open-loop tracking drifts).  Their Eq. 21 tolerances default (0) to 1 % of the limit.

    The named fields are those of the shipped families; ``extra`` holds the limit fields of
    families registered beyond them (:func:`register_family`), by field name.
    """

    q_min: np.ndarray
    q_max: np.ndarray
    qdot_max: np.ndarray
    tau_min: np.ndarray
    tau_max: np.ndarray
    base_attitude_max: np.ndarray
    tol_q: np.ndarray
    tol_qdot: np.ndarray
    tol_tau: np.ndarray
    tol_base_attitude: np.ndarray
    base_rate_max: float = 0.0
    ee_position_error_max: float = 0.0
    ee_orientation_error_max: float = 0.0
    tol_base_rate: float = 0.0
    tol_ee_position: float = 0.0
    tol_ee_orientation: float = 0.0
    # Issue #22: the base's wheel (CMG) array, per base axis; empty = off.  Eq. 21 tolerance:
    # 1 % of each axis' limit.
    wheel_momentum_max: Any = ()      # |h_w,i| <= max_i (N m s), h_w in the base frame
    wheel_torque_max: Any = ()        # |dh_w,i/dt| <= max_i (N m), derivative in the base frame
    # Issue #30: minimum signed distance of every active collision pair (m); empty = off.
    clearance_min: Any = ()
    tol_clearance: float = 0.01
    extra: dict[str, Any] = field(default_factory=dict)   # fields of registered extra families

    def get(self, name: str) -> Any:
        """The value of limit field ``name`` (named or ``extra``; an unset extra: its default)."""
        if name in _NAMED_FIELDS:
            return getattr(self, name)
        if name in self.extra:
            return self.extra[name]
        return limit_field(name).unset

    @classmethod
    def from_values(cls, values: dict[str, Any]) -> ConstraintLimits:
        """Limits from field name -> value (the named fields and any registered extra field)."""
        named = {k: v for k, v in values.items() if k in _NAMED_FIELDS}
        extra = {k: v for k, v in values.items() if k not in _NAMED_FIELDS}
        for k in extra:
            limit_field(k)                               # unknown: LimitsError naming it
        return cls(**named, extra=extra)

    @classmethod
    def from_yaml(cls, section: dict, n: int, model: dict[str, Any]) -> ConstraintLimits:
        """Every registered family's fields from a YAML ``limits`` section (unvalidated).

        ``model``: the values of fields without a YAML default (the model's joint limits).
        """
        return cls.from_values({f.name: f.from_yaml(section, n, model)
                                for c in registered_families() for f in c.fields})

    def validated(self, n: int) -> ConstraintLimits:
        """Return a copy with every field checked and broadcast to ``n`` joints."""
        values: dict[str, Any] = {}
        for cls in registered_families():
            for f in cls.fields:
                values[f.name] = f.validate(self.get(f.name), n, values)
        for k in self.extra:
            if k not in values:
                raise LimitsError(f'limits.{k}: not a limit of a registered constraint family')
        out = ConstraintLimits.from_values(values)
        for cls in registered_families():
            cls.check_limits(out)
        return out

    def families(self) -> list[Constraint]:
        """The active constraint families in the paper's checking order (then the extras)."""
        out = (cls.from_limits(self) for cls in registered_families())
        return [f for f in out if f is not None]

    @property
    def needs_ee_error(self) -> bool:
        """The end-effector tracking-error constraint is on (the run computes the error)."""
        return self.ee_position_error_max > 0.0 or self.ee_orientation_error_max > 0.0

    @classmethod
    def paper(cls, n: int = 7) -> ConstraintLimits:
        """Section 5.2: +-180 deg, 1 deg/s, +-500 N m, 5 deg per axis; Eq. 21 tolerances."""
        d = math.radians
        return cls(q_min=np.full(n, -math.pi), q_max=np.full(n, math.pi),
                   qdot_max=np.full(n, d(1.0)), tau_min=np.full(n, -500.0),
                   tau_max=np.full(n, 500.0), base_attitude_max=np.full(3, d(5.0)),
                   tol_q=np.full(n, d(5.0)), tol_qdot=np.full(n, d(0.1)),
                   tol_tau=np.full(n, 5.0), tol_base_attitude=np.full(3, d(0.02)))


_NAMED_FIELDS = frozenset(f.name for f in fields(ConstraintLimits)) - {'extra'}


# --- violations and the binding -----------------------------------------------------------------


def as_kind(code: int) -> int:
    """A kind code as a :class:`ConstraintKind` when it is one (else the registered int)."""
    code = int(code)
    try:
        return ConstraintKind(code)
    except ValueError:
        return code


def kind_name(kind: int) -> str:
    """The family name of ``kind`` ('joint_rate', ...; 'none', 'singularity'; 'kind_N')."""
    cls = family_class(kind)
    if cls is not None:
        return cls.name
    k = as_kind(kind)
    return k.name.lower() if isinstance(k, ConstraintKind) else f'kind_{int(kind)}'


@dataclass
class Violation:
    """The first violated constraint: kind, joint/axis index, time (s), value and limit (SI)."""

    kind: int                      # a ConstraintKind, or a registered family's kind code
    index: int
    time: float
    value: float
    limit: float
    label: str = ''                # the index's name when the family names it per run (clearance)

    def describe(self, joint_names: list[str]) -> str:
        """Human-readable one-liner."""
        name = self.label or index_name(self.kind, self.index, joint_names) or '-'
        return (f'{kind_name(self.kind)} {name} at t = {self.time:.1f} s: value '
                f'{self.value:.6g} vs limit {self.limit:.6g}')


@dataclass(frozen=True)
class Binding:
    """The constraint that limits lambda_max: kind, joint/axis index, time (s), value, limit (SI).

    ``Binding.none()`` when nothing binds up to ``lambda_upper`` (the search was feasible at its
    start): never a made-up constraint.  Also a run's worst constraint
    (:meth:`~ffsm_analysis.motion.tracking.TrackingResult.binding`) and one constraint's peak.
    """

    kind: int                      # a ConstraintKind, or a registered family's kind code
    index: int
    time: float
    value: float
    limit: float
    label: str = ''                # the index's name when the run names it (clearance: the pair)

    @property
    def kind_name(self) -> str:
        """The family name ('joint_torque', ...; 'none', 'singularity')."""
        return kind_name(self.kind)

    @classmethod
    def none(cls) -> Binding:
        """No constraint binds (kind NONE, index -1, nan values)."""
        return cls(ConstraintKind.NONE, -1, math.nan, math.nan, math.nan)

    @classmethod
    def of(cls, items: Any) -> Binding:
        """From a Violation or Binding (anything with the five attributes) or a 5-tuple."""
        label = str(getattr(items, 'label', '') or '')
        if hasattr(items, 'kind'):
            items = (items.kind, items.index, items.time, items.value, items.limit)
        kind, index, t, value, limit = items[:5]
        return cls(as_kind(kind), int(index), float(t), float(value), float(limit), label)

    def name(self, joint_names: list[str]) -> str:
        """The constrained index's name: the run's label, else :func:`index_name`."""
        return self.label or index_name(self.kind, self.index, joint_names)


# --- constraint families ------------------------------------------------------------------------


class Constraint:
    """One constraint family: limit data, Eq. 21 tolerance and the checks over a series.

    A family class declares (class attributes): ``kind`` (its ``BindingConstraint.KIND_*`` code),
    ``name`` (in messages, YAML and margins), ``quantity`` (the name of the
    :class:`Quantity` it reads; ``measured``: that quantity, registered with the family, for a
    derived one), ``after_step``, ``labels`` (index names; None: the joint names) and ``fields``
    (its :class:`LimitField` objects).  :meth:`from_limits` builds it from a
    :class:`ConstraintLimits` (None: off), :meth:`check_limits` adds cross-field checks.
    """

    kind: ClassVar[int]
    name: ClassVar[str]
    quantity: ClassVar[str]
    measured: ClassVar[Quantity | None] = None
    after_step: ClassVar[bool] = False          # sampled at t_{j+1} (q, Phi_b) rather than t_j
    labels: ClassVar[tuple[str, ...] | None] = None   # index names (None: the joint names)
    fields: ClassVar[tuple[LimitField, ...]] = ()
    # Measured on the whole motion after a run (not by the backends' per-sample checks): the
    # clearance of the collision scene (issue #30); its indices are the scene's pairs.
    posthoc: ClassVar[bool] = False

    tol: np.ndarray
    limit: Any          # the limit of a magnitude or posthoc family (range families: lo, hi)

    @classmethod
    def from_limits(cls, limits: ConstraintLimits) -> Constraint | None:
        """This family with the limits' values, or None when it is off."""
        raise NotImplementedError

    @classmethod
    def check_limits(cls, limits: ConstraintLimits) -> None:
        """Checks across this family's validated fields (LimitsError naming the field)."""

    def excess(self, x: np.ndarray) -> np.ndarray:
        """(r, m) value beyond the limit (> 0: violated) of the samples ``x``."""
        raise NotImplementedError

    def margin(self, x: np.ndarray) -> np.ndarray:
        """(m,) ``limit - peak`` over the samples ``x`` (negative: violated; inf: no limit)."""
        raise NotImplementedError

    def violation(self, x_row: np.ndarray, index: int, time: float) -> Violation:
        """The violation of constraint ``index`` by the sample ``x_row``."""
        raise NotImplementedError

    def peak(self, x: np.ndarray, times: np.ndarray, index: int) -> tuple[float, float, float]:
        """``(time, value, limit)`` of constraint ``index``'s worst sample."""
        raise NotImplementedError

    def near_boundary(self, x: np.ndarray) -> np.ndarray:
        """(m,) Eq. 21 (set S_2): within the tolerance of the boundary."""
        return np.abs(self.margin(x)) <= self.tol


@dataclass
class MagnitudeConstraint(Constraint):
    """``|x_i| <= limit_i`` (Eqs. 17 and 19 form).

    The default :meth:`from_limits` reads ``fields[0]`` as the limit (off: 0 or none) and
    ``fields[1]``, if any, as its Eq. 21 tolerance (else 1 % of each finite limit).
    """

    limit: np.ndarray
    tol: np.ndarray

    @classmethod
    def from_limits(cls, limits: ConstraintLimits) -> Constraint | None:
        limit = np.atleast_1d(np.asarray(limits.get(cls.fields[0].name), dtype=float))
        if limit.size == 0 or (cls.fields[0].check == 'off' and not np.any(limit > 0.0)):
            return None
        if len(cls.fields) > 1:
            tol = np.atleast_1d(np.asarray(limits.get(cls.fields[1].name), dtype=float))
        else:
            tol = np.where(np.isfinite(limit), 0.01 * limit, 1.0)
        return cls(limit, tol)

    def excess(self, x: np.ndarray) -> np.ndarray:
        return np.abs(x) - self.limit

    def margin(self, x: np.ndarray) -> np.ndarray:
        return self.limit - np.abs(x).max(0)

    def violation(self, x_row: np.ndarray, index: int, time: float) -> Violation:
        return Violation(self.kind, index, time, float(abs(x_row[index])),
                         float(self.limit[index]))

    def peak(self, x: np.ndarray, times: np.ndarray, index: int) -> tuple[float, float, float]:
        series = np.abs(x[:, index])
        k = int(np.argmax(series))
        return float(times[k]), float(series[k]), float(self.limit[index])


@dataclass
class RangeConstraint(Constraint):
    """``lo_i <= x_i <= hi_i`` (Eqs. 18 and 19 form); ``fields``: lower, upper, tolerance."""

    lo: np.ndarray
    hi: np.ndarray
    tol: np.ndarray

    @classmethod
    def from_limits(cls, limits: ConstraintLimits) -> Constraint | None:
        return cls(*(limits.get(f.name) for f in cls.fields[:3]))

    @classmethod
    def check_limits(cls, limits: ConstraintLimits) -> None:
        lo_f, hi_f = cls.fields[0].name, cls.fields[1].name
        lo, hi = limits.get(lo_f), limits.get(hi_f)
        if np.any(np.isposinf(lo)) or np.any(np.isneginf(hi)):
            raise LimitsError('limits: an infinite limit must point outwards (-inf lower, '
                              '+inf upper)')
        if np.any(lo >= hi):
            raise LimitsError(f'limits.{lo_f}: must be < limits.{hi_f} for every joint')

    def excess(self, x: np.ndarray) -> np.ndarray:
        return np.maximum(x - self.hi, self.lo - x)

    def margin(self, x: np.ndarray) -> np.ndarray:
        return np.minimum(x.min(0) - self.lo, self.hi - x.max(0))

    def violation(self, x_row: np.ndarray, index: int, time: float) -> Violation:
        val = float(x_row[index])
        return Violation(self.kind, index, time, val,
                         float(self.hi[index] if val > self.hi[index] else self.lo[index]))

    def peak(self, x: np.ndarray, times: np.ndarray, index: int) -> tuple[float, float, float]:
        lo, hi = x[:, index] - self.lo[index], self.hi[index] - x[:, index]
        k = int(np.argmin(np.minimum(lo, hi)))
        limit = self.hi[index] if hi[k] <= lo[k] else self.lo[index]
        return float(times[k]), float(x[k, index]), float(limit)


class JointRate(MagnitudeConstraint):
    """Eq. 19: |qdot_i| <= qdot_max_i (rad/s)."""

    kind = ConstraintKind.JOINT_RATE
    name = 'joint_rate'
    quantity = 'qdot'
    fields = (LimitField('qdot_max', 'joints', 'rate', 'rad/s', angle=True, default=None),
              LimitField('tol_qdot', 'joints', 'positive', 'rad/s', angle=True, default=0.1))


class JointAngle(RangeConstraint):
    """Eq. 19: q_min_i <= q_i <= q_max_i (rad), checked on q_{j+1}."""

    kind = ConstraintKind.JOINT_ANGLE
    name = 'joint_angle'
    quantity = 'q'
    after_step = True
    fields = (LimitField('q_min', 'joints', 'bound', 'rad', angle=True, default=None),
              LimitField('q_max', 'joints', 'bound', 'rad', angle=True, default=None),
              LimitField('tol_q', 'joints', 'positive', 'rad', angle=True, default=5.0))


class BaseAttitude(MagnitudeConstraint):
    """Eq. 17: |alpha_b|, |beta_b|, |gamma_b| <= limit per axis (rad), on Phi_b(t_{j+1})."""

    kind = ConstraintKind.BASE_ATTITUDE
    name = 'base_attitude'
    quantity = 'euler'
    after_step = True
    labels = AXIS_NAMES
    fields = (LimitField('base_attitude_max', 'xyz', 'positive', 'rad', angle=True, default=5.0),
              LimitField('tol_base_attitude', 'xyz', 'positive', 'rad', angle=True,
                         default=0.02))


class JointTorque(RangeConstraint):
    """Eq. 18: tau_min_i <= tau_i <= tau_max_i (N m)."""

    kind = ConstraintKind.JOINT_TORQUE
    name = 'joint_torque'
    quantity = 'tau'
    fields = (LimitField('tau_min', 'joints', 'bound', 'N m', default=None),
              LimitField('tau_max', 'joints', 'bound', 'N m', default=None),
              LimitField('tol_tau', 'joints', 'positive', 'N m', default=5.0))


class BaseRate(MagnitudeConstraint):
    """|w_b| <= base_rate_max (rad/s): magnitude of the base angular velocity (Eq. 12)."""

    kind = ConstraintKind.BASE_RATE
    name = 'base_rate'
    quantity = 'base_rate'
    labels = ('|w_b|',)
    fields = (LimitField('base_rate_max', 'scalar', 'off', 'rad/s', angle=True),
              LimitField('tol_base_rate', 'scalar', 'tolerance', 'rad/s', angle=True,
                         of='base_rate_max'))


class EeTrackingError(MagnitudeConstraint):
    """End-effector deviation from the desired path: |e_p| <= max (m), |e_r| <= max (rad)."""

    kind = ConstraintKind.EE_TRACKING_ERROR
    name = 'ee_tracking_error'
    quantity = 'ee_error'
    labels = EE_ERROR_NAMES
    fields = (LimitField('ee_position_error_max', 'scalar', 'off', 'm'),
              LimitField('ee_orientation_error_max', 'scalar', 'off', 'rad', angle=True),
              LimitField('tol_ee_position', 'scalar', 'tolerance', 'm',
                         of='ee_position_error_max'),
              LimitField('tol_ee_orientation', 'scalar', 'tolerance', 'rad', angle=True,
                         of='ee_orientation_error_max'))

    @classmethod
    def from_limits(cls, limits: ConstraintLimits) -> Constraint | None:
        lims = np.array([limits.ee_position_error_max, limits.ee_orientation_error_max])
        if not np.any(lims > 0.0):
            return None
        on = lims > 0.0
        tol = np.where(on, [limits.tol_ee_position, limits.tol_ee_orientation], 1.0)
        return cls(np.where(on, lims, math.inf), tol)          # an off half has no limit


class WheelMomentum(MagnitudeConstraint):
    """|h_w,i| <= h_max,i (N m s): momentum stored in the wheels, base-frame axes (issue #22)."""

    kind = ConstraintKind.WHEEL_MOMENTUM
    name = 'wheel_momentum'
    quantity = 'wheel_momentum'
    labels = WHEEL_AXIS_NAMES
    fields = (LimitField('wheel_momentum_max', 'axes', 'axes', 'N m s'),)


class WheelTorque(MagnitudeConstraint):
    """|dh_w,i/dt| <= tau_w_max,i (N m): the wheels' torque, base-frame axes (issue #22)."""

    kind = ConstraintKind.WHEEL_TORQUE
    name = 'wheel_torque'
    quantity = 'wheel_torque'
    labels = WHEEL_AXIS_NAMES
    fields = (LimitField('wheel_torque_max', 'axes', 'axes', 'N m'),)


@dataclass
class Clearance(Constraint):
    """Signed distance of every active collision pair >= clearance_min (m), on q_j (issue #30).

    The pairs of the system's :class:`~ffsm_analysis.model.geometry.CollisionScene` (arm-self,
    arm-spacecraft, payload-arm, payload-spacecraft, obstacles); index = pair.  The base moves
    with lambda, so the distances are measured on each run's free-floating motion (base pose
    included), after the motion (``posthoc``): the compiled kernel computes the motion, the
    collision scene the distances (one ``computeDistances`` per sample).  Off unless
    ``clearance_min`` is set; Eq. 21 tolerance ``tol_clearance`` (m).
    """

    kind = ConstraintKind.CLEARANCE
    name = 'clearance'
    quantity = 'clearance'
    posthoc = True
    fields = (LimitField('clearance_min', 'optional', 'finite', 'm'),
              LimitField('tol_clearance', 'scalar', 'positive', 'm', default=0.01))

    limit: float
    tol: np.ndarray

    @classmethod
    def from_limits(cls, limits: ConstraintLimits) -> Constraint | None:
        value = np.atleast_1d(np.asarray(limits.get('clearance_min'), dtype=float)).ravel()
        if value.size == 0:
            return None
        tol = np.atleast_1d(np.asarray(limits.get('tol_clearance'), dtype=float)).ravel()[:1]
        return cls(float(value[0]), tol)

    def excess(self, x: np.ndarray) -> np.ndarray:
        return self.limit - x

    def margin(self, x: np.ndarray) -> np.ndarray:
        if x.shape[1] == 0:
            return np.full(0, math.inf)
        return x.min(0) - self.limit

    def violation(self, x_row: np.ndarray, index: int, time: float) -> Violation:
        return Violation(self.kind, index, time, float(x_row[index]), self.limit)

    def peak(self, x: np.ndarray, times: np.ndarray, index: int) -> tuple[float, float, float]:
        k = int(np.argmin(x[:, index]))
        return float(times[k]), float(x[k, index]), self.limit


# --- the family registry ------------------------------------------------------------------------

# The shipped families, in checking order; each has a ``KIND_*`` constant in BindingConstraint.msg
# and named fields in ConstraintLimits (.py and .msg) and ConstraintMargins.msg.
FAMILY_CLASSES: tuple[type[Constraint], ...] = (JointRate, JointAngle, BaseAttitude, JointTorque,
                                                BaseRate, EeTrackingError, WheelMomentum,
                                                WheelTorque, Clearance)
_REGISTRY: dict[str, type[Constraint]] = {c.name: c for c in FAMILY_CLASSES}
_RESERVED_KINDS = {int(ConstraintKind.NONE), int(ConstraintKind.SINGULARITY)}


def registered_families() -> tuple[type[Constraint], ...]:
    """Every registered family class in checking order (the shipped ones first)."""
    return tuple(_REGISTRY.values())


def register_family(cls: type[Constraint]) -> type[Constraint]:
    """Add family ``cls`` (checked after those registered before it); usable as a decorator.

    Its name, kind code (0..255, the msg's uint8; not NONE or SINGULARITY) and limit field
    names must be new; its quantity must be registered or given as ``cls.measured``.
    """
    if cls.name in _REGISTRY or not cls.name.isidentifier():
        raise ValueError(f'constraint family {cls.name!r}: taken or not an identifier')
    if not 0 <= int(cls.kind) <= 255 or int(cls.kind) in _RESERVED_KINDS or any(
            int(c.kind) == int(cls.kind) for c in _REGISTRY.values()):
        raise ValueError(f'constraint family {cls.name!r}: kind {int(cls.kind)} taken or '
                         'outside 0..255')
    taken = {f.name for c in _REGISTRY.values() for f in c.fields}
    new = [f.name for f in cls.fields]
    if not new or len(set(new)) != len(new) or taken & set(new):
        raise ValueError(f'constraint family {cls.name!r}: limit fields {new} missing or taken')
    if cls.measured is not None:
        if cls.measured.name != cls.quantity:
            raise ValueError(f'constraint family {cls.name!r}: measured is not {cls.quantity}')
        register_quantity(cls.measured)
    if cls.quantity not in QUANTITY_REGISTRY:
        raise ValueError(f'constraint family {cls.name!r}: unknown quantity {cls.quantity!r}')
    _REGISTRY[cls.name] = cls
    return cls


def unregister_family(name: str) -> None:
    """Remove a family registered by :func:`register_family` (the shipped ones stay)."""
    cls = _REGISTRY.get(name)
    if cls is None or cls in FAMILY_CLASSES:
        raise ValueError(f'constraint family {name!r}: not a registered extra family')
    del _REGISTRY[name]
    if cls.measured is not None and not any(c.quantity == cls.quantity
                                            for c in _REGISTRY.values()):
        QUANTITY_REGISTRY.pop(cls.quantity, None)


def family_class(kind: int) -> type[Constraint] | None:
    """The registered family class of kind code ``kind`` (None: NONE, SINGULARITY, unknown)."""
    return next((c for c in _REGISTRY.values() if int(c.kind) == int(kind)), None)


def limit_field(name: str) -> LimitField:
    """The registered limit field called ``name`` (LimitsError naming it when none is)."""
    for c in _REGISTRY.values():
        for f in c.fields:
            if f.name == name:
                return f
    raise LimitsError(f'limits.{name}: not a limit of a registered constraint family')


def index_name(kind: int, index: int, joint_names: list[str]) -> str:
    """Name of constraint ``index`` of family ``kind``: a joint, an Euler axis, ...; '' if none.

    A posthoc family's indices (clearance: collision pairs) are named by the run that measured
    them (``Violation.label``, ``Binding.label``), not here.
    """
    cls = family_class(kind)
    if cls is None or index < 0 or cls.posthoc:
        return ''
    labels: Any = cls.labels if cls.labels is not None else joint_names
    return str(labels[index]) if index < len(labels) else ''


def family_of(families: list[Constraint], kind: int) -> Constraint | None:
    """The family of ``kind`` among ``families`` (None when it is not active)."""
    return next((f for f in families if int(f.kind) == int(kind)), None)
