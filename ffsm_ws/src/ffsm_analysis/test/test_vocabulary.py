"""One vocabulary across Python, messages and the C++ kernel (issue #23, item 2).

The constraint kinds and quantity codes live in three places (``constraints.ConstraintKind``,
``BindingConstraint.KIND_*``, the kernel's ``enum Quantity``); nothing else ties them together,
so these tests read each and compare.
"""

from pathlib import Path
import re

import pytest

from ffsm_analysis.motion import kernel
from ffsm_analysis.motion.constraints import (
    FAMILY_CLASSES,
    QUANTITY_REGISTRY,
    ConstraintKind,
    registered_families,
)
from ffsm_msgs.msg import BindingConstraint, ConstraintLimits, ConstraintMargins

KERNEL_SOURCE = Path(__file__).resolve().parents[2] / 'ffsm_kernel' / 'src' / 'kernel.cpp'


def _msg_kinds() -> dict[str, int]:
    return {name[len('KIND_'):]: getattr(BindingConstraint, name)
            for name in dir(BindingConstraint) if name.startswith('KIND_')}


def test_constraint_kinds_equal_the_message_constants():
    assert {k.name: int(k) for k in ConstraintKind} == _msg_kinds()


def test_every_family_class_has_its_own_kind_and_name():
    kinds = [c.kind for c in FAMILY_CLASSES]
    names = [c.name for c in FAMILY_CLASSES]
    assert len(set(kinds)) == len(kinds) and len(set(names)) == len(names)
    for c in FAMILY_CLASSES:          # the msg's kind_name and the YAML/margins name agree
        assert c.name == c.kind.name.lower(), c


def test_every_shipped_family_has_its_msg_constant_and_named_msg_fields_map_to_families():
    """A shipped family needs its ``KIND_*`` constant in BindingConstraint.msg (same code, the
    name upper-cased); its limits need no msg field (``ConstraintLimits.family_limits`` carries
    any registered field by name).  The named fields that exist (the README's ``ros2 service
    call`` commands use them) must each be a registered family's limit field or margin."""
    msg_kinds = _msg_kinds()
    for c in FAMILY_CLASSES:
        assert msg_kinds[c.name.upper()] == int(c.kind), c
    assert registered_families()[:len(FAMILY_CLASSES)] == FAMILY_CLASSES
    limit_fields = set(ConstraintLimits.get_fields_and_field_types()) - {'family_limits'}
    assert limit_fields <= {f.name for c in FAMILY_CLASSES for f in c.fields}
    margin_fields = set(ConstraintMargins.get_fields_and_field_types()) - {
        'families', 'per_joint_torque_peak', 'per_joint_rate_peak'}
    ee = {'ee_position_error', 'ee_orientation_error'}      # the two halves of one family
    assert margin_fields - ee <= {c.name for c in FAMILY_CLASSES}


@pytest.mark.skipif(not KERNEL_SOURCE.is_file(), reason=f'no kernel source at {KERNEL_SOURCE}')
def test_kernel_quantity_codes_equal_the_cpp_enum():
    """``kernel.QUANTITIES`` (Python name -> code) against ``enum Quantity`` in kernel.cpp."""
    text = KERNEL_SOURCE.read_text()
    body = re.search(r'enum Quantity\s*:\s*int\s*\{([^}]*)\}', text).group(1)
    cpp = {m.group(1).lower(): int(m.group(2))
           for m in re.finditer(r'([A-Z_]+)\s*=\s*(\d+)', body)}
    assert kernel.QUANTITIES == cpp
    # Every quantity the kernel checks is a registered one a family reads.
    assert set(kernel.QUANTITIES) <= {c.quantity for c in FAMILY_CLASSES}
    assert all(QUANTITY_REGISTRY[q].kernel_code == code for q, code in cpp.items())
