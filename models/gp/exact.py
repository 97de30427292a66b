"""Exact GP regression in torch (thesis §1.3; Rasmussen & Williams Alg. 2.1).

One independent GP per output column, batched: P kernels (copies of the one given, each
with its own hyperparameters) and P noise levels, one (P, N, N) Cholesky factor.
"""

from __future__ import annotations

import copy
import json
import math
import warnings
from pathlib import Path
from typing import Any, Callable

import torch
from torch import nn

from robogp.models.arrays import DEFAULT_DTYPE, Array, TensorLike, as_tensor, like_input
from robogp.models.gp.linalg import cholesky_solve, gaussian_negative_log_likelihood, robust_cholesky
from robogp.models.gp.optimise import minimise_adam, minimise_lbfgs
from robogp.models.kernels.base import Kernel, kernel_from_spec, positive, raw_parameter

PriorMean = Callable[[torch.Tensor], torch.Tensor]
QUERY_CHUNK = 4096  # rows of a prediction evaluated at once (bounds the (P, Q, N) cross-Gram)
FORMAT_VERSION = 1


class _Hyperparameters(nn.Module):
    """Everything trained by marginal likelihood: P kernels and P raw noise levels."""

    def __init__(self, kernel: Kernel, noise_std: TensorLike, outputs: int, min_noise_std: float = 0.0):
        super().__init__()
        self.kernels = nn.ModuleList(copy.deepcopy(kernel) for _ in range(outputs))
        self.raw_noise_var = raw_parameter(torch.as_tensor(noise_std, dtype=DEFAULT_DTYPE) ** 2,
                                           (outputs,), "noise_std")
        self.min_noise_var = float(min_noise_std) ** 2

    @property
    def noise_var(self) -> torch.Tensor:
        """σ_n² = min_noise_std² + the trained positive part."""
        return self.min_noise_var + positive(self.raw_noise_var)

    def kernel_gram(self, x: torch.Tensor) -> torch.Tensor:
        """K(X, X) for every output, (P, N, N) (a view, not a copy, for one output)."""
        if len(self.kernels) == 1:
            return self.kernels[0](x)[None]
        return torch.stack([k(x) for k in self.kernels])

    def gram(self, x: torch.Tensor) -> torch.Tensor:
        """K(X, X) + σ_n² I for every output, (P, N, N); without autograd, each output's
        Gram is written into one new array and the noise added in place (no copies)."""
        if torch.is_grad_enabled():
            gram = self.kernel_gram(x)
            diagonal = gram.diagonal(dim1=-2, dim2=-1) + self.noise_var[:, None]
            return torch.diagonal_scatter(gram, diagonal, dim1=-2, dim2=-1)
        gram = x.new_empty(len(self.kernels), x.shape[0], x.shape[0])
        for block, kernel in zip(gram, self.kernels):
            block.copy_(kernel(x))
        gram.diagonal(dim1=-2, dim2=-1).add_(self.noise_var[:, None])
        return gram

    def cross(self, xq: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        return torch.stack([k(xq, x) for k in self.kernels])

    def prior_var(self, xq: torch.Tensor) -> torch.Tensor:
        return torch.stack([k(xq, diag=True) for k in self.kernels])


class ExactGP:
    """Exact GP regression with hyperparameters trained by marginal likelihood (1.4).

    kernel: the covariance of every output (copied per output, never mutated);
    noise_std: the initial σ_n (scalar or one per output), trained unless
    ``learn_noise=False``; min_noise_std: a floor under the trained noise (σ_n² =
    min_noise_std² + exp(raw)), so that it cannot collapse on few points; mean: None
    (zero), a constant per output, or a torch function (N, D) → (N,) or (N, P); device:
    where tensors live (float64 by default).
    Learned state after `fit`: ``X_``, ``Y_``, ``hyper_`` (kernels_ and noise), ``L_``
    (P, N, N) and ``alpha_`` (P, N).
    """

    def __init__(self, kernel: Kernel, noise_std: TensorLike = 0.1, mean: PriorMean | float | None = None,
                 device: torch.device | str | None = None, dtype: torch.dtype = DEFAULT_DTYPE,
                 learn_noise: bool = True, min_noise_std: float = 0.0):
        if not isinstance(kernel, Kernel):
            raise ValueError(f"kernel must be a robogp Kernel, got {type(kernel).__name__}")
        if not (math.isfinite(min_noise_std) and min_noise_std >= 0.0):
            raise ValueError(f"min_noise_std must be finite and ≥ 0, got {min_noise_std!r}")
        self.kernel, self.noise_std, self.mean = kernel, noise_std, mean
        self.device, self.dtype, self.learn_noise = device, dtype, learn_noise
        self.min_noise_std = float(min_noise_std)
        self.hyper_: _Hyperparameters | None = None

    # ----------------------------------------------------------------- training
    def fit(self, X: TensorLike, Y: TensorLike, optimizer: str | None = "lbfgs", restarts: int = 0, seed: int = 0,
            max_iter: int = 200, lr: float = 0.05) -> ExactGP:
        """Trains the hyperparameters on X (N, D), Y (N,) or (N, P), then caches L and α.

        optimizer: "lbfgs" (scipy's L-BFGS-B on the log hyperparameters, at most
        `max_iter` iterations), "adam" (`max_iter` steps of rate `lr`) or None (keep the
        hyperparameters as given);
        restarts: extra trainings from randomly perturbed initial values (seeded by
        `seed`); the one with the lowest negative log marginal likelihood is kept.
        """
        self._set_data(X, Y)
        if optimizer is not None:
            self._train(optimizer, restarts, seed, max_iter, lr)
        self._refresh_cache()
        return self

    def condition_on(self, X: TensorLike, Y: TensorLike) -> ExactGP:
        """Keeps the trained hyperparameters and conditions on new data X (N', D), Y (N', P):
        recomputes L and α without training (e.g. after training on a subset)."""
        self._check_fitted()
        state, outputs, width = copy.deepcopy(self.hyper_.state_dict()), self.Y_.shape[1], self.X_.shape[1]
        x = as_tensor(X, "X", 2, device=self.device, dtype=self.dtype)
        y = as_tensor(Y, "Y", (1, 2), device=self.device, dtype=self.dtype)
        if x.shape[1] != width or (1 if y.ndim == 1 else y.shape[1]) != outputs:
            raise ValueError(f"condition_on: expected X with {width} columns and Y with {outputs} "
                             f"outputs like the fitted data, got shapes {tuple(x.shape)} and {tuple(y.shape)}")
        self._set_data(X, Y)
        self.hyper_.load_state_dict(state)
        self._refresh_cache()
        return self

    def _set_data(self, X: TensorLike, Y: TensorLike) -> None:
        x = as_tensor(X, "X", 2, device=self.device, dtype=self.dtype)
        y = as_tensor(Y, "Y", (1, 2), device=self.device, dtype=self.dtype)
        if y.shape[0] != x.shape[0]:
            raise ValueError(f"X and Y must have the same number of rows, got {x.shape[0]} and {y.shape[0]}")
        self._single_output = y.ndim == 1
        self.X_ = x.detach()
        self.Y_ = (y[:, None] if self._single_output else y).detach()
        self.hyper_ = _Hyperparameters(self.kernel, self.noise_std, self.Y_.shape[1],
                                       self.min_noise_std).to(
            device=self.device, dtype=self.dtype)
        self._residual = (self.Y_ - self._prior_mean(self.X_)).T.contiguous()  # (P, N)

    def negative_log_marginal_likelihood(self) -> torch.Tensor:
        """−log p(y | X) of (1.4), summed over outputs, at the current hyperparameters."""
        return gaussian_negative_log_likelihood(self.hyper_.kernel_gram(self.X_), self._residual,
                                                self.hyper_.noise_var)

    def log_marginal_likelihood(self) -> float:
        """log p(y | X) of the fitted model (1.4)."""
        self._check_fitted()
        with torch.no_grad():
            return -float(self.negative_log_marginal_likelihood())

    def _named_parameters(self) -> list[tuple[str, nn.Parameter]]:
        return [(name, p) for name, p in self.hyper_.named_parameters()
                if self.learn_noise or name != "raw_noise_var"]

    def _train(self, optimizer: str, restarts: int, seed: int, max_iter: int, lr: float) -> None:
        if optimizer not in ("lbfgs", "adam"):
            raise ValueError(f"optimizer must be 'lbfgs', 'adam' or None, got {optimizer!r}")
        if int(restarts) != restarts or restarts < 0:
            raise ValueError(f"restarts must be a non-negative integer, got {restarts!r}")
        initial = copy.deepcopy(self.hyper_.state_dict())
        generator = torch.Generator().manual_seed(int(seed))
        best_state, best_value, errors = None, math.inf, []
        for attempt in range(restarts + 1):
            self.hyper_.load_state_dict(initial)
            if attempt > 0:
                self._perturb(generator)
            try:
                value = self._optimise(optimizer, max_iter, lr)
            except ValueError as error:  # a restart that leaves the PD region is dropped
                errors.append(error)
                continue
            if value < best_value:
                best_state, best_value = copy.deepcopy(self.hyper_.state_dict()), value
        if best_state is None:
            raise errors[-1]
        self.hyper_.load_state_dict(best_state)

    def _perturb(self, generator: torch.Generator) -> None:
        with torch.no_grad():
            for _, parameter in self._named_parameters():
                noise = torch.randn(parameter.shape, generator=generator, dtype=parameter.dtype)
                parameter.add_(noise.to(parameter.device))

    def _optimise(self, optimizer: str, max_iter: int, lr: float) -> float:
        """Minimises the NLML per sample from the current hyperparameters; returns the NLML."""
        names, parameters = zip(*self._named_parameters())
        scale = 1.0 / self.Y_.numel()
        def loss() -> torch.Tensor:
            return scale * self.negative_log_marginal_likelihood()
        if optimizer == "lbfgs":
            value = minimise_lbfgs(loss, list(parameters), list(names), max_iter)
        else:
            value = minimise_adam(loss, list(parameters), max_iter, lr)
        if not math.isfinite(value):
            raise ValueError("training failed: the marginal likelihood was never finite")
        return value / scale

    def _refresh_cache(self) -> None:
        with torch.no_grad():
            self.L_, self.jitter_ = robust_cholesky(self.hyper_.gram(self.X_))
            self.alpha_ = cholesky_solve(self.L_, self._residual)
        self._posterior_cache = None  # (frozen hyperparameters, L⁻¹), built by the first posterior()

    def _posterior_parts(self) -> tuple[_Hyperparameters, torch.Tensor]:
        """A detached copy of the hyperparameters and L⁻¹ (P, N, N), made once per fit."""
        if self._posterior_cache is None:
            identity = torch.eye(self.L_.shape[-1], dtype=self.L_.dtype, device=self.L_.device)
            inverse = torch.linalg.solve_triangular(self.L_, identity, upper=False)
            self._posterior_cache = (copy.deepcopy(self.hyper_).requires_grad_(False), inverse)
        return self._posterior_cache

    # --------------------------------------------------------------- prediction
    def predict(self, Xq: TensorLike, return_var: bool = True,
                include_noise: bool = False) -> Array | tuple[Array, Array]:
        """Posterior mean and variance (1.1) at Xq (Q, D): each (Q,) or (Q, P).

        Mean: K(Xq, X) α, O(N) per query. Variance: k(x, x) − vᵀv with v = L⁻¹ K(X, x),
        O(N²) per query; of the latent f, plus σ_n² with `include_noise`. Torch inputs
        keep their graph, so the mean can be differentiated (see `mean_gradient`).
        """
        xq = self._check_query(Xq)
        means, variances = [], []
        with torch.set_grad_enabled(torch.is_grad_enabled() and xq.requires_grad):
            for chunk in torch.split(xq, QUERY_CHUNK):
                cross = self.hyper_.cross(chunk, self.X_)                      # (P, Q, N)
                means.append((cross @ self.alpha_[..., None]).squeeze(-1).T + self._prior_mean(chunk))
                if return_var:
                    variances.append(self._variance(chunk, cross, include_noise))
        mean = self._shape(torch.cat(means))
        if not return_var:
            return like_input(mean, Xq)
        return like_input(mean, Xq), like_input(self._shape(torch.cat(variances)), Xq)

    def _variance(self, xq: torch.Tensor, cross: torch.Tensor, include_noise: bool) -> torch.Tensor:
        v = torch.linalg.solve_triangular(self.L_, cross.transpose(-1, -2), upper=False)
        variance = (self.hyper_.prior_var(xq) - (v ** 2).sum(-2)).T                # (Q, P)
        if (variance < -1e-8 * variance.abs().max().clamp_min(1.0)).any():
            warnings.warn("negative predictive variances clipped to zero; the kernel matrix is "
                          "ill-conditioned (try a larger noise_std)", RuntimeWarning, stacklevel=2)
        variance = variance.clamp_min(0.0)
        return variance + self.hyper_.noise_var if include_noise else variance

    def posterior(self, xq: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Latent mean and variance at the torch rows xq (Q, D), each (Q, P), for inner loops.

        Differentiable w.r.t. xq with the hyperparameters detached (a frozen copy made at
        the first call after a fit); the variance k(x, x) − ‖L⁻¹ K(X, x)‖² uses L⁻¹,
        cached with it, so a batch is two matrix products, O(N²) per row. Checks nothing:
        validate xq once, outside.
        """
        self._check_fitted()
        frozen, inverse = self._posterior_parts()
        cross = frozen.cross(xq, self.X_)                                        # (P, Q, N)
        mean = (cross @ self.alpha_[..., None]).squeeze(-1).T + self._prior_mean(xq)
        projected = cross @ inverse.transpose(-1, -2)                            # rows L⁻¹ k
        variance = frozen.prior_var(xq) - (projected ** 2).sum(-1)
        return mean, variance.T.clamp_min(0.0)

    def mean_gradient(self, Xq: TensorLike) -> Array:
        """∂mean/∂x at each query row: (Q, D) for one output, (Q, P, D) for P outputs."""
        xq = self._check_query(Xq).detach().requires_grad_(True)
        with torch.enable_grad():
            mean = self.predict(xq, return_var=False)
            mean = mean[:, None] if mean.ndim == 1 else mean
            rows = [torch.autograd.grad(mean[:, p].sum(), xq, retain_graph=True)[0]
                    for p in range(mean.shape[1])]
        gradient = torch.stack(rows, dim=1)
        return like_input(gradient[:, 0] if self._single_output else gradient, Xq)

    def _check_query(self, Xq: TensorLike) -> torch.Tensor:
        self._check_fitted()
        xq = as_tensor(Xq, "Xq", 2, device=self.device, dtype=self.dtype)
        if xq.shape[1] != self.X_.shape[1]:
            raise ValueError(f"Xq must have {self.X_.shape[1]} columns like the training X, got {xq.shape[1]}")
        return xq

    def _check_fitted(self) -> None:
        if self.hyper_ is None or not hasattr(self, "alpha_"):
            raise ValueError("this ExactGP is not fitted yet: call fit(X, Y) before predicting")

    def _shape(self, values: torch.Tensor) -> torch.Tensor:
        return values[:, 0] if self._single_output else values

    def _prior_mean(self, x: torch.Tensor) -> torch.Tensor:
        """The prior mean at x, (N, P)."""
        outputs = self.Y_.shape[1]
        if self.mean is None:
            return torch.zeros(x.shape[0], outputs, dtype=x.dtype, device=x.device)
        if callable(self.mean):
            value = self.mean(x)
            return value[:, None] if value.ndim == 1 else value
        constant = torch.as_tensor(self.mean, dtype=x.dtype, device=x.device).reshape(-1)
        return constant.expand(x.shape[0], outputs)

    # ------------------------------------------------------------------ access
    @property
    def kernels_(self) -> list[Kernel]:
        """The trained kernel of each output."""
        self._check_fitted()
        return list(self.hyper_.kernels)

    @property
    def noise_std_(self) -> torch.Tensor:
        """The trained σ_n of each output, (P,)."""
        self._check_fitted()
        return self.hyper_.noise_var.detach().sqrt()

    # ------------------------------------------------------------------ saving
    def save(self, path: str | Path) -> None:
        """Writes the tensors and JSON metadata (kernel structure, options) to one file."""
        self._check_fitted()
        if callable(self.mean):
            mean_spec = "callable"
        else:
            mean_spec = None if self.mean is None else torch.as_tensor(self.mean).reshape(-1).tolist()
        meta = {"format": FORMAT_VERSION, "kernel": _spec_or_none(self.kernel),
                "single_output": self._single_output, "mean": mean_spec,
                "learn_noise": self.learn_noise, "min_noise_std": self.min_noise_std}
        tensors = {name: value.detach().cpu() for name, value in self.hyper_.state_dict().items()}
        torch.save({"meta": json.dumps(meta), "X": self.X_.cpu(), "Y": self.Y_.cpu(),
                    "hyperparameters": tensors}, Path(path))

    @classmethod
    def load(cls, path: str | Path, kernel: Kernel | None = None, mean: PriorMean | None = None,
             device: torch.device | str | None = None) -> "ExactGP":
        """The GP that `save` wrote; `kernel` (and `mean`) are needed when they held callables."""
        blob = torch.load(Path(path), weights_only=True, map_location="cpu")
        meta = json.loads(blob["meta"])
        if meta.get("format") != FORMAT_VERSION:
            raise ValueError(f"{path}: unknown ExactGP file format {meta.get('format')!r}")
        if kernel is None:
            if meta["kernel"] is None:
                raise ValueError(f"{path} holds a kernel with Python callables: pass kernel=... to load()")
            kernel = kernel_from_spec(meta["kernel"])
        if meta["mean"] == "callable" and mean is None:
            raise ValueError(f"{path} was fitted with a callable prior mean: pass mean=... to load()")
        gp = cls(kernel, mean=mean if meta["mean"] == "callable" else meta["mean"], device=device,
                 learn_noise=meta["learn_noise"], min_noise_std=meta.get("min_noise_std", 0.0))
        Y = blob["Y"][:, 0] if meta["single_output"] else blob["Y"]
        gp._set_data(blob["X"], Y)
        gp.hyper_.load_state_dict(blob["hyperparameters"])
        gp._refresh_cache()
        return gp


def _spec_or_none(kernel: Kernel) -> dict[str, Any] | None:
    try:
        return kernel.spec()
    except TypeError:
        return None
