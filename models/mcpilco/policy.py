"""The RBF-network policy of thesis §5.5.1: u = u_max tanh(π_θ(x_ext)).

π_θ(φ) = Σ_i w_i exp(−½ ‖(φ − c_i) / ℓ‖²) on φ = [q1, q̇1, q̇2, cos q2, sin q2], with
`units` centres c_i, one lengthscale ℓ_d per feature shared by the units, weights w_i.
States are [q1, q2, q̇1, q̇2] in m, rad, m/s, rad/s; the force is in N.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from robogp.models.arrays import DEFAULT_DTYPE

STATE_DIM = 4
POLICY_FORMAT = 1
PRETRAINED_DIRECTORY = Path(__file__).resolve().parent / "pretrained"
# Half-widths of the box the centres start in, per feature [m, m/s, rad/s, 1, 1], about
# the range a trial of random forces visits; the initial lengthscales are half of them, so
# the initial policy varies over the state space. Weights of std 1 give initial forces of a
# few newtons (std ≈ 3–6 N) that change sign with the state: the particles swing, and the
# cost, flat at 1 near hanging for l2 = 1 rad, has a gradient from the first step.
FEATURE_SPAN = (2.0, 4.0, 10.0, 1.0, 1.0)
INITIAL_LENGTHSCALE_FRACTION = 0.5
INITIAL_WEIGHT_STD = 1.0


def policy_features(states: torch.Tensor) -> torch.Tensor:
    """φ = [q1, q̇1, q̇2, cos q2, sin q2] (..., 5) of states [q1, q2, q̇1, q̇2] (..., 4)."""
    q1, q2, v1, v2 = states.unbind(-1)
    return torch.stack([q1, v1, v2, torch.cos(q2), torch.sin(q2)], dim=-1)


class RBFPolicy(nn.Module):
    """u = force_limit · tanh(Σ_i w_i exp(−½‖(φ(x) − c_i)/ℓ‖²)) [N], batched over states.

    units: RBF centres (100 in the thesis); force_limit [N]; seed: of the initial centres
    (uniform in ±FEATURE_SPAN) and weights (normal, std INITIAL_WEIGHT_STD); lengthscales
    start at INITIAL_LENGTHSCALE_FRACTION of the spans.
    """

    state_dim = STATE_DIM

    def __init__(self, units: int = 100, force_limit: float = 10.0, seed: int = 0):
        super().__init__()
        if int(units) != units or units < 1:
            raise ValueError(f"units: expected a positive integer, got {units!r}")
        if not force_limit > 0:
            raise ValueError(f"force_limit: expected > 0 N, got {force_limit}")
        self.units, self.force_limit = int(units), float(force_limit)
        self.centers = nn.Parameter(torch.zeros(self.units, 5, dtype=DEFAULT_DTYPE))
        self.raw_lengthscales = nn.Parameter(torch.zeros(5, dtype=DEFAULT_DTYPE))
        self.weights = nn.Parameter(torch.zeros(self.units, dtype=DEFAULT_DTYPE))
        self.reset_parameters(torch.Generator().manual_seed(int(seed)))

    def reset_parameters(self, generator: torch.Generator) -> None:
        """Draws fresh centres and weights from `generator`; lengthscales back to their start."""
        span = torch.tensor(FEATURE_SPAN, dtype=DEFAULT_DTYPE)
        with torch.no_grad():
            uniform = torch.rand(self.units, 5, generator=generator, dtype=DEFAULT_DTYPE)
            self.centers.copy_(span * (2.0 * uniform - 1.0))
            self.raw_lengthscales.copy_(torch.log(INITIAL_LENGTHSCALE_FRACTION * span))
            self.weights.copy_(INITIAL_WEIGHT_STD * torch.randn(self.units, generator=generator,
                                                                dtype=DEFAULT_DTYPE))

    @property
    def lengthscales(self) -> torch.Tensor:
        return torch.exp(self.raw_lengthscales)

    def forward(self, states: torch.Tensor, weight_mask: torch.Tensor | None = None) -> torch.Tensor:
        """Forces (...,) [N] for states (..., 4); `weight_mask` (units,) scales the weights
        (policy dropout: a Bernoulli mask divided by the keep probability)."""
        phi = policy_features(states) / self.lengthscales
        centers = self.centers / self.lengthscales
        squared = ((phi ** 2).sum(-1, keepdim=True) + (centers ** 2).sum(-1)
                   - 2.0 * phi @ centers.T)                          # ‖(φ − c_i)/ℓ‖², (..., units)
        weights = self.weights if weight_mask is None else self.weights * weight_mask
        return self.force_limit * torch.tanh(torch.exp(-0.5 * squared.clamp_min(0.0)) @ weights)

    def force(self, state) -> float:
        """The force [N] at one state [q1, q2, q̇1, q̇2] (numpy-friendly, no gradient)."""
        x = np.array(state, dtype=np.float64)
        if x.shape != (STATE_DIM,):
            raise ValueError(f"state: expected shape ({STATE_DIM},) [q1, q2, q̇1, q̇2], got {x.shape}")
        if not np.isfinite(x).all():
            raise ValueError(f"state: expected finite values, got {x.tolist()}")
        with torch.no_grad():
            return float(self(torch.as_tensor(x, dtype=DEFAULT_DTYPE, device=self.weights.device)))

    def save(self, path: str | Path, metadata: dict[str, Any] | None = None) -> Path:
        """Writes the parameters to `path` (a ``.pt`` of tensors) and, beside it, ``.json``
        metadata: format, units, force_limit [N] and `metadata` (e.g. where the policy came
        from). Returns the ``.json`` path. `RBFPolicy.load` reads both back."""
        path = Path(path)
        meta = {"format": POLICY_FORMAT, "units": self.units, "force_limit": self.force_limit,
                **(metadata or {})}
        torch.save({name: value.detach().cpu() for name, value in self.state_dict().items()}, path)
        meta_path = path.with_suffix(".json")
        meta_path.write_text(json.dumps(meta, indent=2) + "\n")
        return meta_path

    @classmethod
    def load(cls, path: str | Path, device: torch.device | str | None = None) -> "RBFPolicy":
        """The policy `save` wrote to `path` (tensors read with weights_only=True)."""
        path = Path(path)
        meta = read_policy_metadata(path)
        policy = cls(meta["units"], meta["force_limit"])
        policy.load_state_dict(torch.load(path, weights_only=True, map_location="cpu"))
        return policy.to(device) if device is not None else policy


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
