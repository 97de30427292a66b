"""Φ^d(q, q̇, q̈) π for a few parameter rows π_k at one sample, by the recursive Newton–Euler
algorithm of a serial chain in compiled loops (numba), for a control-rate block.

Inverse dynamics is linear in the inertial parameters (3.2), so row i of Φ^d ŵ is joint i's
torque of the robot with parameters ŵ, which need not be physical (a negative or zero mass
is as good as any). The chain's kinematics come from the regressor's Drake plant once: for
joint j, the fixed pose X_PF of its frame F on the parent body P (composed with P's pose
when P is welded to the world), the pose X_BM of its frame M on the child body B, and its
axis â in F (= M at q = 0). Bodies' spatial vectors are in their own frame B about Bo,
[angular; linear] (Featherstone's notation); gravity is the base's acceleration −g, so
τ = M q̈ + C q̇ − τ_g as `RigidBodyRegressor`. Per sample the velocities and accelerations
of the bodies are computed once, then, for each row k, the bodies' wrenches
f_B = I_B(π_k) a_B + v_B ×* I_B(π_k) v_B and the backward pass τ_j = S_jᵀ f_j: about
300 + 250 K multiply-adds for a 6-joint arm, no Drake call.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import ArrayLike

from robogp.models.dynamics.regressor import PARAMETERS_PER_BODY, RigidBodyRegressor

REVOLUTE, PRISMATIC = 0, 1


class ChainInverseDynamics:
    """τ_k(q, q̇, q̈) = Φ^d(q, q̇, q̈) π_k [N·m] for the K rows of `parameters` (K, P), in the
    parameter layout of `regressor` (a serial chain of 1-dof revolute or prismatic joints,
    one moving body a joint)."""

    def __init__(self, regressor: RigidBodyRegressor, parameters: ArrayLike):
        parameters = np.atleast_2d(np.asarray(parameters, dtype=np.float64))
        if parameters.shape[1] != regressor.num_parameters or not np.isfinite(parameters).all():
            raise ValueError(f"parameters: expected finite rows of {regressor.num_parameters} "
                             f"inertial parameters, got shape {parameters.shape}")
        self.num_joints = regressor.num_joints
        self._chain = chain_of(regressor)
        self._theta = np.ascontiguousarray(
            parameters.reshape(parameters.shape[0], len(regressor.bodies), PARAMETERS_PER_BODY))
        n = self.num_joints
        self._work = np.zeros((9, n, 3))
        self._rotations = np.zeros((n + 2, 3, 3))
        self._torque = np.zeros((parameters.shape[0], n))

    def __call__(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """τ of every parameter row at one sample q, q̇, q̈ (n,) [rad or m, per s, per s²]:
        (K, n), a buffer that the next call overwrites."""
        chain_torques(*self._chain, self._theta, q, qd, qdd, self._rotations, self._work, self._torque)
        return self._torque

    def momentum_terms(self, q: np.ndarray, qd: np.ndarray, step: float, out: np.ndarray) -> np.ndarray:
        """[M q̇, Ṁ q̇, C q̇, g] (4, n) of the first parameter row at q, q̇ (n,), Ṁ q̇ by a
        central difference of step [s] (`momentum_terms`), written into out (4, n)."""
        momentum_terms(*self._chain, self._theta, q, qd, step, self._rotations, self._work, self._torque, out)
        return out


def chain_of(regressor: RigidBodyRegressor) -> tuple[np.ndarray, ...]:
    """(parents (n,), kinds (n,), axes â (n, 3), R_PF (n, 3, 3), p_PF (n, 3), R_MB (n, 3, 3),
    p_MB (n, 3), gravity g_W (3,)) of the regressor's chain: joint j moves body j
    (`regressor.bodies`) on its parent, body parents[j] or −1 for the world."""
    plant = regressor.plant
    context = plant.CreateDefaultContext()
    index = {body.index(): k for k, body in enumerate(regressor.bodies)}
    joints = {}
    for j in plant.GetJointIndices():
        joint = plant.get_joint(j)
        if joint.num_velocities() and joint.child_body().index() in index:
            joints[index[joint.child_body().index()]] = joint
    kinds = {"revolute": REVOLUTE, "prismatic": PRISMATIC}
    n = len(regressor.bodies)
    if sorted(joints) != list(range(n)) or any(joint.type_name() not in kinds for joint in joints.values()) \
            or any(joints[k].velocity_start() != k for k in range(n)):
        raise ValueError("ChainInverseDynamics: expected one 1-dof revolute or prismatic joint a "
                         "moving body, in the plant's velocity order")
    parents, kind, axes = np.full(n, -1, dtype=np.int64), np.zeros(n, dtype=np.int64), np.zeros((n, 3))
    R_PF, p_PF, R_MB, p_MB = np.zeros((n, 3, 3)), np.zeros((n, 3)), np.zeros((n, 3, 3)), np.zeros((n, 3))
    for k, joint in joints.items():
        X_PF = joint.frame_on_parent().GetFixedPoseInBodyFrame()
        parent = joint.parent_body()
        if parent.index() in index:
            parents[k] = index[parent.index()]
            if parents[k] >= k:
                raise ValueError("ChainInverseDynamics: expected every parent body before its child")
        else:                                                  # welded to the world
            X_PF = plant.EvalBodyPoseInWorld(context, parent) @ X_PF
        X_MB = joint.frame_on_child().GetFixedPoseInBodyFrame().inverse()
        kind[k] = kinds[joint.type_name()]
        axes[k] = joint.revolute_axis() if kind[k] == REVOLUTE else joint.translation_axis()
        R_PF[k], p_PF[k] = X_PF.rotation().matrix(), X_PF.translation()
        R_MB[k], p_MB[k] = X_MB.rotation().matrix(), X_MB.translation()
    return parents, kind, axes, R_PF, p_PF, R_MB, p_MB, plant.gravity_field().gravity_vector().copy()


@numba.njit(cache=True, inline="always")
def _cross(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float) -> tuple[float, float, float]:
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@numba.njit(cache=True, inline="always")
def _times(R: np.ndarray, v0: float, v1: float, v2: float) -> tuple[float, float, float]:
    """R v for R (3, 3)."""
    return (R[0, 0] * v0 + R[0, 1] * v1 + R[0, 2] * v2, R[1, 0] * v0 + R[1, 1] * v1 + R[1, 2] * v2,
            R[2, 0] * v0 + R[2, 1] * v1 + R[2, 2] * v2)


@numba.njit(cache=True, inline="always")
def _transposed_times(R: np.ndarray, v0: float, v1: float, v2: float) -> tuple[float, float, float]:
    """Rᵀ v for R (3, 3)."""
    return (R[0, 0] * v0 + R[1, 0] * v1 + R[2, 0] * v2, R[0, 1] * v0 + R[1, 1] * v1 + R[2, 1] * v2,
            R[0, 2] * v0 + R[1, 2] * v1 + R[2, 2] * v2)


@numba.njit(cache=True, inline="always")
def _product(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
    """out = A B for (3, 3) matrices."""
    for r in range(3):
        for c in range(3):
            out[r, c] = A[r, 0] * B[0, c] + A[r, 1] * B[1, c] + A[r, 2] * B[2, c]


@numba.njit(cache=True)
def chain_torques(parents: np.ndarray, kinds: np.ndarray, axes: np.ndarray, R_PF: np.ndarray, p_PF: np.ndarray,
                  R_MB: np.ndarray, p_MB: np.ndarray, gravity: np.ndarray, theta: np.ndarray, q: np.ndarray,
                  qd: np.ndarray, qdd: np.ndarray, rotations: np.ndarray, work: np.ndarray, torque: np.ndarray) -> None:
    """torque[k] = Φ^d(q, q̇, q̈) θ_k (module docstring); theta (K, n, 10) per body
    [m, m c (3), I_Bo (xx, yy, zz, xy, xz, yz)] about Bo in B. rotations (n + 2, 3, 3): R_PB
    of each body, then R_FM and R_FB; work (9, n, 3): p_PB, s_ω, s_v, ω, v, α, a and the
    wrench [n; f] of the backward pass."""
    n = q.shape[0]
    position, s_w, s_v, omega, velocity, alpha, accel = (work[0], work[1], work[2], work[3], work[4],
                                                         work[5], work[6])
    for j in range(n):
        # pose of B in P: R_PB = R_PF R_FM(q) R_MB, p_PB = p_PF + R_PF (p_FM(q) + R_FM(q) p_MB)
        a0, a1, a2 = axes[j, 0], axes[j, 1], axes[j, 2]
        R_FM, R_FB = rotations[n], rotations[n + 1]
        shift0, shift1, shift2 = 0.0, 0.0, 0.0
        if kinds[j] == REVOLUTE:
            c, s = np.cos(q[j]), np.sin(q[j])
            t = 1.0 - c
            R_FM[0, 0], R_FM[0, 1], R_FM[0, 2] = c + t * a0 * a0, t * a0 * a1 - s * a2, t * a0 * a2 + s * a1
            R_FM[1, 0], R_FM[1, 1], R_FM[1, 2] = t * a0 * a1 + s * a2, c + t * a1 * a1, t * a1 * a2 - s * a0
            R_FM[2, 0], R_FM[2, 1], R_FM[2, 2] = t * a0 * a2 - s * a1, t * a1 * a2 + s * a0, c + t * a2 * a2
        else:
            for r in range(3):
                for k in range(3):
                    R_FM[r, k] = 1.0 if r == k else 0.0
            shift0, shift1, shift2 = a0 * q[j], a1 * q[j], a2 * q[j]
        _product(R_FM, R_MB[j], R_FB)
        _product(R_PF[j], R_FB, rotations[j])
        m0, m1, m2 = _times(R_FM, p_MB[j, 0], p_MB[j, 1], p_MB[j, 2])
        d0, d1, d2 = _times(R_PF[j], shift0 + m0, shift1 + m1, shift2 + m2)
        position[j, 0], position[j, 1], position[j, 2] = p_PF[j, 0] + d0, p_PF[j, 1] + d1, p_PF[j, 2] + d2
        # motion subspace in B: revolute [R_BM â; p_BM × R_BM â], prismatic [0; R_BM â]
        u0, u1, u2 = _transposed_times(R_MB[j], a0, a1, a2)                  # R_BM â
        if kinds[j] == REVOLUTE:
            b0, b1, b2 = _transposed_times(R_MB[j], -p_MB[j, 0], -p_MB[j, 1], -p_MB[j, 2])   # p_BM
            s_w[j, 0], s_w[j, 1], s_w[j, 2] = u0, u1, u2
            s_v[j, 0], s_v[j, 1], s_v[j, 2] = _cross(b0, b1, b2, u0, u1, u2)
        else:
            s_w[j, 0], s_w[j, 1], s_w[j, 2] = 0.0, 0.0, 0.0
            s_v[j, 0], s_v[j, 1], s_v[j, 2] = u0, u1, u2
        # v_B = X_BP v_P + S q̇, a_B = X_BP a_P + S q̈ + v_B ×m S q̇ (the base: v = 0, a = [0; −g])
        if parents[j] < 0:
            w0, w1, w2, v0, v1, v2 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
            e0, e1, e2, f0, f1, f2 = 0.0, 0.0, 0.0, -gravity[0], -gravity[1], -gravity[2]
        else:
            i = parents[j]
            w0, w1, w2 = omega[i, 0], omega[i, 1], omega[i, 2]
            v0, v1, v2 = velocity[i, 0], velocity[i, 1], velocity[i, 2]
            e0, e1, e2 = alpha[i, 0], alpha[i, 1], alpha[i, 2]
            f0, f1, f2 = accel[i, 0], accel[i, 1], accel[i, 2]
        P = rotations[j]
        r0, r1, r2 = position[j, 0], position[j, 1], position[j, 2]
        x0, x1, x2 = _cross(w0, w1, w2, r0, r1, r2)
        w0, w1, w2 = _transposed_times(P, w0, w1, w2)
        v0, v1, v2 = _transposed_times(P, v0 + x0, v1 + x1, v2 + x2)
        x0, x1, x2 = _cross(e0, e1, e2, r0, r1, r2)
        e0, e1, e2 = _transposed_times(P, e0, e1, e2)
        f0, f1, f2 = _transposed_times(P, f0 + x0, f1 + x1, f2 + x2)
        qdj, qddj = qd[j], qdd[j]
        sw0, sw1, sw2, sv0, sv1, sv2 = s_w[j, 0], s_w[j, 1], s_w[j, 2], s_v[j, 0], s_v[j, 1], s_v[j, 2]
        w0, w1, w2 = w0 + sw0 * qdj, w1 + sw1 * qdj, w2 + sw2 * qdj
        v0, v1, v2 = v0 + sv0 * qdj, v1 + sv1 * qdj, v2 + sv2 * qdj
        c0, c1, c2 = _cross(w0, w1, w2, sw0 * qdj, sw1 * qdj, sw2 * qdj)
        g0, g1, g2 = _cross(w0, w1, w2, sv0 * qdj, sv1 * qdj, sv2 * qdj)
        h0, h1, h2 = _cross(v0, v1, v2, sw0 * qdj, sw1 * qdj, sw2 * qdj)
        omega[j, 0], omega[j, 1], omega[j, 2] = w0, w1, w2
        velocity[j, 0], velocity[j, 1], velocity[j, 2] = v0, v1, v2
        alpha[j, 0], alpha[j, 1], alpha[j, 2] = e0 + sw0 * qddj + c0, e1 + sw1 * qddj + c1, e2 + sw2 * qddj + c2
        accel[j, 0] = f0 + sv0 * qddj + g0 + h0
        accel[j, 1] = f1 + sv1 * qddj + g1 + h1
        accel[j, 2] = f2 + sv2 * qddj + g2 + h2
    moment, force = work[7], work[8]
    for k in range(theta.shape[0]):
        for j in range(n):
            _body_wrench(theta[k, j], omega[j], velocity[j], alpha[j], accel[j], moment[j], force[j])
        for j in range(n - 1, -1, -1):
            torque[k, j] = (s_w[j, 0] * moment[j, 0] + s_w[j, 1] * moment[j, 1] + s_w[j, 2] * moment[j, 2]
                            + s_v[j, 0] * force[j, 0] + s_v[j, 1] * force[j, 1] + s_v[j, 2] * force[j, 2])
            i = parents[j]
            if i >= 0:                      # f_P += X_BPᵀ f_B: [R_PB n + p_PB × R_PB f; R_PB f]
                P = rotations[j]
                y0, y1, y2 = _times(P, force[j, 0], force[j, 1], force[j, 2])
                z0, z1, z2 = _times(P, moment[j, 0], moment[j, 1], moment[j, 2])
                x0, x1, x2 = _cross(position[j, 0], position[j, 1], position[j, 2], y0, y1, y2)
                moment[i, 0] += z0 + x0
                moment[i, 1] += z1 + x1
                moment[i, 2] += z2 + x2
                force[i, 0] += y0
                force[i, 1] += y1
                force[i, 2] += y2


@numba.njit(cache=True, inline="always")
def _body_wrench(theta: np.ndarray, omega: np.ndarray, velocity: np.ndarray, alpha: np.ndarray, accel: np.ndarray,
                 moment: np.ndarray, force: np.ndarray) -> None:
    """[n; f] = I a + v ×* I v for I of theta [m, h = m c, I_Bo] (10,), v = [ω; v], a = [α; a]."""
    m, h0, h1, h2 = theta[0], theta[1], theta[2], theta[3]
    ixx, iyy, izz, ixy, ixz, iyz = theta[4], theta[5], theta[6], theta[7], theta[8], theta[9]
    w0, w1, w2, v0, v1, v2 = omega[0], omega[1], omega[2], velocity[0], velocity[1], velocity[2]
    e0, e1, e2, a0, a1, a2 = alpha[0], alpha[1], alpha[2], accel[0], accel[1], accel[2]
    # I a = [I_Bo α + h × a; m a − h × α], I v = [I_Bo ω + h × v; m v − h × ω]
    x0, x1, x2 = _cross(h0, h1, h2, a0, a1, a2)
    y0, y1, y2 = _cross(h0, h1, h2, e0, e1, e2)
    n0 = ixx * e0 + ixy * e1 + ixz * e2 + x0
    n1 = ixy * e0 + iyy * e1 + iyz * e2 + x1
    n2 = ixz * e0 + iyz * e1 + izz * e2 + x2
    f0, f1, f2 = m * a0 - y0, m * a1 - y1, m * a2 - y2
    x0, x1, x2 = _cross(h0, h1, h2, v0, v1, v2)
    y0, y1, y2 = _cross(h0, h1, h2, w0, w1, w2)
    l0 = ixx * w0 + ixy * w1 + ixz * w2 + x0
    l1 = ixy * w0 + iyy * w1 + iyz * w2 + x1
    l2 = ixz * w0 + iyz * w1 + izz * w2 + x2
    p0, p1, p2 = m * v0 - y0, m * v1 - y1, m * v2 - y2
    # v ×* [L; p] = [ω × L + v × p; ω × p]
    c0, c1, c2 = _cross(w0, w1, w2, l0, l1, l2)
    d0, d1, d2 = _cross(v0, v1, v2, p0, p1, p2)
    g0, g1, g2 = _cross(w0, w1, w2, p0, p1, p2)
    moment[0], moment[1], moment[2] = n0 + c0 + d0, n1 + c1 + d1, n2 + c2 + d2
    force[0], force[1], force[2] = f0 + g0, f1 + g1, f2 + g2


class ChainMomentumTerms:
    """The terms of a momentum observer of the chain of `regressor` with inertial
    `parameters` (P,): at one sample (q, q̇) (n,), [M q̇, Ṁ q̇, C q̇, g] (4, n) [N·m·s, N·m,
    N·m, N·m] — M q̇ and C q̇ by passes without gravity at (q, 0, q̇) and (q, q̇, 0), Ṁ q̇ the
    central difference (M(q + h q̇) − M(q − h q̇)) q̇ / 2h at step h [s], g at (q, 0, 0) —
    five Newton–Euler passes in one compiled call."""

    def __init__(self, regressor: RigidBodyRegressor, parameters: ArrayLike, step: float):
        self._dynamics = ChainInverseDynamics(regressor, np.asarray(parameters, dtype=np.float64).reshape(1, -1))
        self.num_joints, self.step = self._dynamics.num_joints, float(step)
        self._terms = np.zeros((4, self.num_joints))

    def __call__(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """[M q̇, Ṁ q̇, C q̇, g] (4, n) at q, q̇ (n,) float64: a buffer that the next call overwrites."""
        return self._dynamics.momentum_terms(q, qd, self.step, self._terms)


@numba.njit(cache=True)
def momentum_terms(parents: np.ndarray, kinds: np.ndarray, axes: np.ndarray, R_PF: np.ndarray, p_PF: np.ndarray,
                   R_MB: np.ndarray, p_MB: np.ndarray, gravity: np.ndarray, theta: np.ndarray, q: np.ndarray,
                   qd: np.ndarray, step: float, rotations: np.ndarray,
                   work: np.ndarray, torque: np.ndarray, out: np.ndarray) -> None:
    """out (4, n) = [M q̇, Ṁ q̇, C q̇, g] (`ChainMomentumTerms`) of parameter row 0 of theta."""
    chain = (parents, kinds, axes, R_PF, p_PF, R_MB, p_MB)
    zeros, still = np.zeros(q.shape[0]), np.zeros(3)
    chain_torques(*chain, still, theta, q, zeros, qd, rotations, work, torque)
    out[0] = torque[0]
    chain_torques(*chain, still, theta, q + step * qd, zeros, qd, rotations, work, torque)
    out[1] = torque[0]
    chain_torques(*chain, still, theta, q - step * qd, zeros, qd, rotations, work, torque)
    out[1] = (out[1] - torque[0]) / (2.0 * step)
    chain_torques(*chain, still, theta, q, qd, zeros, rotations, work, torque)
    out[2] = torque[0]
    chain_torques(*chain, gravity, theta, q, zeros, zeros, rotations, work, torque)
    out[3] = torque[0]
