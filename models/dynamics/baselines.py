"""Baselines of §3.4 that are not GPs: the Fisherian estimator (FE) and the neural network.

FE: least squares on the nominal regressor, ŵ = argmin ‖Φ^d(X) w − τ‖² over all joints
(the minimum-norm solution, so unidentifiable combinations of parameters stay at 0).
NN: a fully connected network [q, q̇, q̈] → τ with two hidden layers of sigmoids (400
units; 600 for the UR10), trained by Adam on the MSE of standardised inputs and outputs.
"""

from __future__ import annotations

import torch
from torch import nn

from robogp.models.arrays import DEFAULT_DTYPE
from robogp.models.dynamics.base import InverseDynamicsEstimator
from robogp.models.dynamics.joint_terms import regressor_matrix
from robogp.models.dynamics.regressor import RigidBodyRegressor


class FEInverseDynamics(InverseDynamicsEstimator):
    """Least squares on Φ^d of the nominal model; learned state ``weights_`` (P,).
    joint_terms: Φ^d extended by `with_joint_terms` (P + 3n weights)."""

    def __init__(self, regressor: RigidBodyRegressor, *, joint_terms: bool = False):
        self.regressor = regressor
        self.num_joints = regressor.num_joints
        self.joint_terms = bool(joint_terms)

    def _fit(self, q: torch.Tensor, qd: torch.Tensor, qdd: torch.Tensor, tau: torch.Tensor) -> None:
        phi = self._phi(q, qd, qdd)
        solution = torch.linalg.lstsq(phi.reshape(-1, phi.shape[-1]), tau.reshape(-1, 1),
                                      driver="gelsd")
        self.weights_ = solution.solution[:, 0]

    def _predict(self, q: torch.Tensor, qd: torch.Tensor, qdd: torch.Tensor) -> torch.Tensor:
        return self._phi(q, qd, qdd) @ self.weights_

    def _phi(self, q: torch.Tensor, qd: torch.Tensor, qdd: torch.Tensor) -> torch.Tensor:
        return regressor_matrix(self.regressor, q, qd, qdd, self.joint_terms)


class NNInverseDynamics(InverseDynamicsEstimator):
    """Two hidden sigmoid layers of `hidden` units; `epochs` passes of Adam (rate `lr`)
    over shuffled mini-batches of `batch_size`; initial weights and batches from `seed`."""

    def __init__(self, num_joints: int, *, hidden: int = 400, epochs: int = 300,
                 batch_size: int = 64, lr: float = 1e-3, seed: int = 0):
        self.num_joints, self.hidden, self.epochs = int(num_joints), int(hidden), int(epochs)
        self.batch_size, self.lr, self.seed = int(batch_size), float(lr), int(seed)

    def _fit(self, q: torch.Tensor, qd: torch.Tensor, qdd: torch.Tensor, tau: torch.Tensor) -> None:
        x = torch.cat([q, qd, qdd], dim=1)
        self.x_mean_, self.x_std_ = x.mean(0), x.std(0).clamp_min(1e-9)
        self.y_mean_, self.y_std_ = tau.mean(0), tau.std(0).clamp_min(1e-9)
        inputs, targets = (x - self.x_mean_) / self.x_std_, (tau - self.y_mean_) / self.y_std_
        generator = torch.Generator().manual_seed(self.seed)
        self.network_ = _network(x.shape[1], self.hidden, self.num_joints, generator)
        solver = torch.optim.Adam(self.network_.parameters(), lr=self.lr)
        for _ in range(self.epochs):
            order = torch.randperm(inputs.shape[0], generator=generator)
            for batch in torch.split(order, self.batch_size):
                solver.zero_grad()
                loss = ((self.network_(inputs[batch]) - targets[batch]) ** 2).mean()
                loss.backward()
                solver.step()

    def _predict(self, q: torch.Tensor, qd: torch.Tensor, qdd: torch.Tensor) -> torch.Tensor:
        x = (torch.cat([q, qd, qdd], dim=1) - self.x_mean_) / self.x_std_
        return self.network_(x) * self.y_std_ + self.y_mean_


def _network(inputs: int, hidden: int, outputs: int, generator: torch.Generator) -> nn.Sequential:
    """inputs → hidden → hidden → outputs, sigmoid hidden units, Glorot-uniform weights."""
    layers = [nn.Linear(inputs, hidden), nn.Sigmoid(), nn.Linear(hidden, hidden), nn.Sigmoid(),
              nn.Linear(hidden, outputs)]
    network = nn.Sequential(*layers).to(DEFAULT_DTYPE)
    with torch.no_grad():
        for layer in network:
            if isinstance(layer, nn.Linear):
                bound = (6.0 / (layer.in_features + layer.out_features)) ** 0.5
                layer.weight.uniform_(-bound, bound, generator=generator)
                layer.bias.zero_()
    return network
