"""`drake-dex inhand eval`: success, drop and time to goal of an agent on uniform SO(3)
goals from stable candidate grasps, against a hold-still policy on the same trials.

One trial is one episode with one goal: success when the true orientation comes within
0.4 rad of the goal within 10 s; a drop or the timeout ends it otherwise. The policy sees
only the tactile estimate (rho = 0), initialised from a noisy vision pose.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from tqdm import tqdm

from drake_dex.learning.agent import InHandAgent
from drake_dex.learning.inhand_env import InHandEnv, InHandEnvConfig


def wilson_interval(successes: int, trials: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial proportion."""
    if trials == 0:
        return (float("nan"), float("nan"))
    p = successes / trials
    denominator = 1 + z**2 / trials
    center = (p + z**2 / (2 * trials)) / denominator
    half = z * np.sqrt(p * (1 - p) / trials + z**2 / (4 * trials**2)) / denominator
    return (float(center - half), float(center + half))


def mean_interval(values: np.ndarray, z: float = 1.96) -> tuple[float, float]:
    """Normal-approximation 95 % interval of a mean."""
    values = np.asarray(values, float)
    if len(values) < 2:
        return (float("nan"), float("nan"))
    half = z * values.std(ddof=1) / np.sqrt(len(values))
    return (float(values.mean() - half), float(values.mean() + half))


@dataclass
class TrialOutcomes:
    success: np.ndarray  # (N,) bool
    drop: np.ndarray  # (N,) bool
    time_to_goal: np.ndarray  # (N,) [s], nan where not reached
    estimator_rotation_error: np.ndarray  # (N,) [rad] at the end of the trial

    def summary(self) -> dict:
        n = len(self.success)
        reached = self.time_to_goal[self.success]
        return {
            "trials": n,
            "success_rate": float(self.success.mean()),
            "success_rate_ci95": wilson_interval(int(self.success.sum()), n),
            "drop_rate": float(self.drop.mean()),
            "drop_rate_ci95": wilson_interval(int(self.drop.sum()), n),
            "time_to_goal_s": float(reached.mean()) if len(reached) else float("nan"),
            "time_to_goal_s_ci95": mean_interval(reached),
            "estimator_rot_err_median_rad": float(np.median(self.estimator_rotation_error)),
        }


def evaluation_env_config(agent: InHandAgent, num_copies: int, seed: int) -> InHandEnvConfig:
    config = yaml_load_typed(
        schema=InHandEnvConfig, data=yaml_dump_typed(agent.config.env), defaults=InHandEnvConfig()
    )
    config.num_copies = num_copies
    config.seed = seed
    config.max_goals = 1
    config.curriculum.step = 0.0
    return config


def run_trials(
    env: InHandEnv, policy, trials: int, seed: int, progress: bool = True
) -> TrialOutcomes:
    """Runs `trials` single-goal episodes; `policy(policy_obs) -> actions` (or None: hold)."""
    env.set_coupling(0.0)
    env.set_goal_max_angle(np.pi)
    batch = env.reset(seed)
    outcomes: list[tuple[bool, bool, float, float]] = []
    bar = tqdm(total=trials, desc="trials", disable=not progress)
    while len(outcomes) < trials:
        actions = np.zeros((env.num_envs, 12)) if policy is None else policy(batch.policy_obs)
        batch = env.step(actions)
        for i in np.flatnonzero(batch.terminated | batch.truncated):
            if len(outcomes) < trials:
                success = bool(batch.info["success"][i])
                outcomes.append(
                    (
                        success,
                        bool(batch.info["drop"][i]),
                        float(batch.info["info/goal_time"][i]) if success else np.nan,
                        float(batch.info["info/estimator_rotation_error"][i]),
                    )
                )
                bar.update(1)
    bar.close()
    success, drop, time_to_goal, error = (np.array(v) for v in zip(*outcomes, strict=False))
    return TrialOutcomes(success.astype(bool), drop.astype(bool), time_to_goal, error)


def evaluate_agent(
    agent_name: str, trials: int, seed: int, num_copies: int = 8, progress: bool = True
) -> dict:
    """The issue's metrics for an agent and for holding still on the same trials."""
    agent = InHandAgent.load(agent_name)
    env = InHandEnv(evaluation_env_config(agent, num_copies, seed))
    env.set_estimator_state(agent.estimator.state_dict())
    policy = run_trials(env, agent.act, trials, seed, progress)
    hold = run_trials(env, None, trials, seed, progress)
    summary = policy.summary()
    summary["hold_still_success_rate"] = hold.summary()["success_rate"]
    summary["hold_still_success_rate_ci95"] = hold.summary()["success_rate_ci95"]
    summary["agent"] = agent.name
    summary["seed"] = seed
    return summary
