"""A subscription that says who sent each message: the publisher GID of its reception.

rclpy (Jazzy) hands a subscription callback the message info without the publisher's GID
(``source_timestamp``, ``received_timestamp`` and the two sequence numbers only), and the graph
at callback time says who publishes *now*, not who sent a message taken later: a peer that
publishes and leaves while the node is busy was taken for the only publisher left (issue #31,
R1).  rcl does report the GID with each message (``rmw_message_info_t.publisher_gid``), so
:class:`OriginSubscription` takes the serialized message through ``rcl_take_serialized_message``
(ctypes on the rcl library rclpy itself loaded) inside a :class:`rclpy.waitable.Waitable`: the
executor wakes it like any subscription, in its callback group, and the callback gets
``(message, Origin)``.  Compare ``Origin.gid`` with ``TopicEndpointInfo.endpoint_gid`` of
``get_publishers_info_by_topic``.
"""

from __future__ import annotations

from collections.abc import Callable
import ctypes
from dataclasses import dataclass
import hashlib
from typing import Any

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.serialization import deserialize_message
from rclpy.type_support import check_is_valid_msg_type
from rclpy.waitable import NumberOfEntities, Waitable

GID_SIZE = 16              # RMW_GID_STORAGE_SIZE (rmw/types.h, Jazzy)
RCL_RET_OK = 0
RCL_RET_SUBSCRIPTION_TAKE_FAILED = 401


class _Gid(ctypes.Structure):
    _fields_ = [('implementation_identifier', ctypes.c_char_p),
                ('data', ctypes.c_uint8 * GID_SIZE)]


class _MessageInfo(ctypes.Structure):          # rmw_message_info_t
    _fields_ = [('source_timestamp', ctypes.c_int64), ('received_timestamp', ctypes.c_int64),
                ('publication_sequence_number', ctypes.c_uint64),
                ('reception_sequence_number', ctypes.c_uint64), ('publisher_gid', _Gid),
                ('from_intra_process', ctypes.c_bool)]


class _Allocator(ctypes.Structure):            # rcutils_allocator_t
    _fields_ = [('allocate', ctypes.c_void_p), ('deallocate', ctypes.c_void_p),
                ('reallocate', ctypes.c_void_p), ('zero_allocate', ctypes.c_void_p),
                ('state', ctypes.c_void_p)]


class _Bytes(ctypes.Structure):                # rcutils_uint8_array_t (rmw_serialized_message_t)
    _fields_ = [('buffer', ctypes.POINTER(ctypes.c_uint8)), ('buffer_length', ctypes.c_size_t),
                ('buffer_capacity', ctypes.c_size_t), ('allocator', _Allocator)]


@dataclass(frozen=True)
class Origin:
    """Where a message came from, as its reception recorded it."""

    gid: bytes                       # the publisher's GID (16 bytes)
    source_timestamp: int            # ns, the publisher's clock
    sequence: int                    # the publisher's sequence number of this message
    digest: str                      # sha256 of the serialized message (replays are identical)

    @property
    def gid_text(self) -> str:
        """The GID as ``ros2 topic info -v`` prints it."""
        return '.'.join(f'{b:02x}' for b in self.gid)


def _library(name: str) -> ctypes.CDLL:
    """The already loaded ``lib<name>.so`` (rclpy's), else whatever the loader finds."""
    try:
        with open('/proc/self/maps', encoding='ascii', errors='replace') as maps:
            for line in maps:
                path = line.rstrip().split(' ')[-1]
                if path.endswith(f'/lib{name}.so'):
                    return ctypes.CDLL(path)
    except OSError:
        pass
    return ctypes.CDLL(f'lib{name}.so')


class _Rcl:
    """The three C functions, bound once."""

    def __init__(self) -> None:
        rcl, rcutils = _library('rcl'), _library('rcutils')
        self.take = rcl.rcl_take_serialized_message
        self.take.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Bytes),
                              ctypes.POINTER(_MessageInfo), ctypes.c_void_p]
        self.take.restype = ctypes.c_int
        self.allocator = rcutils.rcutils_get_default_allocator
        self.allocator.restype = _Allocator
        self.init = rcutils.rcutils_uint8_array_init
        self.init.argtypes = [ctypes.POINTER(_Bytes), ctypes.c_size_t,
                              ctypes.POINTER(_Allocator)]
        self.fini = rcutils.rcutils_uint8_array_fini
        self.fini.argtypes = [ctypes.POINTER(_Bytes)]
        self.reset_error = rcutils.rcutils_reset_error


_RCL: _Rcl | None = None


def rcl() -> _Rcl:
    """The rcl binding (raises OSError/AttributeError where the library cannot be bound)."""
    global _RCL
    if _RCL is None:
        _RCL = _Rcl()
    return _RCL


def take_with_origin(pointer: int, msg_type: Any) -> tuple[Any, Origin] | None:
    """Take one message from the rcl subscription at ``pointer``; None when there is none."""
    lib = rcl()
    buf, info = _Bytes(), _MessageInfo()
    alloc = lib.allocator()
    if lib.init(ctypes.byref(buf), 4096, ctypes.byref(alloc)) != RCL_RET_OK:
        raise MemoryError('rcutils_uint8_array_init failed')
    try:
        ret = lib.take(pointer, ctypes.byref(buf), ctypes.byref(info), None)
        if ret == RCL_RET_SUBSCRIPTION_TAKE_FAILED:
            lib.reset_error()
            return None
        if ret != RCL_RET_OK:
            lib.reset_error()
            raise RuntimeError(f'rcl_take_serialized_message failed ({ret})')
        raw = ctypes.string_at(buf.buffer, buf.buffer_length)
    finally:
        lib.fini(ctypes.byref(buf))
    origin = Origin(gid=bytes(info.publisher_gid.data), source_timestamp=info.source_timestamp,
                    sequence=info.publication_sequence_number,
                    digest=hashlib.sha256(raw).hexdigest())
    return deserialize_message(raw, msg_type), origin


class OriginSubscription(Waitable):
    """A subscription whose callback gets ``(message, Origin)`` (see the module docstring)."""

    def __init__(self, node: Any, msg_type: Any, topic: str, qos: Any,
                 callback: Callable[[Any, Origin], None], callback_group: Any = None) -> None:
        rcl()                                  # fail here (the caller falls back), not later
        check_is_valid_msg_type(msg_type)      # imports its type support
        super().__init__(callback_group or node.default_callback_group)
        self.msg_type, self.callback, self.node = msg_type, callback, node
        with node.handle:
            self.handle = _rclpy.Subscription(node.handle, msg_type, topic,
                                              qos.get_c_qos_profile())
        self._index: int | None = None
        node.add_waitable(self)

    def __enter__(self) -> None:
        self.handle.__enter__()

    def __exit__(self, t: Any, v: Any, tb: Any) -> None:
        self.handle.__exit__(t, v, tb)

    @property
    def topic_name(self) -> str:
        """The fully qualified topic."""
        with self.handle:
            return self.handle.get_topic_name()

    def is_ready(self, wait_set: Any) -> bool:
        """True when the wait set says a message is there."""
        return self._index is not None and bool(wait_set.is_ready('subscription', self._index))

    def take_data(self) -> tuple[Any, Origin] | None:
        """One message and its origin (None: taken by nobody else, but nothing there)."""
        with self.handle:
            return take_with_origin(self.handle.pointer, self.msg_type)

    async def execute(self, taken_data: tuple[Any, Origin] | None) -> None:
        """Run the callback with the message and its origin."""
        if taken_data is not None:
            self.callback(*taken_data)

    def get_num_entities(self) -> NumberOfEntities:
        """One subscription."""
        return NumberOfEntities(num_subs=1)

    def add_to_wait_set(self, wait_set: Any) -> None:
        """Add the rcl subscription."""
        self._index = wait_set.add_subscription(self.handle)

    def destroy(self) -> None:
        """Leave the node's wait set and free the rcl subscription."""
        try:
            self.node.remove_waitable(self)
        except ValueError:
            pass
        self.handle.destroy_when_not_in_use()
