"""The state layout MC-PILCO learns on: n positions, then their n velocities, and m inputs.

A position that is a revolute angle which wraps enters the GP model and the policy as its
cosine and sine (thesis §5.4.3), and is compared with a target modulo 2π.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch
from numpy.typing import ArrayLike

from robogp.models.arrays import Array


@dataclass(frozen=True)
class StateSpace:
    """wraps: per position (n), whether it is an angle that wraps [rad]; inputs: m.

    States are x = [q_1..q_n, q̇_1..q̇_n] (..., 2n); inputs u (..., m) [N or N·m].
    """

    wraps: tuple[bool, ...]
    inputs: int = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, "wraps", tuple(bool(w) for w in self.wraps))
        if not self.wraps:
            raise ValueError("wraps: expected one entry per position, got none")
        if isinstance(self.inputs, bool) or int(self.inputs) != self.inputs or self.inputs < 1:
            raise ValueError(f"inputs: expected a positive integer, got {self.inputs!r}")
        object.__setattr__(self, "inputs", int(self.inputs))

    @property
    def dof(self) -> int:
        """n, the positions (and velocities)."""
        return len(self.wraps)

    @property
    def state_dim(self) -> int:
        return 2 * self.dof

    @property
    def feature_dim(self) -> int:
        """Width of φ(x): n positions, one more for each that wraps, n velocities."""
        return 2 * self.dof + sum(self.wraps)

    @property
    def model_input_dim(self) -> int:
        """Width of x̃ = [φ(x), u]."""
        return self.feature_dim + self.inputs

    def features(self, states: torch.Tensor, inputs: torch.Tensor | None = None) -> torch.Tensor:
        """φ(x) (..., F): each position, as [cos q, sin q] where it wraps, then the
        velocities; with `inputs` (..., m), the GP's x̃ = [φ(x), u] (..., F + m)."""
        columns = states.unbind(-1)
        out = []
        for q, wraps in zip(columns[: self.dof], self.wraps):
            out += [torch.cos(q), torch.sin(q)] if wraps else [q]
        out += columns[self.dof:]
        if inputs is not None:
            out += inputs.unbind(-1)
        return torch.stack(out, dim=-1)

    def feature_spans(self, state_span: Sequence[float]) -> tuple[float, ...]:
        """Per feature of φ, the span of its state in `state_span` (2n): 1 for cos and
        sin (the entry of a wrapping position is not used)."""
        span = self.check_vector(state_span, "state_span", self.state_dim)
        spans = []
        for value, wraps in zip(span[: self.dof], self.wraps):
            spans += [1.0, 1.0] if wraps else [float(value)]
        return tuple(spans + [float(v) for v in span[self.dof:]])

    def wrapped_mask(self) -> tuple[bool, ...]:
        """Per state (2n): True for the positions that wrap."""
        return self.wraps + (False,) * self.dof

    def difference(self, states: Array, target: Array | ArrayLike) -> Array:
        """x − x* (..., 2n), numpy or torch, with the difference of each wrapping position in
        [−π, π)."""
        delta = states - target
        mask = self.wrapped_mask()
        if isinstance(delta, torch.Tensor):
            mask_t = torch.tensor(mask, device=delta.device)
            return torch.where(mask_t, torch.remainder(delta + math.pi, 2.0 * math.pi) - math.pi, delta)
        return np.where(mask, np.mod(delta + math.pi, 2.0 * math.pi) - math.pi, delta)

    def check_vector(self, values: ArrayLike, name: str, length: int) -> np.ndarray:
        """`values` as a float vector of `length`; ValueError naming `name` otherwise."""
        array = np.asarray(values, dtype=np.float64)
        if array.shape != (length,):
            raise ValueError(f"{name}: expected {length} values, got shape {array.shape}")
        return array
