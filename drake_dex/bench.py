"""Benchmarks: figures printed and written with `--json PATH`; never timed tests."""

import numpy as np

from drake_dex.hold import HoldScenario, run_hold
from drake_dex.parallel import forkserver_context


def bench_sim(duration: float = 10.0) -> dict:
    """Palm-down hold of the cuboid, one process: simulated over wall seconds."""
    scenario = HoldScenario(duration=duration, contact_log_period=0.0)
    result = run_hold(scenario)
    return {
        "realtime_factor": result.realtime_factor,
        "time_step": result.time_step,
        "simulated_s": result.simulated_s,
        "wall_s": result.wall_s,
        "contact_model": scenario.station.contact_model,
        "discrete_contact_approximation": scenario.station.discrete_contact_approximation,
        "drift_m": result.drift_m,
    }


def bench_grasps(
    object_name: str = "cuboid", num_stable: int = 200, seed: int = 0, workers: int = 2
) -> dict:
    """Stable grasps found by the planner and simulation (2 workers), and quality evals/s."""
    from drake_dex.planning.candidates import plan_candidate_set
    from drake_dex.planning.grasp_quality import measure_quality_throughput

    _, stats = plan_candidate_set(object_name, num_stable, seed, workers=workers)
    per_cpu_s = measure_quality_throughput()
    # This machine's speed drifts by about +-25 % between runs of the same work: report the
    # median of five measurements, with the range.
    rates = quality_throughput_on_cores(workers, repeats=5)
    return {
        "stable_grasps": stats["stable_grasps"],
        "planned_grasps": stats["planned_grasps"],
        "stable_fraction": stats["stable_fraction"],
        "wall_s": stats["wall_s"],
        "workers": workers,
        "quality_evals_per_s": float(np.median(rates)),
        "quality_evals_per_s_range": [float(min(rates)), float(max(rates))],
        "quality_evals_per_cpu_s": per_cpu_s,
    }


def _quality_rate(seed: int) -> float:
    """Evaluations per wall second of one batch of 2,000 grasps (construction excluded)."""
    import time

    from drake_dex.planning.grasp_quality import measure_quality_throughput

    return measure_quality_throughput(num_grasps=2000, seed=seed, clock=time.perf_counter)


def quality_throughput_on_cores(workers: int = 2, repeats: int = 1) -> list[float]:
    """Torque-budget quality evaluations per wall second over `workers` processes that
    evaluate at the same time (one per core): the sum of their rates, `repeats` times."""
    with forkserver_context().Pool(workers) as pool:
        pool.map(_quality_rate, range(workers))  # warm-up: imports, caches
        return [
            float(sum(pool.map(_quality_rate, range(k * workers, (k + 1) * workers), chunksize=1)))
            for k in range(1, repeats + 1)
        ]


def bench_env(
    steps: int = 100,
    workers: int = 2,
    config_path: str | None = None,
    repeats: int = 5,
    contact_approximation: str | None = None,
) -> dict:
    """Policy steps per second of the in-hand env over `workers` processes (the median, and
    the range, of `repeats` rollouts of `steps` policy steps: this machine drifts by up to
    +-25 % between runs), collected as training collects them: inside the workers, each
    sampling actions from its copy of the actor (policy inference included). The actor is
    the committed cuboid agent's when present (an untrained actor's biased means drive the
    joints to their limits, a contact state no trained policy stays in), else an untrained
    actor of the shipped training config's size. `contact_approximation` replaces the
    config's (`InHandEnvConfig.contact_approximation`)."""
    import time

    import numpy as np
    import torch

    from drake_dex.assets import models_dir, sims_dir
    from drake_dex.learning.batched_env import SubprocessBatchedEnv
    from drake_dex.learning.networks import Actor
    from drake_dex.learning.train_inhand import _EnvFactory, load_train_config
    from drake_dex.observation import POLICY_OBS_DIM

    config = load_train_config(config_path or sims_dir() / "train_cuboid.yaml")
    if contact_approximation is not None:
        config.env.contact_approximation = contact_approximation
        config.env.validate()
    policy = "untrained"
    actor = Actor(POLICY_OBS_DIM, 12, config.ppo.actor_hidden_sizes)
    if config_path is None and (models_dir() / "agents" / "cuboid" / "agent.pt").is_file():
        from drake_dex.learning.agent import InHandAgent

        actor, policy = InHandAgent.load("cuboid").actor, "models/agents/cuboid"
    torch.set_num_threads(1)
    with SubprocessBatchedEnv(_EnvFactory(config.env), workers, seed=0) as env:
        env.reset(0)
        env.collect(actor, 5, seed=0)  # warm-up: first contacts settle, caches fill
        rates = []
        for repeat in range(repeats):
            start = time.perf_counter()
            env.collect(actor, steps, seed=repeat + 1)
            rates.append(steps * env.num_envs / (time.perf_counter() - start))
    return {
        "policy_steps_per_s": float(np.median(rates)),
        "policy_steps_per_s_range": [float(min(rates)), float(max(rates))],
        "repeats": repeats,
        "num_envs": env.num_envs,
        "workers": workers,
        "copies_per_worker": config.env.num_copies,
        "time_step": config.env.time_step,
        "contact_approximation": config.env.contact_approximation,
        "steps": steps,
        "policy": policy,
    }


def bench_model(
    copies: int = 64,
    copies_per_plant: tuple[int, ...] = (64, 16, 8, 4, 2),
    horizon: int = 8,
    repeats: int = 5,
) -> dict:
    """Model copies' rollout speed on one core against how many copies share a plant: the
    sampling planner's work (`ModelCopies`: `copies` copies of the shipped training env's
    cuboid at the middle physics, each put back in its grasp and rolled out `horizon` policy
    steps of noisy targets, as a planner's sequences are), `repeats` times for each plant
    size in turn; copy steps per second, the median and range of the repeats."""
    import time

    from drake_dex.assets import sims_dir
    from drake_dex.learning.model_copies import COPIES_PER_PLANT, ModelCopies
    from drake_dex.learning.model_tracking import model_env_config
    from drake_dex.learning.train_inhand import load_train_config

    config = model_env_config(
        load_train_config(sims_dir() / "train_cuboid.yaml").env, copies, mass_and_gains=True
    )
    models = {c: ModelCopies(config, c) for c in copies_per_plant}
    for model in models.values():
        model.reset(seed=0)
    starts = [models[copies_per_plant[0]].copy_state(j) for j in range(copies)]
    noise = 0.3 * np.random.default_rng(0).standard_normal((repeats, horizon, copies, 12))
    rates: dict[int, list[float]] = {c: [] for c in copies_per_plant}
    for repeat in range(repeats):
        for c, model in models.items():
            start = time.perf_counter()
            for j, state in enumerate(starts):
                model.set_copy_state(j, state)
            q_desired = model.joint_targets()
            for h in range(horizon):
                q_desired = q_desired + config.action_scale * noise[repeat, h]
                model.simulate(q_desired, config.policy_period)
                q_desired = model.joint_targets()
            rates[c].append(copies * horizon / (time.perf_counter() - start))
    medians = {c: float(np.median(r)) for c, r in rates.items()}
    figures = {
        "copy_steps_per_s": {str(c): medians[c] for c in copies_per_plant},
        "copy_steps_per_s_range": {
            str(c): [float(min(r)), float(max(r))] for c, r in rates.items()
        },
        "copies": copies,
        "horizon": horizon,
        "repeats": repeats,
        "time_step": config.time_step,
        "default_copies_per_plant": COPIES_PER_PLANT,
    }
    if copies in medians and COPIES_PER_PLANT in medians:
        figures["speedup_default_over_one_plant"] = medians[COPIES_PER_PLANT] / medians[copies]
    return figures


def bench_scoring(num_grasps: int = 200, num_yaws: int = 90, repeats: int = 5) -> dict:
    """Critic scoring of `num_grasps` x `num_yaws` combinations (shape encoding included),
    factored against one forward pass per combination, with the committed cuboid agent's
    critic when present (else a critic of the shipped config's size)."""
    import time

    import numpy as np
    import torch
    from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

    from drake_dex.assets import models_dir, sims_dir
    from drake_dex.learning.networks import TwoHeadCritic
    from drake_dex.learning.train_inhand import load_train_config
    from drake_dex.objects import get_object
    from drake_dex.observation import CRITIC_OBS_DIM, ShapeEncoder
    from drake_dex.planning.grasp import load_grasps
    from drake_dex.scoring.critic_scoring import default_yaws, naive_values, score_grasps

    torch.set_num_threads(2)
    agent_dir = models_dir() / "agents" / "cuboid"
    if (agent_dir / "agent.pt").is_file():
        from drake_dex.learning.agent import InHandAgent

        critic = InHandAgent.load("cuboid").critic
    else:
        config = load_train_config(sims_dir() / "train_cuboid.yaml")
        critic = TwoHeadCritic(CRITIC_OBS_DIM, config.ppo.critic_hidden_sizes).eval()
    encoder = ShapeEncoder(get_object("cuboid"))
    grasps = load_grasps(models_dir() / "grasps" / "cuboid.npz")
    grasps = (grasps * (num_grasps // len(grasps) + 1))[:num_grasps]
    yaws = default_yaws(num_yaws)
    X_WO = RigidTransform(RollPitchYaw(0.0, 0.0, 0.4), [0.5, 0.0, 0.02])
    R_WG = RotationMatrix(RollPitchYaw(1.2, -0.4, 2.0))
    score_grasps(critic, encoder, grasps, X_WO, R_WG, yaws)  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        table = score_grasps(critic, encoder, grasps, X_WO, R_WG, yaws)
        times.append(time.perf_counter() - start)
    start = time.perf_counter()
    naive = naive_values(critic, grasps, X_WO, R_WG, yaws, encoder)
    naive_s = time.perf_counter() - start
    return {
        "scoring_ms": 1e3 * float(np.median(times)),
        "naive_ms": 1e3 * naive_s,
        "combinations": int(table.values.size),
        "max_abs_difference": float(np.abs(naive - table.values).max()),
        "torch_threads": 2,
    }
