"""Shared fixtures."""

import pytest
import torch
from pydrake.common.yaml import yaml_dump_typed

from drake_dex.io import write_text
from drake_dex.learning.checkpoints import save_agent_export
from drake_dex.learning.estimator import PoseEstimator
from drake_dex.learning.networks import Actor, TwoHeadCritic
from drake_dex.learning.train_inhand import InHandTrainConfig
from drake_dex.observation import CRITIC_OBS_DIM, POLICY_OBS_DIM


@pytest.fixture(scope="session")
def tiny_agent(tmp_path_factory):
    """An untrained, tiny agent folder (for smoke tests of the agent plumbing)."""
    folder = tmp_path_factory.mktemp("agents") / "tiny"
    folder.mkdir()
    config = InHandTrainConfig()
    config.env.num_copies = 2
    config.env.goal_timeout = 0.5  # short trials keep the smoke test fast
    config.ppo.actor_hidden_sizes = [16]
    config.ppo.critic_hidden_sizes = [16, 8]
    generator = torch.Generator().manual_seed(0)
    actor = Actor(POLICY_OBS_DIM, 12, [16], init_log_std=-3.0, generator=generator)
    critic = TwoHeadCritic(CRITIC_OBS_DIM, [16, 8], generator=generator)
    save_agent_export(folder / "agent.pt", actor=actor, critic=critic, config=config.ppo)
    torch.save(PoseEstimator(config.env.estimator).state_dict(), folder / "estimator.pt")
    write_text(folder / "config.yaml", yaml_dump_typed(config))
    return folder
