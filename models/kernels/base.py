"""The kernel base class: column selection, sums and products, the positive transform.

Every kernel maps inputs x1 (N, D) and x2 (M, D) to a Gram matrix (N, M), or with
``diag=True`` (x1 is x2) to its diagonal (N,). A kernel acts on the input columns
`active` (all when None), so products of kernels on different columns build GIP and
the forward-kinematics kernels. Hyperparameters are stored unconstrained as ``raw_*``
``torch.nn.Parameter``s; `positive` is the one transform to their values.
"""

from __future__ import annotations

from typing import Any, Sequence

import torch
from torch import nn

from robogp.models.arrays import DEFAULT_DTYPE

KERNEL_TYPES: dict[str, type["Kernel"]] = {}


def positive(raw: torch.Tensor) -> torch.Tensor:
    """The positive transform of every hyperparameter: exp (training is in log space)."""
    return torch.exp(raw)


def raw_parameter(value: Any, shape: Sequence[int] | int, name: str) -> nn.Parameter:
    """A raw parameter whose positive value is `value` (broadcast to `shape`)."""
    tensor = torch.as_tensor(value, dtype=DEFAULT_DTYPE)
    if (tensor <= 0).any() or not torch.isfinite(tensor).all():
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return nn.Parameter(torch.log(tensor.expand(shape).clone()))


class Kernel(nn.Module):
    """Base class: ``kernel(x1, x2=None, diag=False)`` selects `active` columns, then `forward`."""

    def __init__(self, active: Sequence[int] | None = None):
        super().__init__()
        self.active = None if active is None else tuple(int(i) for i in active)

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        KERNEL_TYPES[cls.__name__] = cls

    def forward(self, x1: torch.Tensor, x2: torch.Tensor, diag: bool = False) -> torch.Tensor:
        raise NotImplementedError

    def __call__(self, x1: torch.Tensor, x2: torch.Tensor | None = None, diag: bool = False) -> torch.Tensor:
        if diag and x2 is not None:
            raise ValueError("diag=True evaluates k(x, x): pass x1 only")
        x2 = x1 if x2 is None else x2
        return self.forward(self._select(x1), self._select(x2), diag=diag)

    def _select(self, x: torch.Tensor) -> torch.Tensor:
        return x if self.active is None else x[..., list(self.active)]

    def __add__(self, other: "Kernel") -> "Sum":
        return Sum(*_terms(self, Sum), *_terms(other, Sum))

    def __mul__(self, other: "Kernel") -> "Product":
        return Product(*_terms(self, Product), *_terms(other, Product))

    def spec(self) -> dict[str, Any]:
        """A JSON description from which `kernel_from_spec` rebuilds this kernel's structure."""
        return {"type": type(self).__name__, "active": self.active, "args": self._spec_args()}

    def _spec_args(self) -> dict[str, Any]:
        raise TypeError(f"{type(self).__name__} cannot be described as JSON "
                        "(it holds a Python callable); pass the kernel to load() instead")


def kernel_from_spec(spec: dict[str, Any]) -> Kernel:
    """The kernel that `Kernel.spec` described, with default hyperparameter values."""
    kind = KERNEL_TYPES.get(spec["type"])
    if kind is None:
        raise ValueError(f"unknown kernel type {spec['type']!r}; expected one of {sorted(KERNEL_TYPES)}")
    args = dict(spec["args"])
    if "kernels" in args:
        args["kernels"] = [kernel_from_spec(child) for child in args["kernels"]]
        return kind(*args.pop("kernels"), **args)
    return kind(active=spec["active"], **args)


class Sum(Kernel):
    """k(x, x') = Σ_j k_j(x, x'); each term selects its own columns."""

    def __init__(self, *kernels: Kernel):
        super().__init__()
        if not kernels:
            raise ValueError("a Sum needs at least one kernel")
        self.kernels = nn.ModuleList(kernels)

    def forward(self, x1: torch.Tensor, x2: torch.Tensor, diag: bool = False) -> torch.Tensor:
        return sum(k(x1, None if diag else x2, diag=diag) for k in self.kernels)

    def spec(self) -> dict[str, Any]:
        return {"type": "Sum", "active": None, "args": {"kernels": [k.spec() for k in self.kernels]}}


class Product(Kernel):
    """k(x, x') = Π_j k_j(x, x'); each factor selects its own columns."""

    def __init__(self, *kernels: Kernel):
        super().__init__()
        if not kernels:
            raise ValueError("a Product needs at least one kernel")
        self.kernels = nn.ModuleList(kernels)

    def forward(self, x1: torch.Tensor, x2: torch.Tensor, diag: bool = False) -> torch.Tensor:
        result = self.kernels[0](x1, None if diag else x2, diag=diag)
        for k in self.kernels[1:]:
            result = result * k(x1, None if diag else x2, diag=diag)
        return result

    def spec(self) -> dict[str, Any]:
        return {"type": "Product", "active": None, "args": {"kernels": [k.spec() for k in self.kernels]}}


def _terms(kernel: Kernel, kind: type) -> tuple[Kernel, ...]:
    """The children of a Sum (Product) to flatten into a new one, else the kernel itself."""
    return tuple(kernel.kernels) if type(kernel) is kind else (kernel,)
