"""Where the control process steps its collision monitor: `InlineMonitor` after each
command, in the control loop itself (deterministic: what the memq:// tests run), or
`MonitorProcess` in a child process at a lower priority on the same core, so that a
monitor update (up to about a millisecond on a slow core) never delays the next command.

Both take, each cycle, `submit(target, status, reference, measured)` and give
`latest()`: (valid, collision) of the newest update done. The child answers a cycle
one or more cycles later; before its first answer `latest` is the monitor's initial
output and `ready` is False (the controller sends no command). When more than
`max_pending` requests wait for their answer (the child stalled or died), or a request
finds its pipe full, `latest` is (0, 1): no valid monitor, a collision, so the reaction
holds. (A pause of the parent itself leaves one request pending, not a lag.)

The pipe's messages (little-endian): a request is REQUEST (target [s], measured [s] or
NaN, resync [s] or NaN: first move the Diagram's time there), the status's lcm bytes and
the reference [q_r; q̇_r] (2n float64); an answer is ANSWER (valid, collision).
A request is under PIPE_BUF bytes, so that it is written whole or not at all.
"""

from __future__ import annotations

import math
import os
import select
import struct
from dataclasses import dataclass

import numpy as np
from drake import lcmt_iiwa_status
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import InputPort, OutputPort
from pydrake.systems.lcm import _Serializer_

REQUEST = struct.Struct("<dddI")
ANSWER = struct.Struct("<dd")
CHILD_PRIORITY_DROP = 1            # the child's SCHED_FIFO priority is the parent's minus this


@dataclass(frozen=True)
class MonitorPorts:
    """The monitor Diagram's simulator and its ports: inputs status, desired_state,
    measurement_time; outputs valid, collision."""

    simulator: Simulator
    status: InputPort
    desired_state: InputPort
    measurement_time: InputPort
    valid: OutputPort
    collision: OutputPort

    def step(self, target: float, status_value: object, reference: np.ndarray, measured: float,
             resync: float) -> tuple[float, float]:
        """Fixes the inputs, advances to `target` [s] (after moving to `resync` where finite)
        and returns (valid, collision)."""
        context = self.simulator.get_mutable_context()
        if math.isfinite(resync):
            context.SetTime(resync)
            self.simulator.Initialize()
        self.status.FixValue(context, status_value)
        self.desired_state.FixValue(context, reference)
        self.measurement_time.FixValue(context, [measured])
        if target > context.get_time():
            self.simulator.AdvanceTo(target)
        return self.outputs()

    def outputs(self) -> tuple[float, float]:
        """(valid, collision) now."""
        context = self.simulator.get_context()
        return float(self.valid.Eval(context)[0]), float(self.collision.Eval(context)[0])


class InlineMonitor:
    """The monitor stepped in the calling process, in `submit`."""

    ready = True

    def __init__(self, ports: MonitorPorts):
        self.ports, self.overruns = ports, 0
        self._resync = math.nan
        self._latest = ports.outputs()

    def resync(self, time: float) -> None:
        """The next `submit` first moves the Diagram's time to `time` [s]."""
        self._resync = time

    def submit(self, target: float, status_value: object, status_bytes: bytes, reference: np.ndarray,
               measured: float) -> None:
        self._latest = self.ports.step(target, status_value, reference, measured, self._resync)
        self._resync = math.nan

    def latest(self) -> tuple[float, float]:
        return self._latest

    def close(self) -> None:
        pass


class MonitorProcess:
    """The monitor stepped in a forked child (started by the first `submit`, inside the
    parent's real-time setting, which it inherits: same core, priority lowered by
    CHILD_PRIORITY_DROP); `max_pending` as in the module docstring."""

    def __init__(self, ports: MonitorPorts, max_pending: int):
        if int(max_pending) != max_pending or max_pending < 1:
            raise ValueError(f"max_pending: expected an integer ≥ 1, got {max_pending!r}")
        self.ports, self.max_pending = ports, int(max_pending)
        self.sent = self.answered = 0
        self.pid: int | None = None
        self.overruns, self.ended = 0, False
        self._requests = self._answers = -1
        self._resync = math.nan
        self._buffer = b""
        self._latest: tuple[float, float] | None = None             # the newest answer
        self._full = False
        self._initial = ports.outputs()                              # what `latest` gives before an answer

    @property
    def ready(self) -> bool:
        """Whether the child has answered once."""
        if self._latest is None:
            self._read_answers()
        return self._latest is not None

    def resync(self, time: float) -> None:
        self._resync = time

    def submit(self, target: float, status_value: object, status_bytes: bytes, reference: np.ndarray,
               measured: float) -> None:
        if self.pid is None:
            self._start()
        message = (REQUEST.pack(target, measured, self._resync, len(status_bytes)) + status_bytes
                   + np.ascontiguousarray(reference, dtype="<f8").tobytes())
        if len(message) > select.PIPE_BUF:
            raise ValueError(f"monitor request of {len(message)} bytes: expected at most PIPE_BUF, "
                             f"{select.PIPE_BUF}")
        try:
            os.write(self._requests, message)
            self.sent += 1
            self._resync = math.nan
            self._full = False
        except BlockingIOError:
            self.overruns += 1
            self._full = True
        except BrokenPipeError:                              # the child has ended
            self.ended = True

    def latest(self) -> tuple[float, float]:
        self._read_answers()
        if self._latest is None:
            return self._initial
        if self.ended or self.sent - self.answered > self.max_pending or self._full:
            return 0.0, 1.0
        return self._latest

    def _read_answers(self) -> None:
        if self._answers < 0:
            return
        while True:
            try:
                chunk = os.read(self._answers, 64 * ANSWER.size)
            except BlockingIOError:
                break
            if not chunk:
                break
            self._buffer += chunk
        whole = len(self._buffer) - len(self._buffer) % ANSWER.size
        self.answered += whole // ANSWER.size
        if whole:
            self._latest = ANSWER.unpack_from(self._buffer, whole - ANSWER.size)
            self._buffer = self._buffer[whole:]

    def _start(self) -> None:
        request_read, request_write = os.pipe()
        answer_read, answer_write = os.pipe()
        pid = os.fork()
        if pid == 0:                                         # the child: serve until the parent closes
            os.close(request_write)
            os.close(answer_read)
            code = 0
            try:
                _lower_priority()
                serve(request_read, answer_write, self.ports)
            except BaseException:                            # noqa: BLE001 (the parent sees the lag)
                code = 1
            os._exit(code)
        os.close(request_read)
        os.close(answer_write)
        os.set_blocking(request_write, False)
        os.set_blocking(answer_read, False)
        self.pid, self._requests, self._answers = pid, request_write, answer_read

    def close(self) -> None:
        """Ends the child (its requests' pipe closes) and waits for it."""
        if self.pid is None:
            return
        os.close(self._requests)
        os.close(self._answers)
        try:
            os.waitpid(self.pid, 0)
        except ChildProcessError:
            pass
        self.pid = None


def _lower_priority() -> None:
    """A SCHED_FIFO child drops CHILD_PRIORITY_DROP below its parent; otherwise unchanged."""
    if os.sched_getscheduler(0) == os.SCHED_FIFO:
        priority = os.sched_getparam(0).sched_priority - CHILD_PRIORITY_DROP
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(max(priority, 1)))


def serve(requests: int, answers: int, ports: MonitorPorts) -> None:
    """The child's loop: each request stepped (`MonitorPorts.step`) and answered, until EOF."""
    serializer = _Serializer_[lcmt_iiwa_status]()
    value = serializer.CreateDefaultValue()
    width = 8 * ports.desired_state.size()
    while True:
        header = _read_exact(requests, REQUEST.size)
        if header is None:
            return
        target, measured, resync, length = REQUEST.unpack(header)
        body = _read_exact(requests, length + width)
        if body is None:
            return
        serializer.Deserialize(body[:length], value)
        reference = np.frombuffer(body[length:], dtype="<f8")
        valid, collision = ports.step(target, value, reference, measured, resync)
        os.write(answers, ANSWER.pack(valid, collision))


def _read_exact(fd: int, size: int) -> bytes | None:
    """`size` bytes from the blocking `fd`; None at its end."""
    data = b""
    while len(data) < size:
        chunk = os.read(fd, size - len(data))
        if not chunk:
            return None
        data += chunk
    return data
