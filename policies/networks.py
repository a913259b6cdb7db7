"""Network pieces shared by the learned policies: fixed input scaling, encoders, Gaussian head.

Observations arrive in raw SI units (envs/observations.py). Each network scales them itself
with fixed constants, so a snapshot needs no running statistics:
    distance      d / 50 m            (attacker: sensed defenders d / 15 m, plus a seen flag)
    speed         v / 5 m/s
    bearing       (sin phi, cos phi)  (continuous across +-pi)
    Boids force   log1p(magnitude)    (separation can reach ~1e5)
    a_Boids       as is (already in [-1, 1])

Encoders follow SPEC section 6: s_AT -> FC(H/2); s_Boids -> FC(H/2) (when used); each teammate ->
one shared FC(H/4), averaged over teammates (zeros when there are none); an optional action
embedding FC(H/4) for critics; then FC(H) -> FC(H). LeakyReLU throughout. Because teammates
are averaged, one set of weights serves any team size n. `layer_norm` (the critics' option
`critic_layer_norm`, not the paper's) normalises the two FC(H) layers' outputs before their
activation.

The scaling is an encoder's `features(obs)`, kept apart from `forward(features, action)`: SAC's
update runs eight encoder passes over two observation batches, and computes the features of
each batch once.

`constant_weights()` makes the stacked layers (the twin critics) read their weights as
constants in the current thread, as `torch.no_grad` does for a whole pass, but leaving the
gradient with respect to the inputs: the actor's loss differentiates the critics' value with
respect to the action without moving the critics, while another thread trains them.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Iterator
from contextlib import contextmanager

import torch
from arboids.envs.observations import A_BOIDS, ATTACKER_SENSING_RANGE, S_AT, S_BOIDS, S_D_START
from torch import nn

DISTANCE_SCALE = 50.0
SPEED_SCALE = 5.0
_S_AT_SCALE = (DISTANCE_SCALE, DISTANCE_SCALE, SPEED_SCALE)  # target, attacker, attacker velocity

S_AT_FEATURES = 9  # three (scaled magnitude, sin, cos) triples
S_BOIDS_FEATURES = 11  # three force triples + a_Boids
TEAMMATE_FEATURES = 3
ATTACKER_FEATURES = 15  # four (d, sin, cos) triples + three seen flags


def _triples(pairs: torch.Tensor, magnitude: torch.Tensor) -> torch.Tensor:
    """(..., k, 2) (magnitude, bearing) pairs -> (..., 3k) (scaled magnitude, sin, cos)."""
    bearing = pairs[..., 1]
    return torch.stack([magnitude, torch.sin(bearing), torch.cos(bearing)], -1).flatten(-2)


def defender_features(obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Scaled s_AT (..., 9), s_Boids (..., 11) and teammates (..., n-1, 3) of defender rows."""
    s_at = obs[..., S_AT].unflatten(-1, (3, 2))
    s_at = _triples(s_at, s_at[..., 0] / s_at.new_tensor(_S_AT_SCALE))
    forces = obs[..., S_BOIDS.start:A_BOIDS.start].unflatten(-1, (3, 2))
    s_boids = torch.cat([_triples(forces, torch.log1p(forces[..., 0].abs())), obs[..., A_BOIDS]], -1)
    mates = obs[..., S_D_START:].unflatten(-1, (-1, 2))
    mates = torch.stack([mates[..., 0] / DISTANCE_SCALE, torch.sin(mates[..., 1]),
                         torch.cos(mates[..., 1])], -1)
    return s_at, s_boids, mates


def attacker_features(obs: torch.Tensor) -> torch.Tensor:
    """Scaled attacker row (..., 15); the privileged a_APF entries are dropped."""
    pairs = obs[..., 0:8].unflatten(-1, (4, 2))
    scale = pairs.new_tensor((DISTANCE_SCALE,) + (ATTACKER_SENSING_RANGE,) * 3)
    seen = (pairs[..., 1:, 0] > 0).to(obs.dtype)
    return torch.cat([_triples(pairs, pairs[..., 0] / scale), seen], -1)


class _ConstantSwitch(threading.local):
    def __init__(self):  # runs in every thread that reads the switch: off until switched on
        self.on = False


_constant = _ConstantSwitch()


@contextmanager
def constant_weights() -> Iterator[None]:
    """In this block, in this thread, `StackedLinear` layers pass no gradient to their weights."""
    before = _constant.on
    _constant.on = True
    try:
        yield
    finally:
        _constant.on = before


def constant_weights_on() -> bool:
    """Whether `constant_weights` is on in this thread."""
    return _constant.on


class StackedLinear(nn.Module):
    """`copies` independent linear layers run as one batched matmul.

    (copies, ..., n_in) -> (copies, ..., n_out). SAC's twin critics are two copies of one
    network: stacking their layers halves the number of small matmuls an update runs, which on
    a CPU costs as much as the arithmetic. Initialised as `nn.Linear` is (uniform within
    1/sqrt(n_in)).
    """

    def __init__(self, n_in: int, n_out: int, copies: int):
        super().__init__()
        bound = 1.0 / math.sqrt(n_in)
        self.weight = nn.Parameter(torch.empty(copies, n_in, n_out).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.empty(copies, 1, n_out).uniform_(-bound, bound))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        rows = x.reshape(x.shape[0], -1, x.shape[-1])
        weight, bias = self.weight, self.bias
        if _constant.on:
            weight, bias = weight.detach(), bias.detach()
        return torch.baddbmm(bias, rows, weight).reshape(*x.shape[:-1], -1)


def _dense(n_in: int, n_out: int, copies: int | None = None, norm: bool = False) -> nn.Sequential:
    layer = nn.Linear(n_in, n_out) if copies is None else StackedLinear(n_in, n_out, copies)
    if norm:  # no affine parameters, so stacked copies need no per-copy weights here
        return nn.Sequential(layer, nn.LayerNorm(n_out, elementwise_affine=False), nn.LeakyReLU(inplace=True))
    return nn.Sequential(layer, nn.LeakyReLU(inplace=True))


def _trunk(width: int, hidden: int, copies: int | None, layer_norm: bool) -> nn.Sequential:
    return nn.Sequential(_dense(width, hidden, copies, layer_norm),
                         _dense(hidden, hidden, copies, layer_norm))


class _Encoder(nn.Module):
    """What both encoders share.

    `copies`: None for one network; 2 for the twin critics, whose inputs are broadcast to a
    leading axis of 2 and whose outputs keep it. The pass is split in two, `observe` (the
    observation's embeddings, concatenated) and `decide` (the action's embedding, then the
    trunk), so that SAC's update can score a second action against an observation it has
    already embedded.
    """

    action: nn.Module | None
    trunk: nn.Module

    def __init__(self, copies: int | None):
        super().__init__()
        self.copies = copies

    def spread(self, x: torch.Tensor) -> torch.Tensor:
        return x if self.copies is None else x.expand(self.copies, *x.shape)

    def observe(self, features) -> torch.Tensor:
        raise NotImplementedError

    def decide(self, observed: torch.Tensor, action: torch.Tensor | None = None) -> torch.Tensor:
        if self.action is not None:
            observed = torch.cat([observed, self.action(self.spread(action))], -1)
        return self.trunk(observed)

    def forward(self, features, action: torch.Tensor | None = None) -> torch.Tensor:
        return self.decide(self.observe(features), action)


class DefenderEncoder(_Encoder):
    """Scaled defender observation (and optionally an action) -> decision features of width H."""

    features = staticmethod(defender_features)

    def __init__(self, hidden: int, use_boids: bool, action_dim: int = 0, copies: int | None = None,
                 layer_norm: bool = False):
        super().__init__(copies)
        self.use_boids = use_boids
        self.s_at = _dense(S_AT_FEATURES, hidden // 2, copies)
        self.s_boids = _dense(S_BOIDS_FEATURES, hidden // 2, copies) if use_boids else None
        self.teammate = _dense(TEAMMATE_FEATURES, hidden // 4, copies)
        self.action = _dense(action_dim, hidden // 4, copies) if action_dim else None
        width = hidden // 2 * (2 if use_boids else 1) + hidden // 4 * (2 if action_dim else 1)
        self.trunk = _trunk(width, hidden, copies, layer_norm)
        self.teammate_width = hidden // 4

    def observe(self, features: tuple[torch.Tensor, ...]) -> torch.Tensor:
        s_at, s_boids, mates = (self.spread(x) for x in features)
        parts = [self.s_at(s_at)]
        if self.use_boids:
            parts.append(self.s_boids(s_boids))
        if mates.shape[-2]:
            parts.append(self.teammate(mates).mean(-2))
        else:  # n = 1: the mean over no teammates is taken as zero
            parts.append(s_at.new_zeros(*s_at.shape[:-1], self.teammate_width))
        return torch.cat(parts, -1)


class AttackerEncoder(_Encoder):
    """Scaled attacker observation (and optionally an action) -> features of width H."""

    features = staticmethod(attacker_features)

    def __init__(self, hidden: int, action_dim: int = 0, copies: int | None = None,
                 layer_norm: bool = False):
        super().__init__(copies)
        self.obs = _dense(ATTACKER_FEATURES, hidden // 2, copies)
        self.action = _dense(action_dim, hidden // 4, copies) if action_dim else None
        width = hidden // 2 + (hidden // 4 if action_dim else 0)
        self.trunk = _trunk(width, hidden, copies, layer_norm)

    def observe(self, features: torch.Tensor) -> torch.Tensor:
        return self.obs(self.spread(features))


class SquashedGaussian(nn.Module):
    """Decision features -> tanh-squashed Gaussian over a 2-D action (log-std clamped)."""

    def __init__(self, hidden: int, log_std_min: float, log_std_max: float, action_dim: int = 2):
        super().__init__()
        self.mean = nn.Linear(hidden, action_dim)
        self.log_std = nn.Linear(hidden, action_dim)
        self.log_std_min, self.log_std_max = log_std_min, log_std_max

    def noise(self, like: torch.Tensor) -> torch.Tensor:
        """Standard normal noise for the samples of rows shaped as `like`'s (..., any)."""
        return torch.randn(*like.shape[:-1], self.mean.out_features, dtype=like.dtype,
                           device=like.device)

    def forward(self, features: torch.Tensor, sample: bool,
                noise: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """(action in (-1, 1), its log-probability); the mean action and zeros if not `sample`.
        `noise`: the sample's standard normal draw (`noise(features)`), drawn here if None."""
        mean = self.mean(features)
        if not sample:
            return torch.tanh(mean), mean.new_zeros(mean.shape[:-1])
        log_std = self.log_std(features).clamp(self.log_std_min, self.log_std_max)
        noise = self.noise(features) if noise is None else noise
        pre_tanh = mean + log_std.exp() * noise
        gaussian_logp = -0.5 * noise.pow(2) - log_std - 0.5 * math.log(2 * math.pi)
        # log(1 - tanh(u)^2) written stably: 2 (log 2 - u - softplus(-2u)).
        squash = 2.0 * (math.log(2.0) - pre_tanh - nn.functional.softplus(-2.0 * pre_tanh))
        return torch.tanh(pre_tanh), (gaussian_logp - squash).sum(-1)
