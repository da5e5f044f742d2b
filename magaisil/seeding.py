"""Seed batching: S independent training runs stepped as one, with no reduction across seeds anywhere.

Every stacked tensor (network parameters and buffers, optimiser moments) is *seed-major*: its leading
dimension is ``S * u`` (``u`` units per seed, e.g. the agents of a group with unshared networks), so seed
``k`` owns rows ``[k * u, (k + 1) * u)``. Inputs follow the same rule: a batch whose first dimension is
``S * X`` holds seed ``k``'s rows at ``[k * X, (k + 1) * X)``, which is how the environments are laid out
(seed ``k`` owns environments ``[k * B, (k + 1) * B)``).

:class:`SeedAdam` steps each seed's slice exactly as that seed's own Adam would (its own step count), and
leaves a seed that is masked out bitwise unchanged: a seed with fewer updates in a batch, or one past its
episode budget, simply sits those steps out. :func:`clip_grad_norm_per_seed` is ``clip_grad_norm_`` per
seed. A solo run is S = 1 of the same code.

Exactness: seed ``k`` of a batch computes bitwise what ``seed=k`` alone computes when every kernel
that touches its numbers sees the same shapes, strides and alignment in both. Element-wise kernels and
reductions over one seed's rows of a ``[S, ...]`` tensor pass that test (measured: the same bits for every
S); MKL's matrix products do not (a batched ``bmm`` slice, an ``mm`` on a strided or 4-byte-offset operand
round differently), nor do ``sigmoid``, ``softplus`` and ``atan2``, whose vectorised and scalar tails
differ. :func:`only_seeds` scopes the stacked modules to some seeds (each seed's rows of the same shape as
its solo run's: minibatches are never padded to another seed's), and :func:`aligned_input` and
:func:`aligned_output` give a matrix product's operands and gradients aligned memory.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from contextvars import ContextVar

import torch
from torch import nn

_SCOPE: ContextVar[tuple[int, ...] | None] = ContextVar("magaisil_seed_scope", default=None)


@contextmanager
def only_seeds(indices: Sequence[int]) -> Iterator[None]:
    """Within it, stacked modules compute for these seed indices only: inputs hold their rows, seed-major in
    this order (a batch of seeds whose minibatches have the same size, or one seed)."""
    token = _SCOPE.set(tuple(int(i) for i in indices))
    try:
        yield
    finally:
        _SCOPE.reset(token)


def seeds_in_scope(n_seeds: int) -> list[int]:
    """The seed indices a stacked module of ``n_seeds`` computes for now (all, outside :func:`only_seeds`)."""
    scope = _SCOPE.get()
    if scope is None:
        return list(range(n_seeds))
    if any(i >= n_seeds for i in scope):
        raise ValueError(f"only_seeds{scope} on a module of {n_seeds} seeds")
    return list(scope)


ALIGNMENT = 64  # bytes: the CPU allocator's, and enough for MKL to round an operand as a solo run's


def _aligned(t: torch.Tensor) -> bool:
    return t.is_contiguous() and t.data_ptr() % ALIGNMENT == 0


def _aligned_grad(grad: torch.Tensor) -> torch.Tensor:
    return grad if _aligned(grad) else grad.clone(memory_format=torch.contiguous_format)


def aligned_input(x: torch.Tensor) -> torch.Tensor:
    """``x`` in contiguous aligned memory (a copy only if it is not): a matrix product's operand then has
    the same layout in a batch as in a solo run, wherever the seed's rows sat."""
    return x if _aligned(x) else x.clone(memory_format=torch.contiguous_format)


def aligned_output(y: torch.Tensor) -> torch.Tensor:
    """``y`` itself, whose gradient reaches the matrix products behind it contiguous and aligned (a hook
    copies it only if it is not; cheaper than an identity autograd Function, the same bits)."""
    if y.requires_grad:
        y.register_hook(_aligned_grad)
    return y


def derived_seed(seed: int, stream: str) -> int:
    """A 63-bit seed for one named random stream of one run: independent of S and of construction order."""
    digest = hashlib.sha256(f"{int(seed)}/{stream}".encode()).digest()
    return int.from_bytes(digest[:8], "little") % (2**63)


def generators(
    seeds: Sequence[int], stream: str, device: torch.device | str = "cpu"
) -> list[torch.Generator]:
    """One generator per seed for ``stream`` (actions, minibatches...)."""
    return [torch.Generator(device=device).manual_seed(derived_seed(s, stream)) for s in seeds]


def seed_view(t: torch.Tensor, n_seeds: int) -> torch.Tensor:
    """``[S * u, ...]`` -> ``[S, u, ...]`` (a view)."""
    if t.ndim == 0 or t.shape[0] % n_seeds:
        raise ValueError(
            f"a seed-stacked tensor needs a leading dim divisible by {n_seeds}, got {tuple(t.shape)}"
        )
    return t.view(n_seeds, t.shape[0] // n_seeds, *t.shape[1:])


def seed_slice(t: torch.Tensor, k: int, n_seeds: int) -> torch.Tensor:
    """Seed ``k``'s rows of a seed-major tensor, as a tensor of the S = 1 layout (a copy)."""
    return seed_view(t, n_seeds)[k].clone()


def slice_state(state: dict, k: int, n_seeds: int) -> dict:
    """Seed ``k``'s part of a stacked module ``state_dict``: what a solo run of that seed would save."""
    return {name: seed_slice(t, k, n_seeds) if torch.is_tensor(t) else t for name, t in state.items()}


@torch.no_grad()
def load_slice(module: nn.Module, state: dict, k: int, n_seeds: int) -> None:
    """Write a solo (S = 1) ``state_dict`` into seed ``k``'s rows of a stacked module, in place."""
    own = module.state_dict(keep_vars=True)
    missing = sorted(set(own) ^ set(state))
    if missing:
        raise KeyError(f"seed state does not match the module: keys {missing}")
    for name, t in own.items():
        seed_view(t.data if isinstance(t, nn.Parameter) else t, n_seeds)[k].copy_(state[name])


def _mask(active: torch.Tensor | Sequence[bool], n_seeds: int, device) -> torch.Tensor:
    mask = torch.as_tensor(active, dtype=torch.bool, device=device)
    if mask.shape != (n_seeds,):
        raise ValueError(f"active mask must have shape ({n_seeds},), got {tuple(mask.shape)}")
    return mask


@torch.no_grad()
def clip_grad_norm_per_seed(params: Sequence[nn.Parameter], max_norm: float, n_seeds: int) -> torch.Tensor:
    """``nn.utils.clip_grad_norm_`` applied to each seed's slice on its own; returns the norms [S]."""
    grads = [p.grad for p in params if p.grad is not None]
    if not grads:
        return torch.zeros(n_seeds)
    sq = sum(seed_view(g, n_seeds).reshape(n_seeds, -1).pow(2).sum(1) for g in grads)
    norms = sq.sqrt()
    coef = (max_norm / (norms + 1e-6)).clamp(max=1.0)
    for g in grads:
        seed_view(g, n_seeds).mul_(coef.view(-1, *([1] * (g.ndim))).to(g.dtype))
    return norms


class SeedAdam:
    """Adam (torch's update rule, no weight decay) over seed-major parameters, with per-seed step counts.

    ``step(active)`` updates the seeds whose ``active`` entry is true and leaves the others' parameters
    and moments bitwise unchanged. Its state dict slices per seed like the parameters (see
    :meth:`seed_state_dict`), so a seed's checkpoint holds exactly what a solo run's would.
    """

    def __init__(
        self,
        params: Iterable[nn.Parameter],
        n_seeds: int,
        lr: float,
        betas: tuple[float, float] = (0.9, 0.999),
        eps: float = 1e-8,
    ) -> None:
        self.params = list(dict.fromkeys(params))
        self.n_seeds, self.lr, self.betas, self.eps = n_seeds, float(lr), betas, float(eps)
        for p in self.params:
            seed_view(p, n_seeds)  # fails fast on a tensor that is not seed-stacked
        self.exp_avg = [torch.zeros_like(p) for p in self.params]
        self.exp_avg_sq = [torch.zeros_like(p) for p in self.params]
        self.steps = torch.zeros(n_seeds, dtype=torch.float64)

    def zero_grad(self) -> None:
        for p in self.params:
            p.grad = None

    @torch.no_grad()
    def step(self, active: torch.Tensor | Sequence[bool] | None = None) -> None:
        s = self.n_seeds
        mask = torch.ones(s, dtype=torch.bool) if active is None else _mask(active, s, "cpu")
        if not bool(mask.any()):
            return
        b1, b2 = self.betas
        self.steps += mask.to(torch.float64)
        step = self.steps.clamp(min=1)  # masked seeds' values are computed, then discarded by the where
        step_size = (self.lr / (1 - b1**step)).float()
        bc2_sqrt = (1 - b2**step).sqrt().float()
        everyone = bool(mask.all())  # the common case: update in place, the same arithmetic, no where
        views: dict[tuple, tuple[torch.Tensor, ...]] = {}  # per (device, ndim): the per-seed factors
        for p, m, v in zip(self.params, self.exp_avg, self.exp_avg_sq):
            if p.grad is None:
                continue
            key = (p.device, p.ndim)
            if key not in views:
                shape = (s, *([1] * p.ndim))
                views[key] = tuple(t.to(p.device).view(shape) for t in (mask, step_size, bc2_sqrt))
            keep, size, bc2 = views[key]
            pv, gv, mv, vv = (seed_view(t, s) for t in (p.data, p.grad, m, v))
            if everyone:
                mv.lerp_(gv, 1 - b1)
                vv.mul_(b2).add_((1 - b2) * gv * gv)
                pv.sub_(size * mv / (vv.sqrt() / bc2 + self.eps))
                continue
            new_m = mv.lerp(gv, 1 - b1)
            new_v = vv * b2 + (1 - b2) * gv * gv
            denom = new_v.sqrt() / bc2 + self.eps
            new_p = pv - size * new_m / denom
            mv.copy_(torch.where(keep, new_m, mv))
            vv.copy_(torch.where(keep, new_v, vv))
            pv.copy_(torch.where(keep, new_p, pv))

    def seed_state_dict(self, k: int) -> dict:
        s = self.n_seeds
        return {
            "exp_avg": [seed_slice(m, k, s) for m in self.exp_avg],
            "exp_avg_sq": [seed_slice(v, k, s) for v in self.exp_avg_sq],
            "steps": self.steps[k : k + 1].clone(),
            "lr": self.lr,
        }

    @torch.no_grad()
    def load_seed_state_dict(self, k: int, state: dict) -> None:
        s = self.n_seeds
        if len(state["exp_avg"]) != len(self.params):
            raise ValueError(
                f"optimizer state holds {len(state['exp_avg'])} tensors, the optimizer {len(self.params)}"
            )
        for m, v, sm, sv in zip(self.exp_avg, self.exp_avg_sq, state["exp_avg"], state["exp_avg_sq"]):
            seed_view(m, s)[k].copy_(sm)
            seed_view(v, s)[k].copy_(sv)
        self.steps[k] = state["steps"][0]

    def step_counts(self) -> list[int]:
        return [int(x) for x in self.steps]
