"""
servoloop C++ core (CAN, drivers, control, daemon config)
"""
from __future__ import annotations
import collections.abc
import numpy
import numpy.typing
import os
import pathlib
import typing
from . import lti
from . import trajectory
from . import dynamics
__all__: list[str] = ['AntiWindup', 'ArgumentError', 'Bus', 'BusConfig', 'CanError', 'Config', 'ConfigError', 'ControllerConfig', 'DerivativeMode', 'DriveSettings', 'Error', 'FaultConfig', 'Filter', 'Frame', 'GroupConfig', 'JointConfig', 'LoopConfig', 'ObserverConfig', 'Pid', 'PidCompat', 'PidJointOptions', 'PidParams', 'ProtocolError', 'RealtimeError', 'SendStatus', 'SimConfig', 'SocketCanBus', 'SocketConfig', 'StateFeedbackConfig', 'TelemetryConfig', 'TimeoutError', 'VirtualBus', 'VirtualBusHub', 'config_reference_markdown', 'config_schema', 'default_socket_path', 'dynamics', 'load_config', 'lti', 'mit_decode_command', 'mit_decode_reply', 'mit_encode_command', 'mit_encode_reply', 'mit_enter_frame', 'mit_exit_frame', 'mit_known_models', 'mit_model_limits', 'mit_zero_frame', 'parse_anti_windup', 'parse_config', 'parse_derivative_mode', 'parse_pid_compat', 'protocol_models', 'protocol_names', 'trajectory']
class Error(RuntimeError):
    """
    Root of every exception servoloop raises (C++ servoloop::Error)
    """
class ConfigError(Error):
    """
    Invalid configuration or parameters; the message names the key and what is accepted
    """
class CanError(Error):
    """
    A CAN socket or bus operation failed
    """
class ProtocolError(Error):
    """
    A drive protocol was violated
    """
class TimeoutError(Error):
    """
    A bounded wait ran out (servoloop's, not the builtin TimeoutError)
    """
class RealtimeError(Error):
    """
    Real-time setup (clock, thread) failed
    """
class ArgumentError(Error, ValueError):
    """
    A Python argument was rejected (wrong size, out of range); also a ValueError
    """
class Frame:
    """
    A CAN frame: classic (<= 8 bytes) or CAN FD (<= 64 bytes).
    """
    __hash__: typing.ClassVar[None] = None
    def __eq__(self, other: Frame) -> bool:
        """
        equal in everything that travels on the wire (not timestamps)
        """
    def __init__(self, id: typing.SupportsInt | typing.SupportsIndex = 0, data: typing.Any = b'', *, extended: bool = False, rtr: bool = False, fd: bool = False, brs: bool = False, esi: bool = False, len: typing.SupportsInt | typing.SupportsIndex | None = None, timestamp_ns: typing.SupportsInt | typing.SupportsIndex = 0) -> None:
        """
        Frame(id, data=b'', *, extended, rtr, fd, brs, esi, len=len(data), timestamp_ns).
        len defaults to len(data); for an RTR frame give the requested length as len.
        Not checked here: is_valid() says whether a bus would carry it.
        """
    def __ne__(self, other: Frame) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def is_valid(self) -> bool:
        """
        True when id, len and flags form a frame a bus can carry
        """
    @property
    def brs(self) -> bool:
        """
        CAN FD bit-rate switch
        """
    @brs.setter
    def brs(self, arg0: bool) -> None:
        ...
    @property
    def data(self) -> bytes:
        """
        payload bytes (len of them; empty for RTR); setting it sets len
        """
    @data.setter
    def data(self, arg1: typing.Any) -> None:
        ...
    @property
    def esi(self) -> bool:
        """
        CAN FD error state indicator
        """
    @esi.setter
    def esi(self, arg0: bool) -> None:
        ...
    @property
    def extended(self) -> bool:
        """
        29-bit identifier
        """
    @extended.setter
    def extended(self, arg0: bool) -> None:
        ...
    @property
    def fd(self) -> bool:
        """
        CAN FD frame
        """
    @fd.setter
    def fd(self, arg0: bool) -> None:
        ...
    @property
    def id(self) -> int:
        """
        11-bit or 29-bit identifier (no flag bits)
        """
    @id.setter
    def id(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def len(self) -> int:
        """
        data length [bytes]; for RTR the requested length
        """
    @len.setter
    def len(self, arg1: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def rtr(self) -> bool:
        """
        remote transmission request (classic only)
        """
    @rtr.setter
    def rtr(self, arg0: bool) -> None:
        ...
    @property
    def timestamp_ns(self) -> int:
        """
        receive time [ns since the epoch, CLOCK_REALTIME]; 0 if unknown
        """
    @timestamp_ns.setter
    def timestamp_ns(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
class Filter:
    """
    Acceptance filter: passes frames of the same id format whose
    (id & mask) == (filter.id & mask). Data and RTR frames both pass.
    """
    def __init__(self, id: typing.SupportsInt | typing.SupportsIndex, mask: typing.SupportsInt | typing.SupportsIndex = 536870911, extended: bool = False) -> None:
        """
        Filter(id, mask=0x1FFFFFFF (exact match), extended=False)
        """
    def __repr__(self) -> str:
        ...
    def matches(self, frame: Frame) -> bool:
        """
        True when frame passes this filter
        """
    @property
    def extended(self) -> bool:
        """
        match 29-bit frames (else 11-bit)
        """
    @extended.setter
    def extended(self, arg0: bool) -> None:
        ...
    @property
    def id(self) -> int:
        """
        identifier to match
        """
    @id.setter
    def id(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def mask(self) -> int:
        """
        bits of the identifier that must match
        """
    @mask.setter
    def mask(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
class SendStatus:
    """
    Outcome of a non-blocking send
    
    Members:
    
      ok : queued for transmission
    
      would_block : queue full: nothing sent, try again later
    
      invalid : frame not valid for this bus (e.g. FD on classic)
    
      error : bus down or closed, or another socket error
    """
    __members__: typing.ClassVar[dict[str, SendStatus]]
    error: typing.ClassVar[SendStatus]
    invalid: typing.ClassVar[SendStatus]
    ok: typing.ClassVar[SendStatus]
    would_block: typing.ClassVar[SendStatus]
    @typing.overload
    def __eq__(self, other: SendStatus) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: SendStatus) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class Bus:
    """
    A CAN bus: non-blocking send/receive (SocketCanBus, VirtualBus)
    """
    def counters(self) -> dict:
        """
        dict of counters since the bus was opened (tx_frames, rx_overflow, ...)
        """
    def receive(self, max_frames: typing.SupportsInt | typing.SupportsIndex = 64) -> list[Frame]:
        """
        Frames waiting now (at most max_frames); never blocks
        """
    def send(self, frame: Frame) -> SendStatus:
        """
        Queue one frame; returns a SendStatus
        """
    def send_batch(self, frames: collections.abc.Sequence[Frame]) -> int:
        """
        Queue frames in order; returns how many were queued before a failure
        """
    def wait_readable(self, timeout_s: typing.SupportsFloat | typing.SupportsIndex) -> bool:
        """
        Block up to timeout_s [s] (negative: forever) until a frame waits; True if one does
        """
    @property
    def last_error(self) -> int:
        """
        errno of the last failed operation (0 if none)
        """
class SocketCanBus(Bus):
    """
    A CAN_RAW socket on a Linux SocketCAN interface (can0, vcan0)
    """
    def __enter__(self) -> SocketCanBus:
        ...
    def __exit__(self, *args) -> None:
        """
        close the socket
        """
    def __init__(self, interface: str, fd: bool = False, filters: collections.abc.Sequence[Filter] | None = None, receive_own: bool = False, loopback: bool = True, rcvbuf_bytes: typing.SupportsInt | typing.SupportsIndex = 0, sndbuf_bytes: typing.SupportsInt | typing.SupportsIndex = 0, timestamps: bool = True, max_batch: typing.SupportsInt | typing.SupportsIndex = 64) -> None:
        """
        Open interface; raises CanError saying what is wrong and how to fix it.
        fd: CAN FD (MTU 72); filters: list of Filter (None: everything); receive_own: see
        our own frames; loopback: other local sockets see them; rcvbuf_bytes/sndbuf_bytes:
        socket buffers [bytes] (0: default); timestamps: kernel receive times;
        max_batch: frames per recvmmsg/sendmmsg call.
        """
    def close(self) -> None:
        """
        Close the socket (idempotent)
        """
    def fileno(self) -> int:
        """
        socket file descriptor, for select/poll (-1 if closed)
        """
    @property
    def interface(self) -> str:
        """
        interface name
        """
    @property
    def is_fd(self) -> bool:
        """
        True when opened with fd=True
        """
    @property
    def is_open(self) -> bool:
        """
        False after close()
        """
class VirtualBusHub:
    """
    In-process CAN medium for lockstep simulation (single thread)
    """
    def __init__(self, queue_capacity: typing.SupportsInt | typing.SupportsIndex = 256) -> None:
        """
        Each endpoint's receive queue holds queue_capacity frames
        """
    @property
    def endpoint_count(self) -> int:
        """
        endpoints attached now
        """
    @property
    def queue_capacity(self) -> int:
        """
        receive-queue capacity of every endpoint [frames]
        """
    @property
    def time_ns(self) -> int:
        """
        simulated time stamped into delivered frames [ns]
        """
    @time_ns.setter
    def time_ns(self, arg1: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
class VirtualBus(Bus):
    """
    An endpoint on a VirtualBusHub: frames it sends reach all others
    """
    def __init__(self, hub: VirtualBusHub, fd: bool = False, filters: collections.abc.Sequence[Filter] | None = None, receive_own: bool = False) -> None:
        """
        Attach to hub. fd: send/receive CAN FD; filters: list of Filter (None: everything);
        receive_own: also receive our own frames
        """
    @property
    def is_fd(self) -> bool:
        """
        True when attached with fd=True
        """
    @property
    def pending(self) -> int:
        """
        frames waiting in our queue
        """
class DerivativeMode:
    """
    Where the PID's D term comes from
    
    Members:
    
      filtered
    
      moving_average
    
      measured
    """
    __members__: typing.ClassVar[dict[str, DerivativeMode]]
    filtered: typing.ClassVar[DerivativeMode]
    measured: typing.ClassVar[DerivativeMode]
    moving_average: typing.ClassVar[DerivativeMode]
    @typing.overload
    def __eq__(self, other: DerivativeMode) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: DerivativeMode) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class AntiWindup:
    """
    How the PID's integrator is kept from winding up
    
    Members:
    
      none
    
      clamp
    
      back_calculation
    """
    __members__: typing.ClassVar[dict[str, AntiWindup]]
    back_calculation: typing.ClassVar[AntiWindup]
    clamp: typing.ClassVar[AntiWindup]
    none: typing.ClassVar[AntiWindup]
    @typing.overload
    def __eq__(self, other: AntiWindup) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: AntiWindup) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class PidCompat:
    """
    Arithmetic the PID reproduces
    
    Members:
    
      none
    
      simple_pid
    """
    __members__: typing.ClassVar[dict[str, PidCompat]]
    none: typing.ClassVar[PidCompat]
    simple_pid: typing.ClassVar[PidCompat]
    @typing.overload
    def __eq__(self, other: PidCompat) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: PidCompat) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class PidParams:
    """
    Parameters of a Pid, one entry per axis (C++ PidParams)
    """
    compat: PidCompat
    @staticmethod
    def parallel(dt_s: typing.SupportsFloat | typing.SupportsIndex, kp: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], ki: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], kd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> PidParams:
        ...
    def __init__(self) -> None:
        ...
    def validate(self) -> None:
        ...
    @property
    def anti_windup(self) -> list[AntiWindup]:
        ...
    @anti_windup.setter
    def anti_windup(self, arg0: collections.abc.Sequence[AntiWindup]) -> None:
        ...
    @property
    def b(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @b.setter
    def b(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> None:
        ...
    @property
    def c(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @c.setter
    def c(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> None:
        ...
    @property
    def deadband(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @deadband.setter
    def deadband(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> None:
        ...
    @property
    def derivative(self) -> list[DerivativeMode]:
        ...
    @derivative.setter
    def derivative(self, arg0: collections.abc.Sequence[DerivativeMode]) -> None:
        ...
    @property
    def derivative_window(self) -> int:
        ...
    @derivative_window.setter
    def derivative_window(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def dt_s(self) -> float:
        ...
    @dt_s.setter
    def dt_s(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def integral_max(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @integral_max.setter
    def integral_max(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> None:
        ...
    @property
    def integral_min(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @integral_min.setter
    def integral_min(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> None:
        ...
    @property
    def kd(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @kd.setter
    def kd(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> None:
        ...
    @property
    def ki(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @ki.setter
    def ki(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> None:
        ...
    @property
    def kp(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @kp.setter
    def kp(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> None:
        ...
    @property
    def n_filter(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @n_filter.setter
    def n_filter(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> None:
        ...
    @property
    def output_max(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @output_max.setter
    def output_max(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> None:
        ...
    @property
    def output_min(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @output_min.setter
    def output_min(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> None:
        ...
    @property
    def output_rate_limit(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @output_rate_limit.setter
    def output_rate_limit(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> None:
        ...
    @property
    def size(self) -> int:
        ...
    @property
    def tf_s(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @tf_s.setter
    def tf_s(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> None:
        ...
    @property
    def tt_s(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @tt_s.setter
    def tt_s(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> None:
        ...
    @property
    def wrap(self) -> typing.Annotated[numpy.typing.NDArray[numpy.bool], "[m, 1]"]:
        ...
    @wrap.setter
    def wrap(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.bool, "[m, 1]"]) -> None:
        ...
class Pid:
    """
    Discrete PID over n axes (C++ servoloop::control::Pid)
    """
    def __init__(self, params: PidParams) -> None:
        ...
    def reset(self) -> None:
        """
        Forget integrator, filters, previous samples and the fault
        """
    def set_auto(self) -> None:
        """
        Back to automatic mode (bumpless)
        """
    def set_gains(self, kp: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], ki: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], kd: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]) -> None:
        """
        New parallel gains, bumpless
        """
    def set_manual(self, u: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]) -> None:
        """
        Manual mode with output u; set_auto() resumes without a step
        """
    @typing.overload
    def update(self, r: typing.SupportsFloat | typing.SupportsIndex, y: typing.SupportsFloat | typing.SupportsIndex, feedforward: typing.SupportsFloat | typing.SupportsIndex = 0.0, velocity: typing.SupportsFloat | typing.SupportsIndex | None = None) -> float:
        """
        One step of a 1-axis Pid: setpoint r, measurement y -> command (float)
        """
    @typing.overload
    def update(self, r: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], y: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], feedforward: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"] | None = None, velocity: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"] | None = None) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        One step for n axes: arrays of length n in, array of commands out
        """
    @property
    def derivative(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        Last D term per axis [u]
        """
    @property
    def dt(self) -> ...:
        """
        Deprecated alias of dt_s
        """
    @property
    def dt_s(self) -> float:
        """
        Sample period [s]
        """
    @property
    def fault(self) -> bool:
        """
        True once an input was NaN/inf (output held), until reset()
        """
    @property
    def integral(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        Integrator per axis [u], already advanced for the next sample
        """
    @property
    def kd(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        Derivative gain per axis in use [u s/y]
        """
    @property
    def ki(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        Integral gain per axis in use [u/(y s)]
        """
    @property
    def kp(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        Proportional gain per axis in use [u/y]
        """
    @property
    def manual(self) -> bool:
        """
        True in manual mode
        """
    @property
    def n(self) -> ...:
        """
        Deprecated alias of size
        """
    @property
    def output(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        Last command per axis [u]
        """
    @property
    def params(self) -> PidParams:
        """
        The PidParams in use (a copy)
        """
    @property
    def proportional(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        Last P term per axis [u]
        """
    @property
    def size(self) -> int:
        """
        Number of axes
        """
    @property
    def tf(self) -> ...:
        """
        Deprecated alias of tf_s
        """
    @property
    def tf_s(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        Derivative filter time constant in use [s]
        """
    @property
    def tt(self) -> ...:
        """
        Deprecated alias of tt_s
        """
    @property
    def tt_s(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        Tracking time in use [s] (inf: nothing to track)
        """
class LoopConfig:
    """
    [loop]: the control thread (read-only)
    """
    @property
    def cpu(self) -> int:
        """
        CPU the control thread is pinned to; -1 = no pinning
        """
    @property
    def feedback_timeout_ms(self) -> int:
        """
        a joint whose feedback is missing this long faults the loop (rounded up to whole cycles); 20 suits 1 kHz on a real-time host [ms]
        """
    @property
    def lock_memory(self) -> bool:
        """
        mlockall() before starting, so page faults cannot stall the loop
        """
    @property
    def overrun_limit(self) -> int:
        """
        N > 0 = fault after N consecutive missed deadlines; 0 = only count them (warned at every start)
        """
    @property
    def priority(self) -> int:
        """
        SCHED_FIFO priority of the control thread; 0 = don't ask for real-time scheduling
        """
    @property
    def rate_hz(self) -> float:
        """
        control rate; the period is 1/rate_hz [Hz]
        """
    @property
    def require_drive_watchdog(self) -> bool:
        """
        refuse to start when a drive's own command timeout cannot be set and read back (or, for mit, is not stated in drive.timeout_ms); false starts anyway and warns at every start
        """
    @property
    def reset_timeout_ms(self) -> int:
        """
        a reset re-enables the drives that need it; it fails, with the drives disabled again, when they are not all enabled with fresh feedback within this long [ms]
        """
    @property
    def stall_ms(self) -> int:
        """
        a control thread whose cycle counter stands still this long is stalled: the socket thread sends every drive its disable frames itself and the daemon exits 4 [ms]
        """
    @property
    def stop_cycles(self) -> int:
        """
        on stop, running joints are first brought to rest by their fault reaction (at most fault.disable_ms); then the control thread sends every drive its disable frames in this many consecutive cycles
        """
    @property
    def tx_blocked_cycles(self) -> int:
        """
        a bus that refuses frames (transmit queue full) this many consecutive cycles faults the loop
        """
class SocketConfig:
    """
    [socket]: the control socket (read-only)
    """
    @property
    def mode(self) -> int:
        """
        permission bits of the socket file (int, e.g. 0o660)
        """
    @property
    def path(self) -> pathlib.Path:
        """
        Unix socket path
        """
class TelemetryConfig:
    """
    [telemetry]: per-cycle records (read-only)
    """
    @property
    def csv(self) -> pathlib.Path | None:
        """
        CSV file of telemetry records, new on every run (a file already there is renamed aside with its time, never truncated); relative to the config file's directory
        """
    @property
    def decimation(self) -> int:
        """
        record every Nth cycle
        """
    @property
    def ring_capacity(self) -> int:
        """
        records buffered between the loop and the writer (rounded up to a power of two)
        """
class BusConfig:
    """
    [buses.<name>]: one CAN interface (read-only)
    """
    def __repr__(self) -> str:
        ...
    @property
    def bitrate(self) -> int:
        """
        nominal bit rate of the bus, as the interface is set up (ip link ... bitrate); the bus-load planner's basis [bit/s]
        """
    @property
    def data_bitrate(self) -> int:
        """
        CAN FD data phase bit rate (ip link ... dbitrate; fd = true only); 0: the nominal bit rate [bit/s]
        """
    @property
    def fd(self) -> bool:
        """
        CAN FD frames enabled
        """
    @property
    def heartbeat_node_id(self) -> int:
        """
        node id of the daemon's own CANopen heartbeat (0x700 + id) on a bus with cia402 joints, which their consumer heartbeat time (1016h) watches; no drive on the bus may use it
        """
    @property
    def interface(self) -> str:
        """
        network interface of the bus (can0, vcan0)
        """
    @property
    def max_load_percent(self) -> float:
        """
        the most of the bus's time a config may plan for its traffic, worst case (every frame with the most stuff bits); over it the config is refused with the numbers (docs/can.md "Bus load"). Over 100: a bus that cannot carry its traffic, for simulation only (warned at every start) [%]
        """
    @property
    def name(self) -> str:
        """
        bus name (the table key)
        """
    @property
    def sync(self) -> bool:
        """
        send a CANopen SYNC (id 0x080) after the cycle's command frames (CiA 402 drives latch RPDOs on it)
        """
class PidJointOptions:
    """
    2-DOF PID of a joint controller (C++ control::PidJointOptions, read-only)
    """
    @property
    def anti_windup(self) -> str:
        """
        integrator protection while saturated
        """
    @property
    def b(self) -> float:
        """
        setpoint weight of the P term
        """
    @property
    def c(self) -> float:
        """
        setpoint weight of the D term
        """
    @property
    def continuous(self) -> bool:
        """
        continuous joint: position errors wrapped to [-pi, pi] (angle wrap)
        """
    @property
    def deadband(self) -> float:
        """
        position errors smaller than this count as zero [rad]
        """
    @property
    def derivative(self) -> str:
        """
        "measured" = the drive's velocity (no differentiation); "filtered" = position differentiated through tf; "moving_average" = mean of the last derivative_window differences
        """
    @property
    def derivative_window(self) -> int:
        """
        backward differences averaged by derivative = "moving_average"
        """
    @property
    def integral_limit(self) -> float:
        """
        bound on |I| [N m]
        """
    @property
    def kd(self) -> float:
        """
        derivative gain [N m s/rad]
        """
    @property
    def ki(self) -> float:
        """
        integral gain [N m/(rad s)]
        """
    @property
    def kp(self) -> float:
        """
        proportional gain [N m/rad]
        """
    @property
    def tf(self) -> float:
        """
        derivative filter time constant; 0 = unfiltered [s]
        """
    @property
    def torque_rate_limit(self) -> float:
        """
        bound on how fast the torque command may change [N m/s]
        """
    @property
    def tt(self) -> float:
        """
        tracking time of back_calculation; 0 = automatic [s]
        """
class DriveSettings:
    """
    [joints.<name>.drive]: drive units -> joint units (read-only)
    """
    @property
    def enable_watchdog_endpoint(self) -> int:
        """
        ODrive endpoint id of axis0.config.enable_watchdog
        """
    @property
    def firmware(self) -> str:
        """
        ODrive firmware the endpoint ids belong to (its flat_endpoints.json); set-up refuses a drive reporting another
        """
    @property
    def gear_ratio(self) -> float:
        """
        motor turns per joint turn
        """
    @property
    def hardware(self) -> str:
        """
        ODrive hardware version of that flat_endpoints.json (Get_Version bytes 1..3)
        """
    @property
    def heartbeat_ms(self) -> int:
        """
        heartbeat period the node is told to produce (CiA 1017h); 0 = none
        """
    @property
    def increments_per_rev(self) -> float:
        """
        position increments per motor turn (CiA 402 608Fh)
        """
    @property
    def rated_torque(self) -> float:
        """
        motor rated torque (CiA 402 6076h); target and actual torque are per mille of it [N m]
        """
    @property
    def timeout_ms(self) -> int:
        """
        the drive's own command timeout: it stops on its own when the daemon falls silent this long. Set on the drive and read back at enable (ODrive axis watchdog, CiA 402 consumer heartbeat 1016h); MIT-mode firmware cannot be set over CAN, so state its CAN timeout here (required for mit)
        """
    @property
    def pos_gain_endpoint(self) -> int:
        """
        ODrive endpoint id of axis0.controller.config.pos_gain (drive-side gains are written and read back at set-up)
        """
    @property
    def vel_gain_endpoint(self) -> int:
        """
        ODrive endpoint id of axis0.controller.config.vel_gain
        """
    @property
    def vel_integrator_gain_endpoint(self) -> int:
        """
        ODrive endpoint id of axis0.controller.config.vel_integrator_gain
        """
    @property
    def watchdog_timeout_endpoint(self) -> int:
        """
        ODrive endpoint id of axis0.config.watchdog_timeout
        """
class ObserverConfig:
    """
    [joints.<name>.observer]: estimator in front of the controller (read-only)
    """
    @property
    def accel_std(self) -> float:
        """
        standard deviation of the white acceleration the model allows (process noise) [rad/s^2]
        """
    @property
    def alpha(self) -> float:
        """
        alpha_beta: position gain; with beta, replaces the gains from accel_std and resolution
        """
    @property
    def beta(self) -> float:
        """
        alpha_beta: velocity gain (beta/dt per sample)
        """
    @property
    def resolution(self) -> float:
        """
        encoder resolution: measurement noise q^2/12; 0 = the drive protocol's position step [rad]
        """
    @property
    def type(self) -> str:
        """
        "alpha_beta" = steady-state alpha-beta tracker; "kalman" = Kalman filter on the constant-velocity model (its gain converges from the prior)
        """
class FaultConfig:
    """
    [joints.<name>.fault]: fault reaction and the joint's own fault conditions (read-only)
    """
    @property
    def brake_decel(self) -> float:
        """
        deceleration the reaction achieves: a joint moving toward a position limit faults once its stopping point p + v|v|/(2 brake_decel) is beyond it; 0 = the position itself is checked (warned) [rad/s^2]
        """
    @property
    def damping(self) -> float:
        """
        damp: tau = -damping * velocity, within torque_limit [N m s/rad]
        """
    @property
    def disable_ms(self) -> int:
        """
        after the fault the drive is disabled once the joint is at rest, or this long after the fault at the latest [ms]
        """
    @property
    def following_error(self) -> float:
        """
        |setpoint - position| above this for following_error_ms faults; 0 = not checked (warned) [rad]
        """
    @property
    def following_error_ms(self) -> int:
        """
        how long the following error may last [ms]
        """
    @property
    def hold_kd(self) -> float:
        """
        hold: drive-side damping [N m s/rad]
        """
    @property
    def hold_kp(self) -> float:
        """
        hold: drive-side stiffness (required > 0 for hold) [N m/rad]
        """
    @property
    def reaction(self) -> str:
        """
        while a fault is latched: "damp" = velocity damping within the torque limit (the drive's own kd for mit); "quick_stop" = the drive's quick stop (cia402); "hold" = the drive holds the position where the fault latched (mit); "zero_torque" = the joint coasts; "disable" = disable at once
        """
    @property
    def rest_velocity(self) -> float:
        """
        at rest: |velocity| below this on every sample for 10 ms [rad/s]
        """
    @property
    def temperature_limit(self) -> float:
        """
        a drive that reports a temperature above this faults (mit replies with status); 0 = not checked [deg C]
        """
class SimConfig:
    """
    [joints.<name>.sim]: plant of the simulated drive under servoloopd --simulate; None = the protocol's default (read-only)
    """
    @property
    def coulomb(self) -> float | None:
        """
        Coulomb friction, also the breakaway (stiction) torque [N m]
        """
    @property
    def inertia(self) -> float | None:
        """
        rotor inertia at the motor shaft, reflected through the gear [kg m^2]
        """
    @property
    def latency(self) -> float | None:
        """
        how long after the drive makes a reply it is ready for the simulated wire [us]
        """
    @property
    def load_inertia(self) -> float | None:
        """
        inertia rigidly attached at the joint [kg m^2]
        """
    @property
    def position(self) -> float | None:
        """
        initial joint position of the simulated drive [rad]
        """
    @property
    def torque_limit(self) -> float | None:
        """
        saturation of the torque the plant applies [N m]
        """
    @property
    def viscous(self) -> float | None:
        """
        viscous friction [N m s/rad]
        """
class StateFeedbackConfig:
    """
    tau = tau_ff + K (x_ref - x) on x = [positions, velocities] (read-only); lqr and place designed K at load
    """
    @property
    def a(self) -> numpy.typing.NDArray[numpy.float64] | None:
        """
        model A, 2N x 2N (lqr, place); None for state_feedback
        """
    @property
    def b(self) -> numpy.typing.NDArray[numpy.float64] | None:
        """
        model B, 2N x N [1/(kg m^2)] (lqr, place); None for state_feedback
        """
    @property
    def gain(self) -> numpy.typing.NDArray[numpy.float64] | None:
        """
        K, N x 2N [N m/rad | N m s/rad] (numpy, read-only)
        """
    @property
    def poles(self) -> list[complex] | None:
        """
        closed-loop poles [1/s] as complex numbers (place); else None
        """
    @property
    def q(self) -> numpy.typing.NDArray[numpy.float64] | None:
        """
        state weight, 2N x 2N (lqr); else None
        """
    @property
    def r(self) -> numpy.typing.NDArray[numpy.float64] | None:
        """
        input weight, N x N (lqr); else None
        """
class ControllerConfig:
    """
    [joints.<name>.controller] or [groups.<name>.controller] (read-only)
    """
    @property
    def pid(self) -> PidJointOptions:
        """
        PID gains when type == 'pid'
        """
    @property
    def state_feedback(self) -> StateFeedbackConfig | None:
        """
        the state-feedback law when type is 'state_feedback', 'lqr' or 'place'; else None
        """
    @property
    def type(self) -> str:
        """
        'pid', 'state_feedback', 'lqr', 'place', 'computed_torque', 'gravity_pd', 'drive_position' or 'drive_velocity'
        """
class JointConfig:
    """
    [joints.<name>]: one joint and its drive (read-only)
    """
    def __repr__(self) -> str:
        ...
    @property
    def bus(self) -> str:
        """
        name of the bus the drive is on
        """
    @property
    def controller(self) -> ControllerConfig:
        """
        the joint's controller (unused when in a group)
        """
    @property
    def drive(self) -> DriveSettings:
        """
        unit mapping of the drive (the keys its protocol reads)
        """
    @property
    def fault(self) -> FaultConfig:
        """
        FaultConfig: what the joint does while a fault is latched
        """
    @property
    def group(self) -> str | None:
        """
        name of the group whose controller runs the joint, or None
        """
    @property
    def initial_setpoint_rad(self) -> float | None:
        """
        setpoint at enable [rad]; None = hold the position measured at enable
        """
    @property
    def model(self) -> str:
        """
        drive model as written, e.g. 'AK80-6'
        """
    @property
    def name(self) -> str:
        """
        joint name (the table key)
        """
    @property
    def node_id(self) -> int:
        """
        node id on the bus
        """
    @property
    def observer(self) -> ObserverConfig | None:
        """
        ObserverConfig, or None when the controller sees the drive's values
        """
    @property
    def position_max_rad(self) -> float:
        """
        upper position limit [rad]
        """
    @property
    def position_min_rad(self) -> float:
        """
        lower position limit [rad]
        """
    @property
    def protocol(self) -> str:
        """
        drive protocol (a name of servoloop._core.protocol_names())
        """
    @property
    def sim(self) -> SimConfig:
        """
        SimConfig: plant of the joint's simulated drive (servoloopd --simulate only)
        """
    @property
    def torque_limit_nm(self) -> float:
        """
        |torque| limit [N m]
        """
    @property
    def trajectory(self) -> trajectory.MotionLimits | None:
        """
        MotionLimits of the setpoint shaper [rad/s, rad/s^2, rad/s^3], or None when setpoints are used as sent
        """
    @property
    def velocity_limit_rad_s(self) -> float:
        """
        |velocity| limit [rad/s]
        """
class GroupConfig:
    """
    [groups.<name>]: one controller for several joints (read-only)
    """
    def __repr__(self) -> str:
        ...
    @property
    def controller(self) -> ControllerConfig:
        """
        the group's controller (not 'pid')
        """
    @property
    def indices(self) -> list[int]:
        """
        their joint indices (positions in Config.joints)
        """
    @property
    def joints(self) -> list[str]:
        """
        member joint names, in the controller's state order
        """
    @property
    def name(self) -> str:
        """
        group name (the table key)
        """
class Config:
    """
    A validated servoloopd configuration (read-only)
    """
    def __repr__(self) -> str:
        ...
    def bus_plan_table(self) -> str:
        """
        the bus-load plans as the text table `servoloopd --check` prints, one block per bus
        """
    def bus_plans(self) -> list:
        """
        the bus-load plan of each bus, in file order: list of dicts with bus, bitrate, data_bitrate [bit/s], max_load_percent, joints, frames (what, extended, fd, brs, len, per_cycle, per_second, bits_nominal and bits_worst = frame_bits without / with the most stuff bits as {nominal, data}), cycle_time_nominal_s, cycle_time_worst_s [s], load_nominal, load_worst (fractions, 1 = full)
        """
    def find_bus(self, name: str) -> BusConfig:
        """
        the BusConfig called name, or None
        """
    def find_joint(self, name: str) -> JointConfig:
        """
        the JointConfig called name, or None
        """
    def to_dict(self) -> typing.Any:
        """
        to_json() as a dict (keys mirror the TOML file; unbounded integral_limit is None)
        """
    def to_json(self, indent: typing.SupportsInt | typing.SupportsIndex = 2) -> str:
        """
        normalized JSON, every default filled in; unbounded integral_limit is null
        """
    @property
    def buses(self) -> list[BusConfig]:
        """
        list of BusConfig, in file order
        """
    @property
    def groups(self) -> list[GroupConfig]:
        """
        list of GroupConfig, in file order
        """
    @property
    def joints(self) -> list[JointConfig]:
        """
        list of JointConfig, in file order (= joint index)
        """
    @property
    def loop(self) -> LoopConfig:
        ...
    @property
    def socket(self) -> SocketConfig:
        ...
    @property
    def source_path(self) -> pathlib.Path:
        """
        file it was loaded from, or the source name
        """
    @property
    def telemetry(self) -> TelemetryConfig:
        ...
    @property
    def warnings(self) -> list[str]:
        """
        legal but suspicious settings, one message each
        """
def config_reference_markdown() -> str:
    """
    The key reference tables of docs/config.md, generated from the schema
    """
def config_schema() -> list:
    """
    Every config key: list of dicts with path, accepted, default, doc
    """
def default_socket_path() -> pathlib.Path:
    """
    $SERVOLOOP_RUNTIME_DIR/servoloopd.sock, else /run/servoloop/servoloopd.sock
    """
def load_config(path: os.PathLike | str | bytes, *, known_models: collections.abc.Mapping[str, collections.abc.Sequence[str]] | None = None) -> Config:
    """
    Load and validate a config file (relative paths in it are relative to its directory); raises ConfigError.
    """
def mit_decode_command(model: str, data: bytes) -> dict | None:
    """
    Decode an 8-byte command as the drive does: dict, or None for other lengths and special frames.
    """
def mit_decode_reply(model: str, data: bytes) -> dict | None:
    """
    Decode a 6- or 8-byte reply: dict (motor_id, position, velocity, torque, has_status, temperature, error_code, error), or None for other lengths.
    """
def mit_encode_command(model: str, node_id: typing.SupportsInt | typing.SupportsIndex, position: typing.SupportsFloat | typing.SupportsIndex, velocity: typing.SupportsFloat | typing.SupportsIndex, kp: typing.SupportsFloat | typing.SupportsIndex, kd: typing.SupportsFloat | typing.SupportsIndex, torque: typing.SupportsFloat | typing.SupportsIndex) -> bytes:
    """
    8-byte MIT command for node_id (sent on CAN id node_id), clamped into the model's ranges; NaN/inf anywhere gives a zero-torque command. [rad, rad/s, N m/rad, N m s/rad, N m]
    """
def mit_encode_reply(model: str, motor_id: typing.SupportsInt | typing.SupportsIndex, position: typing.SupportsFloat | typing.SupportsIndex, velocity: typing.SupportsFloat | typing.SupportsIndex, torque: typing.SupportsFloat | typing.SupportsIndex, temperature: typing.SupportsInt | typing.SupportsIndex = 25, error_code: typing.SupportsInt | typing.SupportsIndex = 0, length: typing.SupportsInt | typing.SupportsIndex = 8) -> bytes:
    """
    A drive's reply (6 or 8 bytes), as the simulator sends it.
    """
def mit_enter_frame() -> bytes:
    """
    FF FF FF FF FF FF FF FC: enter motor mode.
    """
def mit_exit_frame() -> bytes:
    """
    FF FF FF FF FF FF FF FD: exit motor mode.
    """
def mit_known_models() -> list[str]:
    """
    Model names mit_model_limits accepts.
    """
def mit_model_limits(model: str) -> dict:
    """
    MIT scaling ranges of a model: dict p_min..t_max [rad, rad/s, N m/rad, N m s/rad, N m].
    """
def mit_zero_frame() -> bytes:
    """
    FF FF FF FF FF FF FF FE: make the present position zero.
    """
def parse_anti_windup(name: str) -> AntiWindup:
    ...
def parse_config(text: str, source_name: str = '<string>', *, known_models: collections.abc.Mapping[str, collections.abc.Sequence[str]] | None = None) -> Config:
    """
    Parse and validate TOML text; raises ConfigError listing every problem. known_models: {protocol: [model, ...]} restricts joints.<name>.model.
    """
def parse_derivative_mode(name: str) -> DerivativeMode:
    ...
def parse_pid_compat(name: str) -> PidCompat:
    ...
def protocol_models(protocol: str) -> list[str] | None:
    """
    The model names a protocol's codec knows ([] = any model); None for an unknown protocol
    """
def protocol_names() -> list[str]:
    """
    The drive protocols a joint may name (joints.<name>.protocol), in table order
    """
__version__: str = '0.1.0'
