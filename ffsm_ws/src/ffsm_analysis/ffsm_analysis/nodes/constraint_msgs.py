"""Constraint limits, margins and the binding as ``ffsm_msgs`` messages (no rclpy here).

Derived from the constraint-family registry (``constraints.registered_families``): the named
fields of the shipped families, and the generic entries that carry any registered family:
``ConstraintLimits.family_limits`` (``FamilyLimit``: a limit field by name) and
``ConstraintMargins.families`` (``FamilyMargin``: one per active family).  Request fields left
empty or zero take the scenario's default; every error names the field (``LimitsError``, a
``ValueError``: INVALID_REQUEST).
"""

from __future__ import annotations

import math
import sys
from typing import Any

import numpy as np

from ffsm_analysis.motion.constraints import (
    Binding,
    ConstraintLimits,
    LimitField,
    LimitsError,
    registered_families,
)
from ffsm_msgs.msg import (
    BindingConstraint,
    ConstraintMargins,
    FamilyLimit,
    FamilyMargin,
)
from ffsm_msgs.msg import ConstraintLimits as LimitsMsg

# ConstraintMargins of a family with no finite limit (e.g. only continuous joints): finite, as
# no NaN/inf leaves a node, and as far from "at the boundary" (0) as a float64 can be.
UNBOUNDED_MARGIN = sys.float_info.max
MAX_FIELD_NAME = 64              # characters of a FamilyLimit.name quoted back in an error

_LIMIT_MSG_FIELDS = frozenset(LimitsMsg.get_fields_and_field_types())
_MARGIN_MSG_FIELDS = frozenset(ConstraintMargins.get_fields_and_field_types())


def _limit_fields() -> dict[str, LimitField]:
    return {f.name: f for c in registered_families() for f in c.fields}


def _finite(values: Any, field: str, n: int) -> np.ndarray:
    if len(values) != n:                    # before converting: an 80 MB list is cheap
        raise LimitsError(f'{field}: expected {n} values, got {len(values)}')
    arr = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise LimitsError(f'{field}: values must be finite (got NaN or inf)')
    return arr


def _named(spec: Any, f: LimitField, n: int, default: Any) -> tuple[Any, bool]:
    """A named msg field's value and whether it was given (empty / zero: the default)."""
    vals = getattr(spec, f.name)
    where = f'limits.{f.name}'
    if f.shape == 'scalar':
        return (float(vals), True) if float(vals) else (default, False)
    if f.shape == 'xyz':
        arr = _finite(vals, where, 3)
        return (arr, True) if np.any(arr) else (default, False)
    if not len(vals):
        return default, False
    return (_finite(vals, where, n) if f.shape == 'joints' else np.asarray(vals, float)), True


def _generic(entries: Any, n: int) -> dict[str, Any]:
    """``ConstraintLimits.family_limits``: field name -> value, sizes and names checked."""
    known = _limit_fields()
    if len(entries) > len(known):
        raise LimitsError(f'limits.family_limits: at most {len(known)} entries (one per limit '
                          f'field), got {len(entries)}')
    out: dict[str, Any] = {}
    for i, e in enumerate(entries):
        where, name = f'limits.family_limits[{i}]', str(e.name)
        f = known.get(name)
        if f is None:
            raise LimitsError(f'{where}.name: unknown limit field {name[:MAX_FIELD_NAME]!r}; '
                              f'one of {sorted(known)}')
        if name in out:
            raise LimitsError(f'{where}.name: {name!r} given twice')
        size = {'joints': n, 'xyz': 3, 'scalar': 1,
                'optional': min(len(e.values), 1)}.get(f.shape, 3 if len(e.values) else 0)
        arr = _finite(e.values, f'{where}.values', size)
        out[name] = float(arr[0]) if f.shape == 'scalar' else arr
    return out


def limits_from_msgs(seq: Any, scenario: Any) -> ConstraintLimits:
    """Constraint limits of a request (empty / zero fields => the scenario's, per field).

    ``seq``: the request's optional ``limits[]`` (at most one element).  A registered family's
    field comes from its named msg field, or from ``family_limits`` (not both).
    """
    defaults, n = scenario.limits, scenario.system.n
    if len(seq) > 1:
        raise LimitsError(f'limits: at most one element (empty = default), got {len(seq)}')
    if not len(seq):
        return defaults
    spec = seq[0]
    generic = _generic(spec.family_limits, n)
    values = {}
    for name, f in _limit_fields().items():
        value = defaults.get(name)
        if name in _LIMIT_MSG_FIELDS:
            value, given = _named(spec, f, n, value)
            if given and name in generic:
                raise LimitsError(f'limits.family_limits: {name!r} is also set by limits.{name}')
        values[name] = generic.get(name, value)
    return ConstraintLimits.from_values(values).validated(n)


def limits_to_msg(limits: ConstraintLimits) -> LimitsMsg:
    """Limits as a message: named fields where the msg has them, ``family_limits`` otherwise.

    Infinite values (unbounded joints) cannot travel (a request refuses them): pass finite ones.
    """
    out = LimitsMsg()
    for name, f in _limit_fields().items():
        value = limits.get(name)
        vals = np.atleast_1d(np.asarray(value, dtype=float)).tolist()
        if name not in _LIMIT_MSG_FIELDS:
            out.family_limits.append(FamilyLimit(name=name, values=vals))
        else:
            setattr(out, name, float(value) if f.shape == 'scalar' else vals)
    return out


def binding_to_msg(binding: Any, joint_names: list[str]) -> BindingConstraint:
    """A Binding (or Violation, or 5-tuple) -> BindingConstraint (KIND_NONE: index -1, zeros)."""
    b = Binding.of(binding)
    return BindingConstraint(kind=int(b.kind), kind_name=b.kind_name, index=b.index,
                             name=b.name(joint_names), time=_f(b.time),
                             value=_f(b.value), limit=_f(b.limit))


def _f(x: float) -> float:
    """A finite float for a message (no NaN/inf ever leaves the node: non-finite -> 0)."""
    return float(x) if math.isfinite(x) else 0.0


def margin_value(x: float) -> float:
    """A margin for a message: no finite limit (inf) -> :data:`UNBOUNDED_MARGIN`."""
    if math.isinf(x):
        return math.copysign(UNBOUNDED_MARGIN, x)
    return _f(x)


def margins_to_msg(res: Any) -> ConstraintMargins:
    """Smallest margins per constraint family (named fields and ``families``), per-joint peaks.

    A family margin is the minimum over its constraints with a finite limit; a family without
    any (every joint continuous) or switched off (base rate, end-effector error) reports
    :data:`UNBOUNDED_MARGIN`, never 0 ("at the boundary").
    """
    smallest, per = res.family_margins(), res.margins()
    out = ConstraintMargins(per_joint_torque_peak=[_f(x) for x in np.abs(res.tau).max(0)],
                            per_joint_rate_peak=[_f(x) for x in np.abs(res.qdot).max(0)])
    for cls in registered_families():
        if cls.name in _MARGIN_MSG_FIELDS:
            setattr(out, cls.name, margin_value(smallest.get(cls.name, math.inf)))
    ee = per.get('ee_tracking_error', np.full(2, np.inf))     # one family, two named fields
    out.ee_position_error = margin_value(float(ee[0]))
    out.ee_orientation_error = margin_value(float(ee[1]))
    out.families = [FamilyMargin(name=f.name, kind=int(f.kind),
                                 margin=margin_value(smallest[f.name]),
                                 margins=[margin_value(float(x)) for x in per[f.name]])
                    for f in res.families()]
    return out
