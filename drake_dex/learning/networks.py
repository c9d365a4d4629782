"""Networks of the in-hand agent: D2RL MLPs, the Gaussian actor and the two-head critic.

Actor and critic each own a running observation normaliser, so a saved module maps raw
observations to actions or values on its own; training, the deployed `PolicySystem` and the
critic scorer all call the same forward pass.

D2RL (Sinha et al. 2020): every hidden layer after the first sees the network input again,
concatenated to the previous layer's output; the output layer sees only the last hidden layer.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn
from torch.distributions import Normal

__all__ = ["MLP", "Actor", "D2RLMLP", "RunningObsNormalizer", "TwoHeadCritic"]

DEFAULT_HIDDEN_SIZES = (512, 512, 256, 128)
"""REFERENCE section 4; CPU configs shrink them."""


def _init_linear(layer: nn.Linear, gain: float, generator: torch.Generator | None) -> nn.Linear:
    """Orthogonal weights, zero bias (the usual PPO initialisation, as in CleanRL)."""
    nn.init.orthogonal_(layer.weight, gain=gain, generator=generator)
    nn.init.zeros_(layer.bias)
    return layer


def _check_sizes(input_dim: int, output_dim: int, hidden_sizes: Sequence[int]) -> None:
    if input_dim < 1 or output_dim < 1:
        raise ValueError(f"input_dim {input_dim} and output_dim {output_dim} must be positive")
    if len(hidden_sizes) == 0 or min(hidden_sizes) < 1:
        raise ValueError(f"hidden_sizes {list(hidden_sizes)} must be non-empty and positive")


class RunningObsNormalizer(nn.Module):
    """Normalises observations by running mean and variance, then clips to +-clip.

    The statistics are buffers (float64, so long runs do not lose precision) and so are part of
    the state_dict. They change only through `update`, never in `forward`, so a rollout and the
    PPO update that uses it see the same normalisation.
    """

    def __init__(self, dim: int, clip: float = 5.0, epsilon: float = 1e-8) -> None:
        """Creates an identity normaliser (mean 0, variance 1, no samples seen).

        Args:
            dim: Observation size.
            clip: Normalised values are clipped to [-clip, clip].
            epsilon: Added to the variance before the square root.
        """
        super().__init__()
        self.clip = clip
        self.epsilon = epsilon
        self.register_buffer("mean", torch.zeros(dim, dtype=torch.float64))
        self.register_buffer("var", torch.ones(dim, dtype=torch.float64))
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))

    @torch.no_grad()
    def update(self, batch: torch.Tensor) -> None:
        """Merges a batch (B, dim) into the statistics (Chan et al.'s parallel algorithm).

        Args:
            batch: Raw observations.
        """
        batch = batch.to(torch.float64)
        batch_count = batch.shape[0]
        batch_mean = batch.mean(dim=0)
        batch_var = batch.var(dim=0, unbiased=False)
        total = self.count + batch_count
        delta = batch_mean - self.mean
        combined_m2 = (
            self.var * self.count
            + batch_var * batch_count
            + delta**2 * self.count * batch_count / total
        )
        self.mean += delta * batch_count / total
        self.var.copy_(combined_m2 / total)
        self.count.copy_(total)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Returns the normalised, clipped observation as float32."""
        normalised = (obs.to(torch.float64) - self.mean) / torch.sqrt(self.var + self.epsilon)
        return normalised.clamp(-self.clip, self.clip).to(torch.float32)


class MLP(nn.Module):
    """A plain ELU MLP: input -> hidden_sizes -> output (no activation on the output)."""

    def __init__(
        self,
        input_dim: int,
        output_dim: int,
        hidden_sizes: Sequence[int],
        *,
        output_gain: float = 1.0,
        generator: torch.Generator | None = None,
    ) -> None:
        """Builds the layers with orthogonal initialisation.

        Args:
            input_dim: Size of the input.
            output_dim: Size of the output.
            hidden_sizes: Width of each hidden layer, at least one.
            output_gain: Orthogonal-init gain of the output layer.
            generator: Source of the initial weights (None: torch's global generator).
        """
        super().__init__()
        _check_sizes(input_dim, output_dim, hidden_sizes)
        layers: list[nn.Module] = []
        previous = input_dim
        for width in hidden_sizes:
            layers += [_init_linear(nn.Linear(previous, width), math.sqrt(2), generator), nn.ELU()]
            previous = width
        layers.append(_init_linear(nn.Linear(previous, output_dim), output_gain, generator))
        self.layers = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.layers(x)


class D2RLMLP(nn.Module):
    """A D2RL MLP with ELU: each hidden layer after the first also sees the input."""

    def __init__(
        self,
        input_dim: int,
        output_dim: int,
        hidden_sizes: Sequence[int],
        *,
        output_gain: float = 1.0,
        generator: torch.Generator | None = None,
    ) -> None:
        """Builds the layers with orthogonal initialisation.

        Args:
            input_dim: Size of the input.
            output_dim: Size of the output.
            hidden_sizes: Width of each hidden layer, at least one.
            output_gain: Orthogonal-init gain of the output layer.
            generator: Source of the initial weights (None: torch's global generator).
        """
        super().__init__()
        _check_sizes(input_dim, output_dim, hidden_sizes)
        in_sizes = [input_dim] + [width + input_dim for width in hidden_sizes[:-1]]
        self.hidden = nn.ModuleList(
            _init_linear(nn.Linear(in_size, width), math.sqrt(2), generator)
            for in_size, width in zip(in_sizes, hidden_sizes, strict=True)
        )
        self.output = _init_linear(nn.Linear(hidden_sizes[-1], output_dim), output_gain, generator)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = nn.functional.elu(self.hidden[0](x))
        for layer in self.hidden[1:]:
            h = nn.functional.elu(layer(torch.cat([h, x], dim=-1)))
        return self.output(h)


class Actor(nn.Module):
    """Gaussian policy: D2RL mean (no tanh) and a state-independent log standard deviation.

    Actions sent to an env are clipped to [-action_bound, action_bound]; the mean itself is
    unbounded and kept inside the bounds by `bounds_loss`.
    """

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        hidden_sizes: Sequence[int] = DEFAULT_HIDDEN_SIZES,
        *,
        action_bound: float = 1.0,
        init_log_std: float = 0.0,
        obs_clip: float = 5.0,
        generator: torch.Generator | None = None,
    ) -> None:
        """Builds the policy.

        Args:
            obs_dim: P, size of the policy observation.
            action_dim: A, size of the action.
            hidden_sizes: D2RL hidden widths.
            action_bound: Actions live in [-action_bound, action_bound] per dimension.
            init_log_std: Initial log standard deviation of every action dimension.
            obs_clip: Clip of the normalised observation.
            generator: Source of the initial weights.
        """
        super().__init__()
        if action_bound <= 0:
            raise ValueError(f"action_bound must be positive; got {action_bound}")
        self.spec = dict(
            obs_dim=obs_dim,
            action_dim=action_dim,
            hidden_sizes=list(hidden_sizes),
            action_bound=action_bound,
            obs_clip=obs_clip,
        )
        """Constructor arguments: `Actor(**actor.spec)` rebuilds the architecture."""
        self.action_bound = action_bound
        self.obs_normalizer = RunningObsNormalizer(obs_dim, clip=obs_clip)
        # A small output gain starts the policy near the mean action (CleanRL, Andrychowicz 2021).
        self.mean_net = D2RLMLP(
            obs_dim, action_dim, hidden_sizes, output_gain=0.01, generator=generator
        )
        self.log_std = nn.Parameter(torch.full((action_dim,), float(init_log_std)))

    def forward(self, obs: torch.Tensor) -> Normal:
        """Returns the action distribution for raw observations (B, P)."""
        mean = self.mean_net(self.obs_normalizer(obs))
        return Normal(mean, self.log_std.exp().expand_as(mean))

    @torch.no_grad()
    def deterministic_action(self, obs: torch.Tensor) -> torch.Tensor:
        """The mean action clipped to the bounds, for deployment and evaluation."""
        return self(obs).mean.clamp(-self.action_bound, self.action_bound)

    def bounds_loss(self, mean: torch.Tensor) -> torch.Tensor:
        """Squared excess of each action mean beyond the bounds, summed over actions: (B,)."""
        above = nn.functional.relu(mean - self.action_bound)
        below = nn.functional.relu(-self.action_bound - mean)
        return (above**2 + below**2).sum(dim=-1)


class TwoHeadCritic(nn.Module):
    """One D2RL MLP with two outputs: v_dense and v_sparse, the values of the two rewards."""

    def __init__(
        self,
        obs_dim: int,
        hidden_sizes: Sequence[int] = DEFAULT_HIDDEN_SIZES,
        *,
        obs_clip: float = 5.0,
        generator: torch.Generator | None = None,
    ) -> None:
        """Builds the critic.

        Args:
            obs_dim: C, size of the critic observation.
            hidden_sizes: D2RL hidden widths.
            obs_clip: Clip of the normalised observation.
            generator: Source of the initial weights.
        """
        super().__init__()
        self.spec = dict(obs_dim=obs_dim, hidden_sizes=list(hidden_sizes), obs_clip=obs_clip)
        """Constructor arguments: `TwoHeadCritic(**critic.spec)` rebuilds the architecture."""
        self.obs_normalizer = RunningObsNormalizer(obs_dim, clip=obs_clip)
        self.value_net = D2RLMLP(obs_dim, 2, hidden_sizes, output_gain=1.0, generator=generator)

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Returns (v_dense, v_sparse), each (B,), for raw observations (B, C)."""
        values = self.value_net(self.obs_normalizer(obs))
        return values[:, 0], values[:, 1]
