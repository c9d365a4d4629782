"""Shared fixtures."""

import time
from collections.abc import Callable, Sequence
from pathlib import Path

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
    with torch.random.fork_rng():  # the same weights whichever tests ran before
        torch.manual_seed(0)
        estimator = PoseEstimator(config.env.estimator)
    torch.save(estimator.state_dict(), folder / "estimator.pt")
    write_text(folder / "config.yaml", yaml_dump_typed(config))
    return folder


def _process_alive(process_id: int) -> bool:
    """Whether the process exists and is not a zombie."""
    try:
        state = Path(f"/proc/{process_id}/stat").read_text().split(")")[-1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"


@pytest.fixture
def processes_end() -> Callable[[Sequence[int], float], bool]:
    """`processes_end(process_ids, within_s)`: whether every one of the processes has ended
    (a zombie has) within `within_s` seconds, polling; 0 checks once."""

    def wait(process_ids: Sequence[int], within_s: float) -> bool:
        deadline = time.monotonic() + within_s
        while any(_process_alive(p) for p in process_ids) and time.monotonic() < deadline:
            time.sleep(0.05)
        return not any(_process_alive(p) for p in process_ids)

    return wait
