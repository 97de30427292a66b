"""Hyperparameter optimisers: L-BFGS-B (scipy) with box bounds on the raw parameters,
and Adam (torch). Both minimise a torch loss of a list of parameters in place."""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
import torch
from scipy.optimize import minimize
from torch import nn
from torch.nn.utils import parameters_to_vector, vector_to_parameters

RAW_BOUND = 25.0  # |log value| ≤ 25: positive hyperparameters stay in [1e-11, 7e10]

Loss = Callable[[], torch.Tensor]


def minimise_lbfgs(loss: Loss, parameters: list[nn.Parameter], names: list[str], max_iter: int) -> float:
    """L-BFGS-B on `loss`; ``raw_*`` parameters are bounded by ±RAW_BOUND (log space).

    A point where the loss cannot be evaluated (a non positive definite kernel matrix,
    an overflow) counts as +inf, so the line search steps back. The parameters end at
    the best point seen; returns its loss.
    """
    best = {"value": math.inf, "x": parameters_to_vector(parameters).detach().clone()}
    template = best["x"]

    def objective(x: np.ndarray) -> tuple[float, np.ndarray]:
        vector_to_parameters(torch.as_tensor(x, dtype=template.dtype, device=template.device), parameters)
        for parameter in parameters:
            parameter.grad = None
        try:
            value = loss()
            value.backward()
        except ValueError:
            return math.inf, np.zeros_like(x)
        value = float(value.detach())
        gradient = parameters_to_vector([p.grad if p.grad is not None else torch.zeros_like(p)
                                         for p in parameters]).detach().cpu().numpy()
        if not (math.isfinite(value) and np.isfinite(gradient).all()):
            return math.inf, np.zeros_like(x)
        if value < best["value"]:
            best["value"], best["x"] = value, torch.as_tensor(x, dtype=template.dtype).clone()
        return value, gradient

    minimize(objective, template.cpu().numpy(), jac=True, method="L-BFGS-B", bounds=_bounds(parameters, names),
             options={"maxiter": max_iter, "ftol": 1e-10, "gtol": 1e-6})
    vector_to_parameters(best["x"].to(template.device), parameters)
    return best["value"]


def minimise_adam(loss: Loss, parameters: list[nn.Parameter], max_iter: int, lr: float) -> float:
    """`max_iter` Adam steps of rate `lr`; returns the final loss."""
    solver = torch.optim.Adam(parameters, lr=lr)
    for _ in range(max_iter):
        solver.zero_grad()
        value = loss()
        value.backward()
        solver.step()
        with torch.no_grad():
            for parameter in parameters:
                parameter.clamp_(-RAW_BOUND, RAW_BOUND)
    with torch.no_grad():
        return float(loss())


def _bounds(parameters: list[nn.Parameter], names: list[str]) -> list[tuple[float | None, float | None]]:
    bounds = []
    for parameter, name in zip(parameters, names):
        bound = (-RAW_BOUND, RAW_BOUND) if name.rsplit(".", 1)[-1].startswith("raw_") else (None, None)
        bounds.extend([bound] * parameter.numel())
    return bounds
