"""The RBF-network policy of thesis §5.5.1: u_j = u_max,j tanh(π_θ,j(φ(x))).

π_θ,j(φ) = Σ_i w_ij exp(−½ ‖(φ − c_i) / ℓ‖²) on the features φ(x) of `StateSpace.features`
(positions, as cos and sin where they wrap, then velocities), with `units` centres c_i,
one lengthscale ℓ_d per feature shared by the units, and weights w_ij for each of the m
inputs, each squashed to its own limit.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import torch
from numpy.typing import ArrayLike
from torch import nn

from robogp.models.arrays import DEFAULT_DTYPE
from robogp.models.mcpilco.space import StateSpace

POLICY_FORMAT = 2
PRETRAINED_DIRECTORY = Path(__file__).resolve().parent / "pretrained"
# The centres start uniform in ±span per feature (about the range a trial of random inputs
# visits); the initial lengthscales are half the spans, so the initial policy varies over
# the state space. Weights of std 1 give initial inputs of a few tenths of the limit that
# change sign with the state: the particles move, and the cost has a gradient from the
# first step.
INITIAL_LENGTHSCALE_FRACTION = 0.5
INITIAL_WEIGHT_STD = 1.0


class RBFPolicy(nn.Module):
    """u = input_limit · tanh(Σ_i w_i exp(−½‖(φ(x) − c_i)/ℓ‖²)) (..., m), batched over states.

    space: the state layout; units: RBF centres (100 in the thesis); input_limit: (m)
    [N or N·m]; state_span: (2n) half-widths of the box the centres start in, per state
    (a wrapping position's entry is not used: its cos and sin span 1); seed: of the initial
    centres (uniform in the box) and weights (normal, std INITIAL_WEIGHT_STD); lengthscales
    start at INITIAL_LENGTHSCALE_FRACTION of the spans.
    """

    def __init__(self, space: StateSpace, units: int = 100, input_limit: Sequence[float] = (10.0,),
                 state_span: Sequence[float] | None = None, seed: int = 0):
        super().__init__()
        if int(units) != units or units < 1:
            raise ValueError(f"units: expected a positive integer, got {units!r}")
        limit = space.check_vector(np.atleast_1d(input_limit), "input_limit", space.inputs)
        if not (limit > 0).all():
            raise ValueError(f"input_limit: expected values > 0, got {limit.tolist()}")
        span = np.ones(space.state_dim) if state_span is None else state_span
        self.space, self.units = space, int(units)
        self.input_limit = tuple(float(v) for v in limit)
        self.state_span = tuple(float(v) for v in space.check_vector(span, "state_span", space.state_dim))
        self.register_buffer("_limit", torch.tensor(limit, dtype=DEFAULT_DTYPE), persistent=False)
        self._spans = torch.tensor(space.feature_spans(self.state_span), dtype=DEFAULT_DTYPE)
        features = space.feature_dim
        self.centers = nn.Parameter(torch.zeros(self.units, features, dtype=DEFAULT_DTYPE))
        self.raw_lengthscales = nn.Parameter(torch.zeros(features, dtype=DEFAULT_DTYPE))
        self.weights = nn.Parameter(torch.zeros(self.units, space.inputs, dtype=DEFAULT_DTYPE))
        self.reset_parameters(torch.Generator().manual_seed(int(seed)))

    @property
    def state_dim(self) -> int:
        return self.space.state_dim

    @property
    def input_dim(self) -> int:
        return self.space.inputs

    def reset_parameters(self, generator: torch.Generator) -> None:
        """Draws fresh centres and weights from `generator`; lengthscales back to their start."""
        with torch.no_grad():
            uniform = torch.rand(*self.centers.shape, generator=generator, dtype=DEFAULT_DTYPE)
            self.centers.copy_(self._spans * (2.0 * uniform - 1.0))
            self.raw_lengthscales.copy_(torch.log(INITIAL_LENGTHSCALE_FRACTION * self._spans))
            self.weights.copy_(INITIAL_WEIGHT_STD * torch.randn(*self.weights.shape, generator=generator,
                                                                dtype=DEFAULT_DTYPE))

    @property
    def lengthscales(self) -> torch.Tensor:
        return torch.exp(self.raw_lengthscales)

    def forward(self, states: torch.Tensor, weight_mask: torch.Tensor | None = None) -> torch.Tensor:
        """Inputs (..., m) for states (..., 2n); `weight_mask` (units,) scales each unit's
        weights (policy dropout: a Bernoulli mask divided by the keep probability)."""
        return self.on_features(weight_mask)(self.space.features(states))

    def on_features(self, weight_mask: torch.Tensor | None = None) -> "PolicyOnFeatures":
        """The policy as a function of the features φ(x), its state-free terms computed
        once (a rollout calls it at every step); differentiable w.r.t. the parameters."""
        lengthscales = self.lengthscales
        centers = self.centers / lengthscales
        weights = self.weights if weight_mask is None else self.weights * weight_mask[:, None]
        return PolicyOnFeatures(lengthscales, centers, (centers ** 2).sum(-1), weights, self._limit)

    def action(self, state: ArrayLike) -> np.ndarray:
        """The inputs (m,) at one state (2n,) (numpy-friendly, no gradient)."""
        x = np.array(state, dtype=np.float64)
        if x.shape != (self.state_dim,):
            raise ValueError(f"state: expected shape ({self.state_dim},) [positions, velocities], "
                             f"got {x.shape}")
        if not np.isfinite(x).all():
            raise ValueError(f"state: expected finite values, got {x.tolist()}")
        with torch.no_grad():
            return self(torch.as_tensor(x, dtype=DEFAULT_DTYPE, device=self.weights.device)).cpu().numpy()

    def save(self, path: str | Path, metadata: dict[str, Any] | None = None) -> Path:
        """Writes the parameters to `path` (a ``.pt`` of tensors) and, beside it, ``.json``
        metadata: format, wraps, inputs, units, input_limit, state_span and `metadata`
        (e.g. where the policy came from). Returns the ``.json`` path. `RBFPolicy.load`
        reads both back."""
        path = Path(path)
        meta = {"format": POLICY_FORMAT, "wraps": list(self.space.wraps), "inputs": self.space.inputs,
                "units": self.units, "input_limit": list(self.input_limit),
                "state_span": list(self.state_span), **(metadata or {})}
        torch.save({name: value.detach().cpu() for name, value in self.state_dict().items()}, path)
        meta_path = path.with_suffix(".json")
        meta_path.write_text(json.dumps(meta, indent=2) + "\n")
        return meta_path

    @classmethod
    def load(cls, path: str | Path, device: torch.device | str | None = None) -> "RBFPolicy":
        """The policy `save` wrote to `path` (tensors read with weights_only=True)."""
        path = Path(path)
        meta = read_policy_metadata(path)
        policy = cls(StateSpace(tuple(meta["wraps"]), meta["inputs"]), meta["units"],
                     meta["input_limit"], meta["state_span"])
        policy.load_state_dict(torch.load(path, weights_only=True, map_location="cpu"))
        return policy.to(device) if device is not None else policy


@dataclass(frozen=True)
class PolicyOnFeatures:
    """u = limit · tanh(Σ_i w_i exp(−½‖(φ − c_i)/ℓ‖²)) (..., m) of features φ (..., F), with
    lengthscales ℓ (F), scaled centres c_i/ℓ (units, F), their squared norms (units),
    weights w (units, m) and the limits (m)."""

    lengthscales: torch.Tensor
    scaled_centers: torch.Tensor
    center_norms: torch.Tensor
    weights: torch.Tensor
    limit: torch.Tensor

    def __call__(self, features: torch.Tensor) -> torch.Tensor:
        phi = features / self.lengthscales
        squared = ((phi ** 2).sum(-1, keepdim=True) + self.center_norms
                   - 2.0 * phi @ self.scaled_centers.T)             # ‖(φ − c_i)/ℓ‖², (..., units)
        return self.limit * torch.tanh(torch.exp(-0.5 * squared.clamp_min(0.0)) @ self.weights)


def read_policy_metadata(path: str | Path) -> dict[str, Any]:
    """The JSON metadata written by `RBFPolicy.save` beside the ``.pt`` file `path`."""
    path = Path(path)
    meta_path = path.with_suffix(".json")
    for required in (path, meta_path):
        if not required.is_file():
            raise FileNotFoundError(f"policy: expected {required} (written by RBFPolicy.save), "
                                    f"it does not exist")
    meta = json.loads(meta_path.read_text())
    if meta.get("format") != POLICY_FORMAT:
        raise ValueError(f"{meta_path}: expected policy format {POLICY_FORMAT}, "
                         f"got {meta.get('format')!r}")
    return meta


def pretrained_policy_path(name: str = "cartpole_swingup") -> Path:
    """The ``.pt`` of a policy shipped with robogp (``pretrained/NAME.pt`` + ``.json``)."""
    path = PRETRAINED_DIRECTORY / f"{name}.pt"
    if not path.is_file():
        shipped = sorted(p.stem for p in PRETRAINED_DIRECTORY.glob("*.pt"))
        raise ValueError(f"name: expected one of the shipped policies {shipped}, got {name!r}")
    return path
