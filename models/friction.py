"""Joint friction: viscous + Coulomb while a joint slides, sticking with a break-away at rest.

The model of (4.5) (Dupont 1990) with the quasi-static behaviour of §4.4.2: a sliding
joint feels τ_f = −F_k sign(q̇) − F_v q̇. A stuck joint is held at an anchor q_a by a stiff
spring-damper, τ_f = −k (q − q_a) − d q̇ (clipped to ±F_s), whose spring torque equals, at
rest, the net torque on the joint (applied torque minus the static load) — so the friction
at rest follows the controller's torque, as the currents of Fig. 4.1 do, and the joint
breaks away when that torque exceeds F_s. A sliding joint sticks again when its velocity changes sign, or when
|q̇| < v_s while it slows down. The spring is stiff enough to be negligible (k ≈ 3e5 N·m/rad
on the UR10) and is sized on the drive's reflected inertia so that an explicit step of the
plant stays stable (`stick_gains`).

Units: N·m, rad, rad/s for revolute joints (N, m, m/s for prismatic). The stick memory is a
flat float64 vector [q_a (n), stuck (n, 0 or 1), last velocity (n)]; a NaN anchor means
"where the joint is now" (`initial_memory`). `friction_step` is idempotent: stepping twice from the same state gives
the same torque and memory. numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike


@dataclass(frozen=True)
class FrictionParameters:
    """Friction of n joints, arrays of shape (n,).

    coulomb F_k [N·m]; viscous F_v [N·m·s/rad]; breakaway F_s ≥ F_k [N·m], the largest
    torque a stuck joint holds; stick_stiffness k [N·m/rad] and stick_damping d
    [N·m·s/rad] of the stick spring; stick_velocity v_s [rad/s], below which a slowing
    joint sticks.
    """

    coulomb: np.ndarray
    viscous: np.ndarray
    breakaway: np.ndarray
    stick_stiffness: np.ndarray
    stick_damping: np.ndarray
    stick_velocity: float = 1e-3

    def __post_init__(self) -> None:
        n = np.size(self.coulomb)
        for name in ("coulomb", "viscous", "breakaway", "stick_stiffness", "stick_damping"):
            value = np.asarray(getattr(self, name), dtype=np.float64).reshape(-1)
            if value.shape != (n,) or not np.isfinite(value).all() or (value < 0).any():
                raise ValueError(f"FrictionParameters.{name}: expected {n} finite values "
                                 f"≥ 0, got {getattr(self, name)!r}")
            object.__setattr__(self, name, value)
        if (self.breakaway < self.coulomb).any():
            raise ValueError(f"FrictionParameters.breakaway: expected ≥ coulomb "
                             f"{self.coulomb}, got {self.breakaway}")
        if not self.stick_velocity > 0:
            raise ValueError(f"FrictionParameters.stick_velocity: expected > 0 rad/s, "
                             f"got {self.stick_velocity}")

    @property
    def num_joints(self) -> int:
        return self.coulomb.size


def stick_gains(reflected_inertia: ArrayLike, time_step: float, frequency_ratio: float = 0.5,
                damping_ratio: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Stick-spring stiffness k [N·m/rad] and damping d [N·m·s/rad] for a plant step [s].

    k = (ρ/h)² R and d = 2ζ (ρ/h) R, with R the reflected inertia [kg·m²] (a lower bound of
    each joint's effective inertia), ρ = ω h the spring's frequency times the step.
    """
    if not time_step > 0:
        raise ValueError(f"time_step: expected > 0 s, got {time_step}")
    inertia = np.asarray(reflected_inertia, dtype=np.float64)
    if (inertia <= 0).any():
        raise ValueError(f"reflected_inertia: expected > 0 kg·m² on every joint (friction "
                         f"needs a drive with rotor inertia), got {inertia}")
    omega = frequency_ratio / time_step
    return omega**2 * inertia, 2.0 * damping_ratio * omega * inertia


def initial_memory(num_joints: int) -> np.ndarray:
    """Stick memory at the start: every joint stuck where it is at its first step (NaN anchor)."""
    return np.concatenate([np.full(num_joints, np.nan), np.ones(num_joints), np.zeros(num_joints)])


def friction_step(params: FrictionParameters, q: ArrayLike, v: ArrayLike,
                  memory: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Friction torque τ_f [N·m] at (q, v) and the stick memory after this instant."""
    n = params.num_joints
    q, v = _joint_vector(params, "q", q), _joint_vector(params, "v", v)
    memory = np.asarray(memory, dtype=np.float64)
    if memory.shape != (3 * n,):
        raise ValueError(f"memory: expected shape ({3 * n},), got {memory.shape}")
    anchor, stuck, last_v = memory[:n], memory[n:2 * n] > 0.5, memory[2 * n:]
    anchor = np.where(np.isnan(anchor), q, anchor)
    slowing = (np.abs(v) < params.stick_velocity) & (np.abs(v) < np.abs(last_v))
    restick = ~stuck & ((v * last_v < 0) | slowing)
    anchor = np.where(restick, q, anchor)
    stuck = stuck | restick
    spring = -params.stick_stiffness * (q - anchor)
    breaks = stuck & (np.abs(spring) > params.breakaway)
    stuck = stuck & ~breaks
    limit = params.breakaway
    hold = np.minimum(np.maximum(spring - params.stick_damping * v, -limit), limit)
    direction = np.where(breaks, -np.sign(spring), np.sign(v))
    sliding = -params.coulomb * direction - params.viscous * v
    tau = np.where(stuck, hold, sliding)
    memory = np.concatenate([np.where(stuck, anchor, q), stuck.astype(np.float64),
                             np.where(breaks, 0.0, v)])
    return tau, memory


def _joint_vector(params: FrictionParameters, name: str, value: ArrayLike) -> np.ndarray:
    array = np.asarray(value, dtype=np.float64)
    if array.shape != (params.num_joints,):
        raise ValueError(f"{name}: expected shape ({params.num_joints},), got {array.shape}")
    return array


def ur10_friction(time_step: float, reflected_inertia: ArrayLike) -> FrictionParameters:
    """UR10 joint friction (plausible values, joint side), stick spring sized for `time_step`.

    F_k = 9, 9, 6, 3, 3, 3 N·m; F_s = 1.3 F_k; F_v = 4, 4, 3, 1, 1, 1 N·m·s/rad — holding
    currents of a few tenths of an ampere at rest, as in Fig. 4.1.
    """
    coulomb = np.array([9.0, 9.0, 6.0, 3.0, 3.0, 3.0])
    stiffness, damping = stick_gains(reflected_inertia, time_step)
    return FrictionParameters(coulomb=coulomb, viscous=np.array([4.0, 4.0, 3.0, 1.0, 1.0, 1.0]),
                              breakaway=1.3 * coulomb, stick_stiffness=stiffness,
                              stick_damping=damping)


def scara_friction(time_step: float, reflected_inertia: ArrayLike) -> FrictionParameters:
    """SCARA joint friction (plausible): F_k = 2, 1.5 N·m, 15 N, 0.3 N·m; F_s = 1.3 F_k."""
    coulomb = np.array([2.0, 1.5, 15.0, 0.3])
    stiffness, damping = stick_gains(reflected_inertia, time_step)
    return FrictionParameters(coulomb=coulomb, viscous=np.array([1.0, 0.5, 20.0, 0.05]),
                              breakaway=1.3 * coulomb, stick_stiffness=stiffness,
                              stick_damping=damping)


def effort_scaled_friction(effort_limits: ArrayLike, velocity_limits: ArrayLike, prismatic: ArrayLike,
                           time_step: float, reflected_inertia: ArrayLike) -> FrictionParameters:
    """Plausible friction of joints from their effort (n,) [N·m or N] and velocity (n,)
    [rad/s or m/s] limits, stick spring sized for `time_step`: F_k = c √effort (c = 0.5
    revolute, 1.0 prismatic, in the units of the effort, a fit to the UR10's and the
    SCARA's), F_v = F_k / velocity limit, F_s = 1.3 F_k."""
    effort = np.asarray(effort_limits, dtype=np.float64)
    scale = np.where(np.asarray(prismatic, dtype=bool), 1.0, 0.5)
    coulomb = scale * np.sqrt(effort)
    stiffness, damping = stick_gains(reflected_inertia, time_step)
    return FrictionParameters(coulomb=coulomb, viscous=coulomb / np.asarray(velocity_limits, dtype=np.float64),
                              breakaway=1.3 * coulomb, stick_stiffness=stiffness, stick_damping=damping)
