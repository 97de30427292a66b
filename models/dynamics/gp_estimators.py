"""GP estimators of inverse dynamics (§3.2-3.3), one GP per joint.

GIP (3.11) on x̄ = `gip_features`; RBF (non-parametric) on x = [q, q̇, q̈]; PP (3.6), the
linear kernel φ_iᵀ Σ_w φ_i' on row i of the nominal regressor Φ^d with w̄ = 0 and
diagonal Σ_w; SP (3.7), PP plus an RBF on x. Each joint's torque is centred and divided
by its standard deviation for training. Hyperparameters by L-BFGS-B on the marginal
likelihood, optionally on `train_samples` evenly spaced samples (the posterior then
conditions on all). Prediction: the posterior mean, O(N) per query.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import torch

from robogp.models.dynamics.base import InverseDynamicsEstimator
from robogp.models.dynamics.gip import ProductMPKMean, check_joint_types, gip_features, gip_kernel
from robogp.models.dynamics.regressor import RigidBodyRegressor
from robogp.models.gp import ExactGP
from robogp.models.kernels import RBF, Kernel, Linear


class GPInverseDynamics(InverseDynamicsEstimator):
    """Shared fit/predict of the GP estimators. Subclasses give `_designs` (one input
    matrix shared by every joint, or one per joint) and `_kernel` (its prior)."""

    def __init__(self, num_joints: int, *, noise_std: float = 0.05, max_iter: int = 200,
                 restarts: int = 0, train_samples: int | None = None, seed: int = 0):
        self.num_joints = int(num_joints)
        self.noise_std, self.max_iter, self.restarts = noise_std, max_iter, restarts
        self.train_samples, self.seed = train_samples, seed

    def _designs(self, q, qd, qdd) -> list[torch.Tensor]:
        raise NotImplementedError

    def _kernel(self, design: torch.Tensor) -> Kernel:
        raise NotImplementedError

    def _fit(self, q, qd, qdd, tau):
        self.offset_, self.scale_ = tau.mean(dim=0), tau.std(dim=0).clamp_min(1e-12)
        targets = (tau - self.offset_) / self.scale_
        designs = self._designs(q, qd, qdd)
        columns = [targets] if len(designs) == 1 else [targets[:, j] for j in range(self.num_joints)]
        self.gps_ = [self._fit_one(x, y) for x, y in zip(designs, columns)]

    def _fit_one(self, x: torch.Tensor, y: torch.Tensor) -> ExactGP:
        rows = _even_subset(x.shape[0], self.train_samples)
        gp = ExactGP(self._kernel(x[rows]), noise_std=self.noise_std).fit(
            x[rows], y[rows], restarts=self.restarts, seed=self.seed, max_iter=self.max_iter)
        return gp if rows.numel() == x.shape[0] else gp.condition_on(x, y)

    def _predict(self, q, qd, qdd):
        designs = self._designs(q, qd, qdd)
        means = [gp.predict(x, return_var=False) for gp, x in zip(self.gps_, designs)]
        mean = means[0] if len(means) == 1 else torch.stack(means, dim=1)
        return mean * self.scale_ + self.offset_


class GIPInverseDynamics(GPInverseDynamics):
    """GIP estimator (3.11) from the joint types alone ("revolute" | "prismatic")."""

    def __init__(self, joint_types: Sequence[str], **options):
        self.joint_types = check_joint_types(joint_types)
        super().__init__(len(self.joint_types), **options)

    def _designs(self, q, qd, qdd):
        return [gip_features(q, qd, qdd, self.joint_types)]

    def _fit(self, q, qd, qdd, tau):
        super()._fit(q, qd, qdd, tau)
        self._mean = ProductMPKMean(self.gps_[0])
        self._scale, self._offset = self.scale_.numpy(), self.offset_.numpy()

    def predict_torque(self, x, a) -> np.ndarray:
        """The torque (n,) at one sample, x = [q, q̇] (2n,), a = q̈ (n,), by the numpy
        posterior mean (`ProductMPKMean`); equals `predict` on that row."""
        n = self.num_joints
        x, a = np.asarray(x, dtype=np.float64), np.asarray(a, dtype=np.float64)
        if not getattr(self, "fitted_", False) or x.shape != (2 * n,) or a.shape != (n,):
            return super().predict_torque(x, a)                  # raises the usual errors
        features = gip_features(x[None, :n], x[None, n:], a[None], self.joint_types)[0]
        return self._mean(features) * self._scale + self._offset

    def _kernel(self, design):
        n = self.num_joints
        width = n * (n + 1) // 2 + n
        power = (design[:, -width:] ** 2).mean(dim=0).clamp_min(1e-12)
        increments = torch.cat([torch.ones(1, dtype=design.dtype), 1.0 / (width * power)])
        return gip_kernel(self.joint_types, dynamics_increments=increments[None, :])


class RBFInverseDynamics(GPInverseDynamics):
    """Non-parametric estimator: an ARD RBF on [q, q̇, q̈], lengthscales starting at the
    inputs' standard deviations."""

    def _designs(self, q, qd, qdd):
        return [torch.cat([q, qd, qdd], dim=1)]

    def _kernel(self, design):
        return RBF(design.shape[1], lengthscales=_spread(design))


class PPInverseDynamics(GPInverseDynamics):
    """Parametric-prior estimator (3.6) on the nominal model's regressor Φ^d."""

    def __init__(self, regressor: RigidBodyRegressor, **options):
        self.regressor = regressor
        super().__init__(regressor.num_joints, **options)

    def _designs(self, q, qd, qdd):
        phi = torch.as_tensor(self.regressor(q.numpy(), qd.numpy(), qdd.numpy()), dtype=q.dtype)
        return [self._joint_design(q, qd, qdd, phi[:, j]) for j in range(self.num_joints)]

    def _joint_design(self, q, qd, qdd, phi_j):
        return phi_j

    def _kernel(self, design):
        return _parametric_kernel(design, active=None)


class SPInverseDynamics(PPInverseDynamics):
    """Semi-parametric estimator (3.7): PP's linear kernel plus an RBF on [q, q̇, q̈]."""

    def _joint_design(self, q, qd, qdd, phi_j):
        return torch.cat([q, qd, qdd, phi_j], dim=1)

    def _kernel(self, design):
        width = 3 * self.num_joints
        columns = list(range(width, design.shape[1]))
        rbf = RBF(width, lengthscales=_spread(design[:, :width]), variance=0.1,
                  active=list(range(width)))
        return _parametric_kernel(design[:, width:], active=columns) + rbf


def _parametric_kernel(phi: torch.Tensor, active) -> Linear:
    """φᵀ Σ_w φ' with Σ_w starting where every feature adds about 1/F to the prior variance."""
    power = (phi ** 2).mean(dim=0).clamp_min(1e-8)
    return Linear(phi.shape[1], variances=1.0 / (phi.shape[1] * power), active=active)


def _spread(x: torch.Tensor) -> torch.Tensor:
    return x.std(dim=0).clamp_min(1e-3)


def _even_subset(count: int, size: int | None) -> torch.Tensor:
    """`size` indices evenly spaced over range(count) (all when size is None or ≥ count)."""
    if size is None or size >= count:
        return torch.arange(count)
    if size < 1:
        raise ValueError(f"train_samples: expected a positive number of samples, got {size}")
    return torch.as_tensor(np.linspace(0, count - 1, int(size)).round().astype(np.int64))
