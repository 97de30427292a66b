"""The robot loop's LCM boundary: its channels, opening a URL, and the checks every
received `lcmt_iiwa_status` / `lcmt_iiwa_command` passes before it reaches a Diagram.

Torques travel in N·m (N for a prismatic joint); times as `utime`, integer µs of the
robot's (the plant's) clock. A message that fails its check is dropped and counted by
the receiving loop, never passed on.
"""

from __future__ import annotations

import ipaddress
import os
import sys
import time
from contextlib import contextmanager
from typing import Iterator
from urllib.parse import urlsplit

import numpy as np
from drake import lcmt_iiwa_command, lcmt_iiwa_status
from pydrake.lcm import DrakeLcm

DEFAULT_URL = "udpm://239.241.129.92:20185?ttl=0"
STATUS_CHANNEL = "IIWA_STATUS"
COMMAND_CHANNEL = "IIWA_COMMAND"
RESUME_CHANNEL = "ROBOGP_RESUME"          # any message: the controller's resume command
STATUS_FIELDS = ("joint_position_measured", "joint_velocity_estimated", "joint_torque_measured",
                 "joint_torque_commanded")


class RobotLoopError(ValueError):
    """A robot-loop process cannot start: what failed and where (one line)."""


def open_lcm(url: str) -> DrakeLcm:
    """A DrakeLcm on `url` (udpm://GROUP:PORT?ttl=0 with a multicast GROUP, or memq://);
    a udpm URL must carry a probe message back to this process (a multicast route).
    RobotLoopError when it cannot be opened, with what and where."""
    parts = urlsplit(url) if isinstance(url, str) else None
    if parts is None or parts.scheme not in ("udpm", "memq"):
        raise RobotLoopError(f"--lcm: expected a URL such as {DEFAULT_URL} or memq://, got {url!r}")
    if parts.scheme == "udpm":
        try:
            group, port = ipaddress.ip_address(parts.hostname or ""), parts.port
        except ValueError:
            group, port = None, None
        if group is None or not group.is_multicast or port is None:
            raise RobotLoopError(f"--lcm {url}: expected udpm://GROUP:PORT with a multicast GROUP "
                                 f"(224.0.0.0/4) and a port, e.g. {DEFAULT_URL}")
    with _quiet_stderr():                     # LCM prints its own several-line advice on a missing route
        lcm = DrakeLcm(url)
    if parts.scheme == "udpm" and not _echoes(lcm):
        raise RobotLoopError(f"--lcm {url}: a probe message did not come back (no multicast route; on this "
                             f"machine: ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo, on a robot "
                             f"the route on its interface)")
    return lcm


def _echoes(lcm: DrakeLcm, wait_ms: int = 200) -> bool:
    """Whether a message published on `lcm` comes back to it within `wait_ms`."""
    channel, heard = f"ROBOGP_PROBE_{os.getpid()}", []
    lcm.Subscribe(channel, heard.append)
    lcm.Publish(channel, b"probe")
    deadline = time.perf_counter() + 1e-3 * wait_ms
    while not heard and time.perf_counter() < deadline:
        lcm.HandleSubscriptions(10)
    return bool(heard)


@contextmanager
def _quiet_stderr() -> Iterator[None]:
    """The process's stderr (file descriptor 2) sent to /dev/null meanwhile."""
    sys.stderr.flush()
    saved = os.dup(2)
    with open(os.devnull, "w") as null:
        os.dup2(null.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)


def decode_status(data: bytes, num_joints: int) -> tuple[lcmt_iiwa_status | None, str | None]:
    """(message, None) for a well-formed status of `num_joints` joints with finite
    fields, else (None, the reason it is dropped)."""
    try:
        message = lcmt_iiwa_status.decode(data)
    except (ValueError, KeyError) as error:
        return None, f"undecodable ({error})"
    if message.num_joints != num_joints:
        return None, f"num_joints {message.num_joints}, expected {num_joints}"
    try:                                    # one array for the check of every field (a cycle's budget)
        values = np.array([getattr(message, name) for name in STATUS_FIELDS], dtype=np.float64)
        if values.shape == (len(STATUS_FIELDS), num_joints) and np.isfinite(values).all():
            return message, None
    except ValueError:                      # fields of different lengths
        pass
    for name in STATUS_FIELDS:
        values = np.asarray(getattr(message, name), dtype=np.float64)
        if values.shape != (num_joints,) or not np.isfinite(values).all():
            return None, f"{name} not {num_joints} finite values"
    return message, None


def decode_command(data: bytes, num_joints: int) -> tuple[lcmt_iiwa_command | None, str | None]:
    """(message, None) for a torque command of `num_joints` joints with finite torques,
    else (None, the reason it is dropped)."""
    try:
        message = lcmt_iiwa_command.decode(data)
    except (ValueError, KeyError) as error:
        return None, f"undecodable ({error})"
    if message.num_torques != num_joints:
        return None, f"num_torques {message.num_torques}, expected {num_joints}"
    if not np.isfinite(np.asarray(message.joint_torque, dtype=np.float64)).all():
        return None, "joint_torque not finite"
    return message, None


def utime_of(t: float) -> int:
    """A time [s] as LCM utime [µs]."""
    return int(round(t * 1e6))
