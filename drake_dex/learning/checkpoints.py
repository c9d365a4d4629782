"""Checkpoints that resume a killed training run, and small agent exports to commit.

A checkpoint (`run_dir/checkpoint.pt`) holds everything `ppo.train` needs to continue exactly:
actor and critic (with their observation normalisers), the optimiser, the adapted learning
rate, iteration and env-step counters, the training callbacks' states, every random generator
(the trainer's own torch generator, and the global python, numpy and torch ones),
and the full config as YAML. It is written atomically: a temporary file in the same directory,
fsync, then `os.replace`, so a kill during saving leaves the previous checkpoint intact.

An agent export holds only what deployment needs: actor, critic (weights float32; normaliser
statistics stay float64, a few kB) and the config YAML, a few MB with the reference sizes.

Both load with `torch.load(weights_only=True)`: they contain tensors and plain python values.
"""

from __future__ import annotations

import dataclasses
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from pydrake.common.yaml import yaml_dump_typed

from drake_dex.io import atomic_write
from drake_dex.learning.networks import Actor, TwoHeadCritic

__all__ = [
    "AgentExport",
    "TrainingProgress",
    "load_agent_export",
    "load_checkpoint",
    "load_export_weights",
    "save_agent_export",
    "save_checkpoint",
]

CHECKPOINT_FORMAT = "drake_dex.ppo_checkpoint.v1"
EXPORT_FORMAT = "drake_dex.agent_export.v1"


@dataclass
class TrainingProgress:
    """The scalar training state stored beside the modules in a checkpoint."""

    learning_rate: float
    """The KL-adapted learning rate in use."""
    iteration: int
    """Completed PPO iterations: the next iteration to run."""
    env_steps: int
    """Environment transitions collected so far (iterations x rollout steps x envs)."""
    callback_states: list[dict[str, Any]]
    """`state_dict()` of each training callback, in order."""
    imitation_replay: dict[str, Any] = dataclasses.field(default_factory=dict)
    """`ImitationReplay.state_dict()` (empty without a teacher)."""


@dataclass
class AgentExport:
    """A loaded agent export."""

    actor: Actor
    critic: TwoHeadCritic
    config_yaml: str
    """The training config, as written by `yaml_dump_typed` (load with `yaml_load_typed`)."""


def _capture_rng_state(torch_generator: torch.Generator) -> dict[str, Any]:
    legacy_numpy = np.random.get_state()
    return {
        "torch_generator": torch_generator.get_state(),
        "torch_global": torch.get_rng_state(),
        "numpy_global": (legacy_numpy[0], legacy_numpy[1].tolist(), *legacy_numpy[2:]),
        "python_global": random.getstate(),
    }


def _restore_rng_state(state: dict[str, Any], torch_generator: torch.Generator) -> None:
    torch_generator.set_state(state["torch_generator"])
    torch.set_rng_state(state["torch_global"])
    name, keys, *rest = state["numpy_global"]
    np.random.set_state((name, np.asarray(keys, dtype=np.uint32), *rest))
    random.setstate(state["python_global"])


def _check_spec(path: Path, name: str, saved: dict[str, Any], current: dict[str, Any]) -> None:
    differences = [
        f"{key}={saved.get(key)!r} (this run: {current.get(key)!r})"
        for key in sorted(set(saved) | set(current))
        if saved.get(key) != current.get(key)
    ]
    if differences:
        raise ValueError(f"{path}: the saved {name} does not match: {', '.join(differences)}")


def save_checkpoint(
    path: Path,
    *,
    actor: Actor,
    critic: TwoHeadCritic,
    optimizer: torch.optim.Optimizer,
    progress: TrainingProgress,
    torch_generator: torch.Generator,
    config: Any,
) -> None:
    """Atomically writes a resumable checkpoint.

    Args:
        path: Destination file (conventionally `run_dir/checkpoint.pt`).
        actor: The policy.
        critic: The two-head critic.
        optimizer: The optimiser over both.
        progress: Counters, learning rate and callback states.
        torch_generator: The trainer's torch generator (policy noise, minibatch order).
        config: The training config dataclass (saved as YAML).
    """
    content = {
        "format": CHECKPOINT_FORMAT,
        "config_yaml": yaml_dump_typed(config),
        "actor_spec": actor.spec,
        "critic_spec": critic.spec,
        "actor": actor.state_dict(),
        "critic": critic.state_dict(),
        "optimizer": optimizer.state_dict(),
        "progress": dataclasses.asdict(progress),
        "rng": _capture_rng_state(torch_generator),
    }
    atomic_write(path, lambda file: torch.save(content, file), binary=True)


def load_checkpoint(
    path: Path,
    *,
    actor: Actor,
    critic: TwoHeadCritic,
    optimizer: torch.optim.Optimizer,
    torch_generator: torch.Generator,
) -> TrainingProgress:
    """Restores a checkpoint into freshly built modules, optimiser and generators.

    Args:
        path: A file written by `save_checkpoint`.
        actor: Built with the same architecture as the saved one.
        critic: Built with the same architecture as the saved one.
        optimizer: Over the parameters of actor and critic, in the same order as when saved.
        torch_generator: Receives the saved state.

    Returns:
        The saved counters, learning rate and callback states.

    Raises:
        ValueError: The file is not a checkpoint, or its architecture (observation or action
            sizes, hidden sizes) differs from the given modules'; the message names the values.
    """
    content = torch.load(path, weights_only=True)
    if content.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(
            f"{path} has format {content.get('format')!r}; expected {CHECKPOINT_FORMAT}"
        )
    _check_spec(path, "actor", content["actor_spec"], actor.spec)
    _check_spec(path, "critic", content["critic_spec"], critic.spec)
    actor.load_state_dict(content["actor"])
    critic.load_state_dict(content["critic"])
    optimizer.load_state_dict(content["optimizer"])
    _restore_rng_state(content["rng"], torch_generator)
    return TrainingProgress(**content["progress"])


def save_agent_export(path: Path, *, actor: Actor, critic: TwoHeadCritic, config: Any) -> None:
    """Atomically writes the small deployable agent file.

    Args:
        path: Destination, e.g. `models/agents/<name>/agent.pt`.
        actor: The trained policy.
        critic: The trained critic (scoring uses its v_sparse).
        config: The training config dataclass (saved as YAML).
    """

    def float32(state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        # Normaliser statistics are float64 on purpose and tiny; only weights are narrowed.
        return {
            key: value if value.dtype == torch.float64 else value.to(torch.float32)
            for key, value in state.items()
        }

    content = {
        "format": EXPORT_FORMAT,
        "config_yaml": yaml_dump_typed(config),
        "actor_spec": actor.spec,
        "critic_spec": critic.spec,
        "actor": float32(actor.state_dict()),
        "critic": float32(critic.state_dict()),
    }
    atomic_write(path, lambda file: torch.save(content, file), binary=True)


def load_export_weights(path: Path, *, actor: Actor, critic: TwoHeadCritic) -> None:
    """Loads an agent export's weights (and normalisers) into freshly built modules: a new
    training run that starts from a trained agent.

    Raises:
        ValueError: The file is not an export, or its architecture differs from the given
            modules'; the message names the values.
    """
    export = load_agent_export(path)
    _check_spec(path, "actor", export.actor.spec, actor.spec)
    _check_spec(path, "critic", export.critic.spec, critic.spec)
    actor.load_state_dict(export.actor.state_dict())
    critic.load_state_dict(export.critic.state_dict())


def load_agent_export(path: Path) -> AgentExport:
    """Loads an agent export, rebuilding actor and critic from their saved specs.

    Args:
        path: A file written by `save_agent_export`.

    Returns:
        Actor and critic in eval mode, and the training config YAML.
    """
    content = torch.load(path, weights_only=True)
    if content.get("format") != EXPORT_FORMAT:
        raise ValueError(f"{path} has format {content.get('format')!r}; expected {EXPORT_FORMAT}")
    actor = Actor(**content["actor_spec"])
    critic = TwoHeadCritic(**content["critic_spec"])
    actor.load_state_dict(content["actor"])
    critic.load_state_dict(content["critic"])
    return AgentExport(actor=actor.eval(), critic=critic.eval(), config_yaml=content["config_yaml"])
