"""Motor and gear model of each joint: how the motor current relates to the joint torque.

Thesis (4.3): J_m θ̈ + B_m θ̇ + τˡ = K_τ i, with θ̇ = K_r q̇, θ̈ = K_r q̈ and τˡ = K_r⁻¹ τ,
so that (4.4) reads M_eq(q) q̈ + C q̇ + g + B_eq q̇ − τᵉ = K_eq i with
M_eq = M + K_r² J_m, B_eq = K_r² B_m and K_eq = K_τ K_r (all diagonal, one entry a joint).

Units: revolute joints in rad, N·m; prismatic joints in m, N (their gear ratio, e.g. of a
ball screw, in rad/m); currents in A. Nothing here imports pydrake.systems.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike


@dataclass(frozen=True)
class DriveParameters:
    """The drives of n joints, one entry a joint (float64 arrays of shape (n,)).

    gear_ratio K_r [-] (rad/m for a prismatic joint); rotor_inertia J_m [kg·m²] on the
    motor side; torque_constant K_τ [N·m/A]; motor_damping B_m [N·m·s/rad] on the motor
    side; current_limit [A], the largest current the drive delivers.
    """

    gear_ratio: np.ndarray
    rotor_inertia: np.ndarray
    torque_constant: np.ndarray
    motor_damping: np.ndarray
    current_limit: np.ndarray
    num_joints: int = field(init=False)

    def __post_init__(self) -> None:
        n = np.size(self.gear_ratio)
        for name in ("gear_ratio", "rotor_inertia", "torque_constant", "motor_damping",
                     "current_limit"):
            value = np.asarray(getattr(self, name), dtype=np.float64).reshape(-1)
            if value.shape != (n,) or not np.isfinite(value).all():
                raise ValueError(f"DriveParameters.{name}: expected {n} finite values, "
                                 f"got {getattr(self, name)!r}")
            object.__setattr__(self, name, value)
        for name in ("gear_ratio", "torque_constant", "current_limit"):
            if (getattr(self, name) <= 0).any():
                raise ValueError(f"DriveParameters.{name}: expected positive values, "
                                 f"got {getattr(self, name)}")
        object.__setattr__(self, "num_joints", n)

    @property
    def reflected_inertia(self) -> np.ndarray:
        """K_r² J_m [kg·m²] (kg for a prismatic joint), added to the mass matrix diagonal."""
        return self.gear_ratio**2 * self.rotor_inertia

    @property
    def joint_damping(self) -> np.ndarray:
        """B_eq = K_r² B_m [N·m·s/rad] seen at the joint."""
        return self.gear_ratio**2 * self.motor_damping

    @property
    def current_to_torque(self) -> np.ndarray:
        """K_eq = K_τ K_r [N·m/A]: joint torque per ampere of motor current."""
        return self.torque_constant * self.gear_ratio

    @property
    def torque_limit(self) -> np.ndarray:
        """K_eq times the current limit [N·m]: the largest joint torque of the drive."""
        return self.current_to_torque * self.current_limit

    def without_rotor(self) -> DriveParameters:
        """The same gear and motor constants with J_m = B_m = 0 (an ideal torque source)."""
        zeros = np.zeros(self.num_joints)
        return DriveParameters(self.gear_ratio, zeros, self.torque_constant, zeros,
                               self.current_limit)


def motor_current(drive: DriveParameters, tau: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> np.ndarray:
    """Motor current i [A] that delivers the joint torque `tau` [N·m] at q̇, q̈ (4.3).

    i = K_eq⁻¹ (τ + K_r² J_m q̈ + K_r² B_m q̇); arrays of shape (..., n).
    """
    tau, qd, qdd = (_joint_array(drive, name, x) for name, x in
                    (("tau", tau), ("qd", qd), ("qdd", qdd)))
    return (tau + drive.reflected_inertia * qdd + drive.joint_damping * qd) / drive.current_to_torque


def joint_torque(drive: DriveParameters, current: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> np.ndarray:
    """Joint torque τ [N·m] the drive delivers to the link with current `current` [A] (4.3).

    τ = K_eq i − K_r² J_m q̈ − K_r² B_m q̇; arrays of shape (..., n). Inverse of motor_current.
    """
    current, qd, qdd = (_joint_array(drive, name, x) for name, x in
                        (("current", current), ("qd", qd), ("qdd", qdd)))
    return drive.current_to_torque * current - drive.reflected_inertia * qdd - drive.joint_damping * qd


def _joint_array(drive: DriveParameters, name: str, value: ArrayLike) -> np.ndarray:
    array = np.asarray(value, dtype=np.float64)
    if array.shape[-1:] != (drive.num_joints,):
        raise ValueError(f"{name}: expected a last dimension of {drive.num_joints} joints, "
                         f"got shape {array.shape}")
    return array


# UR10 (CB3): harmonic drives of ratio 101 on every joint. Torque limits 330, 330, 150,
# 54, 54, 54 N·m as published; the motor constants are plausible values, not data sheet
# figures: K_τ 0.125 N·m/A (size-4/3 joints) and 0.0922 N·m/A (wrists), rotor inertias of
# 1.2e-4, 1.2e-4, 6e-5, 2.5e-5 kg·m² (reflected: 1.22, 1.22, 0.61, 0.26 kg·m²).
_UR10_TORQUE_LIMIT = np.array([330.0, 330.0, 150.0, 54.0, 54.0, 54.0])
_UR10_TORQUE_CONSTANT = np.array([0.125, 0.125, 0.125, 0.0922, 0.0922, 0.0922])
UR10_DRIVE = DriveParameters(
    gear_ratio=np.full(6, 101.0),
    rotor_inertia=np.array([1.2e-4, 1.2e-4, 6.0e-5, 2.5e-5, 2.5e-5, 2.5e-5]),
    torque_constant=_UR10_TORQUE_CONSTANT,
    motor_damping=np.array([1.0e-4, 1.0e-4, 6.0e-5, 3.0e-5, 3.0e-5, 3.0e-5]),
    current_limit=_UR10_TORQUE_LIMIT / (_UR10_TORQUE_CONSTANT * 101.0),
)

# SCARA (AdeptOne-like): direct-drive joints 1 and 2, a ball screw of 20 mm lead on the
# prismatic joint 3 (K_r = 2π / 0.02 rad/m), a 50:1 gear on joint 4. Plausible values.
SCARA_DRIVE = DriveParameters(
    gear_ratio=np.array([1.0, 1.0, 2.0 * np.pi / 0.02, 50.0]),
    rotor_inertia=np.array([0.05, 0.02, 3.0e-5, 2.0e-5]),
    torque_constant=np.array([4.0, 2.0, 0.1, 0.1]),
    motor_damping=np.array([0.5, 0.2, 1.0e-4, 1.0e-4]),
    current_limit=np.array([50.0, 50.0, 10.0, 10.0]),
)

# Cart-pole: no drive model; the "current" is the cart force in N (K_eq = 1 N/A), and the
# limit is PILCO's 10 N.
CARTPOLE_DRIVE = DriveParameters(
    gear_ratio=np.ones(1), rotor_inertia=np.zeros(1), torque_constant=np.ones(1),
    motor_damping=np.zeros(1), current_limit=np.array([10.0]),
)

# Motor frames of `drive_for_efforts` (revolute joints, harmonic drive 101:1): the rated joint
# torque [N·m] and the frame's torque constant K_τ [N·m/A], rotor inertia J_m [kg·m²] and
# damping B_m [N·m·s/rad], the UR10's own joint sizes; a joint takes the smallest frame
# that delivers its effort limit (beyond the largest, J_m and B_m grow with the effort;
# below the smallest, they shrink with it).
REVOLUTE_GEAR_RATIO = 101.0
_REVOLUTE_FRAMES = ((54.0, 0.0922, 2.5e-5, 3.0e-5), (150.0, 0.125, 6.0e-5, 6.0e-5),
                    (330.0, 0.125, 1.2e-4, 1.0e-4))
# Prismatic joints: a ball screw of 20 mm lead (K_r = 2π / 0.02 rad/m), the SCARA's axis
# motor (K_τ 0.1 N·m/A, J_m 3e-5 kg·m², B_m 1e-4 N·m·s/rad) rated 200 N, J_m and B_m
# scaled with the effort.
PRISMATIC_GEAR_RATIO = 2.0 * np.pi / 0.02
_PRISMATIC_FRAME = (200.0, 0.1, 3.0e-5, 1.0e-4)


def drive_for_efforts(effort_limits: ArrayLike, prismatic: ArrayLike) -> DriveParameters:
    """A drive for joints of effort limits (n,) [N·m, N for prismatic joints] from the
    motor frames above; `prismatic` (n,) bool. The current limit is the effort limit over
    K_eq = K_τ K_r, so that the drive's torque limit is the effort limit."""
    effort = np.asarray(effort_limits, dtype=np.float64).reshape(-1)
    prismatic = np.asarray(prismatic, dtype=bool).reshape(-1)
    if prismatic.shape != effort.shape or not (np.isfinite(effort) & (effort > 0)).all():
        raise ValueError(f"effort_limits: expected {prismatic.size} finite values > 0 (one a "
                         f"joint), got {effort.tolist()}")
    rows = [_frame(e, p) for e, p in zip(effort, prismatic)]
    ratio, k_tau, inertia, damping = (np.array(column) for column in zip(*rows))
    return DriveParameters(gear_ratio=ratio, rotor_inertia=inertia, torque_constant=k_tau,
                           motor_damping=damping, current_limit=effort / (k_tau * ratio))


def _frame(effort: float, prismatic: bool) -> tuple[float, float, float, float]:
    """(K_r, K_τ, J_m, B_m) of the motor frame for one joint of `effort`."""
    if prismatic:
        rated, k_tau, inertia, damping = _PRISMATIC_FRAME
        return PRISMATIC_GEAR_RATIO, k_tau, inertia * effort / rated, damping * effort / rated
    for rated, k_tau, inertia, damping in _REVOLUTE_FRAMES:
        if effort <= rated:
            scale = min(effort / _REVOLUTE_FRAMES[0][0], 1.0)
            return REVOLUTE_GEAR_RATIO, k_tau, inertia * scale, damping * scale
    scale = effort / rated
    return REVOLUTE_GEAR_RATIO, k_tau, inertia * scale, damping * scale
