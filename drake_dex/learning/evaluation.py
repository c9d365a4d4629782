"""`drake-dex inhand eval`: success, drop and time to goal of an agent on uniform SO(3)
goals from stable candidate grasps, against a hold-still policy on the same trials.

One trial is one episode with one goal: success when the true orientation comes within
0.4 rad of the goal within 10 s (modulo the object's symmetry when the agent was trained
with `success_modulo_symmetry`); a drop or the timeout ends it otherwise. With
`success_at_timeout` (`--success-at-tau`), the paper's protocol: success if it is within
0.4 rad when the 10 s have passed; its time to goal is when it first got there. The policy
sees only the tactile estimate (rho = 0), initialised from a noisy vision pose. Trials are
scripted (grasp, goal) pairs run in fixed, seeded chunks in worker processes or on Ray
(`run_trials_parallel`); the experiments in `drake_dex.scoring.experiments` use the same.
"""

import functools
import hashlib
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from tqdm import tqdm

from drake_dex.geometry import from_6d, rotation_distance, rotations_within, uniform_rotations
from drake_dex.io import atomic_write, write_rows_csv
from drake_dex.learning.agent import InHandAgent, StopAtGoal, check_stop_angle
from drake_dex.learning.batched_env import StepBatch
from drake_dex.learning.in_grasp import (
    DEFAULT_IN_GRASP,
    IN_GRASP_POLICIES,
    InGraspConfig,
    InGraspRotation,
)
from drake_dex.learning.inhand_env import MAX_GOAL_ANGLE, SHAPES, InHandEnv, InHandEnvConfig
from drake_dex.learning.model_tracking import ModelTrackingConfig
from drake_dex.learning.predictive_sampling import (
    DEFAULT_PREDICTIVE_SAMPLING,
    PREDICTIVE_SAMPLING,
    PredictiveSampling,
    PredictiveSamplingConfig,
)
from drake_dex.learning.reach_following import (
    DEFAULT_REACH_FOLLOWING,
    REACH_FOLLOWING,
    ReachFollowing,
    ReachFollowingConfig,
)
from drake_dex.objects import get_object
from drake_dex.parallel import parallel_map
from drake_dex.perception.symmetry import (
    object_symmetry_group,
    rotation_distances_modulo_symmetry,
)
from drake_dex.planning.grasp import Grasp, load_grasps
from drake_dex.systems.hand_station import check_contact_approximation


def wilson_interval(successes: int, trials: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial proportion."""
    if trials == 0:
        return (float("nan"), float("nan"))
    p = successes / trials
    denominator = 1 + z**2 / trials
    center = (p + z**2 / (2 * trials)) / denominator
    half = z * np.sqrt(p * (1 - p) / trials + z**2 / (4 * trials**2)) / denominator
    return (float(center - half), float(center + half))


def mean_interval(values: np.ndarray, resamples: int = 9999) -> tuple[float, float]:
    """95 % percentile-bootstrap interval of a mean (scipy.stats.bootstrap, fixed seed).

    Unlike the normal approximation it stays inside the values' range, so an interval of
    times to goal is never negative when few trials reach the goal."""
    from scipy.stats import bootstrap

    values = np.asarray(values, float)
    if len(values) < 2:
        return (float("nan"), float("nan"))
    if np.all(values == values[0]):
        return (float(values[0]), float(values[0]))
    interval = bootstrap(
        (values,),
        np.mean,
        n_resamples=resamples,
        method="percentile",
        rng=np.random.default_rng(0),
    ).confidence_interval
    return (float(interval.low), float(interval.high))


@dataclass(frozen=True)
class TrialEnvOverrides:
    """How the trials' env differs from the agent's training env; each None: the agent's."""

    model_tracking: ModelTrackingConfig | None = None
    """With settings, the trials' tactile estimate is the model tracker's, a particle filter
    with the simulator as its model (`InHandEnvConfig.model_tracking`); None: the agent's
    learned estimator's."""
    vision_noise: tuple[float, float] | None = None
    """[m], [rad] the vision error of each trial's start, the estimate the tactile side
    starts from (`RandomizationConfig.initial_pose_noise`: position std per coordinate,
    rotation angle std); None: the env's (0.003 m, 0.03 rad); (0, 0) starts from the true
    pose. The trials draw the same grasps, goals and physics whatever it is."""
    contact_approximation: str | None = None
    """The plant's discrete contact approximation for every trial, the env's and its model
    copies' (`InHandEnvConfig.contact_approximation`: sap | lagged | similar); None: the
    agent's env's (every committed agent's is "sap")."""

    def __post_init__(self) -> None:
        noise = self.vision_noise
        if noise is not None and not (
            len(noise) == 2 and all(np.isfinite(value) and value >= 0 for value in noise)
        ):
            raise ValueError(
                "vision_noise must be (position [m], rotation [rad]), each finite and >= 0; "
                f"got {noise}"
            )
        if self.contact_approximation is not None:
            check_contact_approximation(self.contact_approximation)

    def apply(self, config: InHandEnvConfig) -> None:
        """Sets the overridden fields of `config` (the agent's env config, copied)."""
        if self.model_tracking is not None:
            config.model_tracking, config.tracking = True, self.model_tracking
        if self.vision_noise is not None:
            config.randomization.initial_pose_noise = list(self.vision_noise)
        if self.contact_approximation is not None:
            config.contact_approximation = self.contact_approximation

    def summary(self, prefix: str = "") -> dict:
        """The overrides as JSON values under `prefix` + their field names."""
        tracking = self.model_tracking
        return {
            prefix + "model_tracking": None if tracking is None else asdict(tracking),
            prefix + "vision_noise": None if self.vision_noise is None else list(self.vision_noise),
            prefix + "contact_approximation": self.contact_approximation,
        }


NO_ENV_OVERRIDES = TrialEnvOverrides()  # the trials run in the agent's own env


def evaluation_env_config(
    agent: InHandAgent,
    num_copies: int,
    seed: int,
    success_at_timeout: bool = False,
    env_overrides: TrialEnvOverrides = NO_ENV_OVERRIDES,
) -> InHandEnvConfig:
    """The agent's env with one goal a trial and the curriculum frozen; `success_at_timeout`:
    the goal is judged after its 10 s (the paper's protocol), not at the first entry;
    `env_overrides`: how the trials' env differs from the agent's."""
    config = yaml_load_typed(
        schema=InHandEnvConfig, data=yaml_dump_typed(agent.config.env), defaults=InHandEnvConfig()
    )
    config.num_copies = num_copies
    config.seed = seed
    config.max_goals = 1
    config.curriculum.step = 0.0
    config.success_at_timeout = success_at_timeout
    env_overrides.apply(config)
    return config


def run_scripted(
    env: InHandEnv,
    policy: Callable[[np.ndarray], np.ndarray] | None,
    scripted: list[tuple[int, np.ndarray]],
    seed: int,
    progress: bool = True,
    gamma_dense: float = 0.99,
    gamma_sparse: float = 0.99,
    on_step: Callable[[StepBatch], None] | None = None,
    step_counts: Callable[[], dict[str, np.ndarray]] | None = None,
) -> dict[str, np.ndarray]:
    """Runs scripted (grasp index, R_HG) single-goal trials in one env.

    Args:
        env: The environment (its copies take the trials in order).
        policy: `policy(policy_obs) -> actions`, or None to hold the grasp's targets.
        scripted: The trials.
        seed: Reset seed (randomisation and the vision error of the initial estimate).
        progress: Show a tqdm bar.
        gamma_dense, gamma_sparse: Discounts of the returns below (the critic's).
        on_step: Called with every step's batch, until the last trial has ended (copies
            whose trial ended run unscripted episodes meanwhile).
        step_counts: Called after every step: named per-copy counts (num_envs,) of what the
            policy did in that step (`PredictiveSampling.step_counts`), summed over each
            trial's steps into the outcome of that name.

    Returns:
        Per-trial arrays "success", "drop", "time_to_goal" [s] (when the object first came
        within the success angle, also under `success_at_timeout`; nan where not a success),
        "estimator_rotation_error" [rad], "friction_error" (|the tactile friction estimate -
        the episode's|, `InHandEnv.friction_estimate`), the true and estimated orientations
        "R_HO" and "R_HO_estimate" (n, 3, 3), all at the end of the trial, and the discounted
        returns "return_dense" and "return_sparse" from its start: what v_dense and v_sparse
        at t = 0 estimate for this one-goal trial; "steps", its policy steps; and
        `step_counts`' sums.
    """
    env.set_coupling(0.0)
    env.set_trials(scripted)
    batch = env.reset(seed)
    n = len(scripted)
    success, drop, done = np.zeros(n, bool), np.zeros(n, bool), np.zeros(n, bool)
    time_to_goal, error = np.full(n, np.nan), np.full(n, np.nan)
    friction_error = np.full(n, np.nan)
    R_HO, R_HO_estimate = np.zeros((n, 3, 3)), np.zeros((n, 3, 3))
    return_dense, return_sparse = np.zeros(n), np.zeros(n)
    running_dense, running_sparse = np.zeros(env.num_envs), np.zeros(env.num_envs)
    steps = np.zeros(env.num_envs)  # policy steps of each copy's episode so far
    trial_steps = np.zeros(n)
    running_counts: dict[str, np.ndarray] = {}  # each copy's episode's sums so far
    counts: dict[str, np.ndarray] = {}
    hold = np.zeros((env.num_envs, env.action_dim))
    bar = tqdm(total=n, desc="trials", disable=not progress)
    while not done.all():
        batch = env.step(hold if policy is None else policy(batch.policy_obs))
        if on_step is not None:
            on_step(batch)
        running_dense += gamma_dense**steps * batch.reward_dense
        running_sparse += gamma_sparse**steps * batch.reward_sparse
        steps += 1
        for name, count in (step_counts() if step_counts is not None else {}).items():
            running_counts.setdefault(name, np.zeros(env.num_envs))
            counts.setdefault(name, np.zeros(n))
            running_counts[name] += count
        for i in np.flatnonzero(batch.terminated | batch.truncated):
            t = int(batch.info["info/trial"][i])
            ended_dense, ended_sparse, ended_steps = running_dense[i], running_sparse[i], steps[i]
            ended_counts = {name: running[i] for name, running in running_counts.items()}
            running_dense[i] = running_sparse[i] = steps[i] = 0.0
            for running in running_counts.values():
                running[i] = 0.0
            if t >= 0 and not done[t]:
                done[t] = True
                return_dense[t], return_sparse[t] = ended_dense, ended_sparse
                trial_steps[t] = ended_steps
                for name, ended in ended_counts.items():
                    counts[name][t] = ended
                success[t] = bool(batch.info["success"][i])
                drop[t] = bool(batch.info["drop"][i])
                error[t] = batch.info["info/estimator_rotation_error"][i]
                friction_error[t] = batch.info["info/friction_error"][i]
                R_HO[t] = from_6d(batch.info["estimator/true_pose"][i, 3:])
                R_HO_estimate[t] = from_6d(batch.info["estimator/pose_after"][i, 3:])
                if success[t]:
                    time_to_goal[t] = batch.info["info/first_entry_time"][i]
                bar.update(1)
    bar.close()
    return {
        "success": success,
        "drop": drop,
        "time_to_goal": time_to_goal,
        "estimator_rotation_error": error,
        "friction_error": friction_error,
        "R_HO": R_HO,
        "R_HO_estimate": R_HO_estimate,
        "return_dense": return_dense,
        "return_sparse": return_sparse,
        "steps": trial_steps,
        **counts,
    }


TRIAL_POLICIES = ("agent", "hold-still", *IN_GRASP_POLICIES, REACH_FOLLOWING, PREDICTIVE_SAMPLING)


@dataclass(frozen=True)
class TrialChunk:
    """A fixed group of scripted trials, run in one env from the chunk's own seed.

    The chunks, not the workers, fix which trials share an env and a seed, so the outcomes
    are the same for any number of workers and on either backend.
    """

    agent: str  # agent name or folder
    object_name: str
    num_copies: int
    seed: int
    trials: tuple[tuple[int, np.ndarray], ...]  # (grasp index, R_HG)
    policy: str = "agent"  # one of TRIAL_POLICIES
    success_at_timeout: bool = False  # judge the goal after its 10 s (the paper's protocol)
    in_grasp: InGraspConfig = DEFAULT_IN_GRASP  # gains of the scripted rotation (its policies)
    reach_following: ReachFollowingConfig = DEFAULT_REACH_FOLLOWING  # (its policy's)
    predictive_sampling: PredictiveSamplingConfig = field(  # (its policy's)
        default_factory=PredictiveSamplingConfig
    )
    stop_angle: float = 0.0  # [rad] the agent stops while the estimate is this near (0: off)
    estimator_state: dict | None = None  # weights the env's estimator runs (None: the agent's)
    env_overrides: TrialEnvOverrides = NO_ENV_OVERRIDES

    def digest(self, files_digest: str) -> str:
        """A hex digest of everything that fixes this chunk's outcomes: its fields, its
        trials, the estimator weights it runs and `files_digest` (`digest_files` of the
        agent's weights, config and grasps, so an agent retrained under the same name gets
        new digests, and `source_digest`, so other code does too)."""
        digest = hashlib.sha256(files_digest.encode())
        for member in fields(self):
            value = getattr(self, member.name)
            if member.name == "trials":
                for grasp, R_HG in value:
                    digest.update(f"{int(grasp)}".encode())
                    digest.update(np.ascontiguousarray(R_HG, float).tobytes())
            elif member.name == "estimator_state" and value is not None:
                for name in sorted(value):
                    digest.update(name.encode())
                    digest.update(np.ascontiguousarray(value[name].cpu().numpy()).tobytes())
            else:
                digest.update(f"{member.name}={value!r};".encode())
        return digest.hexdigest()


@functools.cache
def source_digest() -> str:
    """A hex digest of drake_dex's Python source: a chunk cached by other code is not reused."""
    package = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for file in sorted(package.rglob("*.py")):
        digest.update(file.relative_to(package).as_posix().encode())
        digest.update(file.read_bytes())
    return digest.hexdigest()


def digest_files(files: list[Path]) -> str:
    """A hex digest of the bytes of `files` (a folder stands for the files in it)."""
    digest = hashlib.sha256()
    for path in map(Path, files):
        for file in sorted(path.rglob("*")) if path.is_dir() else [path]:
            if file.is_file():
                digest.update(file.read_bytes())
    return digest.hexdigest()


def make_trial_policy(
    agent: InHandAgent,
    env: InHandEnv,
    policy: str,
    in_grasp: InGraspConfig,
    stop_angle: float,
    reach_following: ReachFollowingConfig = DEFAULT_REACH_FOLLOWING,
    predictive_sampling: PredictiveSamplingConfig = DEFAULT_PREDICTIVE_SAMPLING,
) -> Callable[[np.ndarray], np.ndarray] | None:
    """The callable that acts in `env` for one of TRIAL_POLICIES: the agent (stopping at
    `stop_angle` when it is positive), the scripted rotation with gains `in_grasp`, the reach
    follower with `reach_following`, the sampling planner with `predictive_sampling`, or None
    for holding still."""
    if policy == "agent":
        return StopAtGoal(agent.act, stop_angle) if stop_angle else agent.act
    if policy in IN_GRASP_POLICIES:
        return InGraspRotation(env, replace(in_grasp, pose_source=IN_GRASP_POLICIES[policy]))
    if policy == REACH_FOLLOWING:
        return ReachFollowing(env, reach_following)
    if policy == PREDICTIVE_SAMPLING:
        return PredictiveSampling(env, predictive_sampling)
    return None


_CHUNK_ENVIRONMENTS: dict[tuple, tuple[InHandAgent, InHandEnv]] = {}  # by `chunk_environment`'s key


def chunk_environment(chunk: TrialChunk) -> tuple[InHandAgent, InHandEnv]:
    """The chunk's agent and env, its estimator running `chunk.estimator_state` (a worker
    builds each agent and env once and reuses them)."""
    key = (
        chunk.agent,
        chunk.object_name,
        chunk.num_copies,
        chunk.success_at_timeout,
        repr(chunk.env_overrides),
    )
    if key not in _CHUNK_ENVIRONMENTS:
        agent = InHandAgent.load(chunk.agent)
        env_config = evaluation_env_config(
            agent,
            chunk.num_copies,
            0,
            chunk.success_at_timeout,
            chunk.env_overrides,
        )
        env_config.object = chunk.object_name
        env_config.grasps = str(agent.grasp_file(chunk.object_name))
        _CHUNK_ENVIRONMENTS[key] = (agent, InHandEnv(env_config))
    agent, env = _CHUNK_ENVIRONMENTS[key]
    env.set_estimator_state(chunk.estimator_state or agent.estimator.state_dict())
    return agent, env


def run_trial_chunk(
    chunk: TrialChunk, on_step: Callable[[StepBatch], None] | None = None
) -> dict[str, np.ndarray]:
    """Outcomes of one chunk (see `run_scripted` for `on_step`)."""
    agent, env = chunk_environment(chunk)
    policy = make_trial_policy(
        agent,
        env,
        chunk.policy,
        chunk.in_grasp,
        chunk.stop_angle,
        chunk.reach_following,
        chunk.predictive_sampling,
    )
    ppo = agent.config.ppo
    return run_scripted(
        env,
        policy,
        list(chunk.trials),
        chunk.seed,
        progress=False,
        gamma_dense=ppo.gamma_dense,
        gamma_sparse=ppo.gamma_sparse,
        on_step=on_step,
        step_counts=getattr(policy, "step_counts", None),  # a policy that reports them
    )


@dataclass(frozen=True)
class TrialRunOptions:
    """How trials are run: env copies, chunking, and where the chunks go."""

    num_copies: int = 8  # env copies per worker
    chunk_size: int = 32  # trials per chunk (fixes which trials share an env and a seed)
    workers: int = 2  # processes, or a local Ray instance's CPUs
    backend: str = "processes"  # processes | ray
    ray_address: str | None = None  # Ray cluster (None: RAY_ADDRESS or local)
    progress: bool = True
    env_overrides: TrialEnvOverrides = NO_ENV_OVERRIDES
    """How every trial's env differs from the agent's (model tracking, vision noise, contact
    approximation)."""
    chunk_cache: str | None = None
    """Folder that keeps each finished chunk's outcomes (one .npz, written atomically, named
    by `TrialChunk.digest`) and gives them back instead of running the chunk again: a killed
    run given the same folder resumes where it stopped. The digest includes drake_dex's
    source (`source_digest`): after any code change every chunk runs again."""

    def __post_init__(self) -> None:
        for name in ("num_copies", "chunk_size", "workers"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1; got {getattr(self, name)}")

    def map(
        self, function: Callable, chunks: list, description: str, keys: list[str] | None = None
    ) -> list:
        """`parallel_map(function, chunks)` on these workers and backend, in chunk order.
        With `keys` (one a chunk) and `chunk_cache`, outcomes (dicts of arrays) already in
        the cache are read back and the rest are written there as each chunk finishes."""
        if self.chunk_cache is None or keys is None:
            return self._parallel_map(function, chunks, description)
        paths = [Path(self.chunk_cache) / f"{key}.npz" for key in keys]
        results = [_read_outcomes(path) if path.is_file() else None for path in paths]
        to_run = [i for i, result in enumerate(results) if result is None]

        def keep(index: int, outcomes: dict[str, np.ndarray]) -> None:
            atomic_write(paths[to_run[index]], lambda f: np.savez(f, **outcomes), binary=True)

        ran = self._parallel_map(function, [chunks[i] for i in to_run], description, keep)
        for i, outcomes in zip(to_run, ran, strict=True):
            results[i] = outcomes
        return results

    def _parallel_map(
        self,
        function: Callable,
        chunks: list,
        description: str,
        on_result: Callable[[int, dict], None] | None = None,
    ) -> list:
        return parallel_map(
            function,
            chunks,
            workers=self.workers,
            backend=self.backend,
            ray_address=self.ray_address,
            description=description,
            progress=self.progress,
            on_result=on_result,
        )


def _read_outcomes(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as data:
        return {key: data[key] for key in data.files}


DEFAULT_TRIAL_OPTIONS = TrialRunOptions()


def check_trial_policy(policy: str, stop_angle: float = 0.0) -> None:
    """A clear error unless `policy` is one of TRIAL_POLICIES and a nonzero `stop_angle`
    is valid and the agent's (no scripted policy stops)."""
    if policy not in TRIAL_POLICIES:
        raise ValueError(f"policy={policy!r} must be one of {TRIAL_POLICIES}")
    if stop_angle:
        check_stop_angle(stop_angle)
        if policy != "agent":
            raise ValueError(f"stop_angle is the agent's; the {policy!r} policy has none")


def trial_chunks(
    agent: InHandAgent,
    object_name: str,
    scripted: list[tuple[int, np.ndarray]],
    seed: int,
    options: TrialRunOptions,
    **fields,
) -> list[TrialChunk]:
    """`scripted` in chunks of `options.chunk_size` trials, each with its own seed derived
    from `seed` and its index; `fields`: the other `TrialChunk` fields."""
    size = options.chunk_size
    return [
        TrialChunk(
            agent=str(agent.folder),
            object_name=object_name,
            num_copies=options.num_copies,
            seed=int(np.random.SeedSequence([seed, index]).generate_state(1)[0]),
            trials=tuple(scripted[start : start + size]),
            env_overrides=options.env_overrides,
            **fields,
        )
        for index, start in enumerate(range(0, len(scripted), size))
    ]


def run_trials_parallel(
    agent: InHandAgent,
    object_name: str,
    scripted: list[tuple[int, np.ndarray]],
    seed: int,
    options: TrialRunOptions = DEFAULT_TRIAL_OPTIONS,
    policy: str = "agent",
    success_at_timeout: bool = False,
    in_grasp: InGraspConfig = DEFAULT_IN_GRASP,
    stop_angle: float = 0.0,
    reach_following: ReachFollowingConfig = DEFAULT_REACH_FOLLOWING,
    predictive_sampling: PredictiveSamplingConfig = DEFAULT_PREDICTIVE_SAMPLING,
) -> dict[str, np.ndarray]:
    """Scripted trials split into chunks, run by `parallel_map`; outcomes in the order of
    `scripted` (see `run_scripted`), identical for any `workers` and `backend`.

    `policy`: "agent", "hold-still" (the grasp's targets held), "in-grasp" (the scripted,
    privileged `InGraspRotation`), "in-grasp-estimate" (the same on the tactile estimate) or
    "reach-following" (the privileged `ReachFollowing`, with `reach_following`) or
    "predictive-sampling" (the privileged `PredictiveSampling`, with `predictive_sampling`).
    `success_at_timeout`: a trial succeeds if the object is within the success angle of the
    goal after its 10 s (the paper's protocol), not when it first gets there. `in_grasp`: the
    scripted rotation's gains (its `pose_source` follows `policy`). `stop_angle` [rad]: the
    agent stops while its estimate is this near the goal (`StopAtGoal`; 0: it never stops)."""
    if not scripted:
        raise ValueError("no trials to run")
    check_trial_policy(policy, stop_angle)
    chunks = trial_chunks(
        agent,
        object_name,
        scripted,
        seed,
        options,
        policy=policy,
        success_at_timeout=success_at_timeout,
        in_grasp=in_grasp,
        stop_angle=stop_angle,
        reach_following=reach_following,
        predictive_sampling=predictive_sampling,
    )
    keys = None
    if options.chunk_cache:
        files = [agent.folder / name for name in ("agent.pt", "estimator.pt", "config.yaml")]
        files_digest = digest_files([*files, agent.grasp_file(object_name)]) + source_digest()
        keys = [chunk.digest(files_digest) for chunk in chunks]
    results = options.map(run_trial_chunk, chunks, f"{object_name} {policy} trials", keys)
    return {key: np.concatenate([r[key] for r in results]) for key in results[0]}


def summarize(outcomes: dict[str, np.ndarray]) -> dict:
    """Rates with 95 % Wilson intervals, mean time to goal with its interval, and the
    estimator's median rotation error at the end of the trials (all, and those that kept
    the object: a dropped object falls away from the estimate)."""
    success, drop = outcomes["success"], outcomes["drop"]
    n = len(success)
    reached = outcomes["time_to_goal"][success]
    return {
        "trials": n,
        "success_rate": float(success.mean()),
        "success_rate_ci95": wilson_interval(int(success.sum()), n),
        "drop_rate": float(drop.mean()),
        "drop_rate_ci95": wilson_interval(int(drop.sum()), n),
        "time_to_goal_s": float(reached.mean()) if len(reached) else float("nan"),
        "time_to_goal_s_ci95": mean_interval(reached),
        "estimator_rot_err_median_rad": float(np.median(outcomes["estimator_rotation_error"])),
        "estimator_rot_err_median_rad_held": float(
            np.median(outcomes["estimator_rotation_error"][~drop]) if (~drop).any() else np.nan
        ),
    }


def draw_trials(
    grasps: list[Grasp],
    trials: int,
    rng: np.random.Generator,
    goal_angles: tuple[float, float] | None = None,
) -> list[tuple[int, np.ndarray]]:
    """(grasp index, R_HG) trials: a random grasp each and a goal uniform on SO(3), or, with
    `goal_angles` (min, max) [rad], uniform among the rotations that far from the grasp's
    object orientation R_HO."""
    if goal_angles is not None and not 0.0 <= goal_angles[0] < goal_angles[1] <= MAX_GOAL_ANGLE:
        raise ValueError(
            f"goal_angles={goal_angles} must satisfy 0 <= min < max <= pi (3.1416 passes)"
        )
    chosen = rng.integers(len(grasps), size=trials)
    if goal_angles is None:
        goals = uniform_rotations(rng, trials)
    else:
        R_HO = np.stack([grasps[g].X_HO.rotation().matrix() for g in chosen])
        goals = rotations_within(rng, R_HO, goal_angles[1], goal_angles[0])
    return [(int(g), R_HG) for g, R_HG in zip(chosen, goals, strict=True)]


def evaluation_trials(
    agent: InHandAgent,
    object_name: str,
    trials: int,
    seed: int,
    goal_angles: tuple[float, float] | None = None,
) -> tuple[list[Grasp], list[tuple[int, np.ndarray]]]:
    """The object's stable grasps for the agent and the trials `inhand eval` runs for this
    trial count, seed and goal angles (`draw_trials`): `inhand trace` and `inhand reach`
    follow the same trials, row for row."""
    grasps = load_grasps(agent.grasp_file(object_name), stable_only=True)
    return grasps, draw_trials(grasps, trials, np.random.default_rng(seed), goal_angles)


def goal_angles_from_grasps(
    grasps: list[Grasp], scripted: list[tuple[int, np.ndarray]]
) -> np.ndarray:
    """Each trial's goal angle [rad] from its grasp's object orientation R_HO."""
    return np.array(
        [rotation_distance(grasps[g].X_HO.rotation().matrix(), R_HG) for g, R_HG in scripted]
    )


GOAL_ANGLE_BINS = (0.0, 0.8, 1.6, 2.4, np.pi)
"""[rad] Edges of the goal-angle bins `by_goal_angle` reports (the first is the curriculum's
band; beyond 1.6 rad no in-grasp agent has reached a goal)."""


def goal_angle_bins(goal_angles: np.ndarray, edges=GOAL_ANGLE_BINS) -> np.ndarray:
    """Each goal angle's bin index i, [edges[i], edges[i + 1]) (the last bin includes pi)."""
    return np.clip(np.searchsorted(edges, goal_angles, side="right") - 1, 0, len(edges) - 2)


def by_goal_angle(
    outcomes: dict[str, np.ndarray], goal_angles: np.ndarray, edges=GOAL_ANGLE_BINS
) -> list[dict]:
    """The rate of each boolean outcome (`KEY_rate`, with its 95 % Wilson interval
    `KEY_rate_ci95`) over the trials in each goal-angle bin [edges[i], edges[i + 1]) (the
    last bin includes pi)."""
    bins = goal_angle_bins(goal_angles, edges)
    rows = []
    for i in range(len(edges) - 1):
        in_bin = bins == i
        row: dict = {
            "goal_angle_rad": [float(edges[i]), float(edges[i + 1])],
            "trials": int(in_bin.sum()),
        }
        for key, values in outcomes.items():
            chosen = np.asarray(values, bool)[in_bin]
            row[f"{key}_rate"] = float(chosen.mean()) if len(chosen) else float("nan")
            row[f"{key}_rate_ci95"] = wilson_interval(int(chosen.sum()), len(chosen))
        rows.append(row)
    return rows


def trial_rows(
    grasps: list[Grasp],
    scripted: list[tuple[int, np.ndarray]],
    passes: dict[str, dict[str, np.ndarray]],
) -> list[dict]:
    """One row per trial: its index, grasp, goal angle [rad] from the grasp's object
    orientation, and for each pass (`run_trials_parallel` outcomes on these trials, by
    column prefix) `PREFIX_success`, `_drop`, `_time_to_goal_s` and `_estimator_error_rad`."""
    rows = []
    angles = goal_angles_from_grasps(grasps, scripted)
    for t, (g, _) in enumerate(scripted):
        row = {"trial": t, "grasp": g, "goal_angle_rad": float(angles[t])}
        for prefix, outcomes in passes.items():
            row[f"{prefix}_success"] = int(outcomes["success"][t])
            row[f"{prefix}_drop"] = int(outcomes["drop"][t])
            row[f"{prefix}_time_to_goal_s"] = outcomes["time_to_goal"][t]
            row[f"{prefix}_estimator_error_rad"] = outcomes["estimator_rotation_error"][t]
        rows.append(row)
    return rows


AT_TAU_KEYS = {
    "success_rate": "success_at_tau_rate",
    "success_rate_ci95": "success_at_tau_rate_ci95",
    "drop_rate": "success_at_tau_drop_rate",
    "time_to_goal_s": "success_at_tau_time_to_goal_s",
}
"""`summarize`'s keys and their names in `evaluate_agent(success_at_tau=True)`'s summary."""


def evaluate_agent(
    agent_name: str,
    trials: int,
    seed: int,
    options: TrialRunOptions = DEFAULT_TRIAL_OPTIONS,
    object_name: str | None = None,
    goal_angles: tuple[float, float] | None = None,
    in_grasp_baseline: bool = False,
    success_at_tau: bool = False,
    in_grasp: InGraspConfig = DEFAULT_IN_GRASP,
    stop_angle: float = 0.0,
    trials_csv: Path | None = None,
) -> dict:
    """The issue's metrics for an agent and for holding still, on the same trials: a random
    stable grasp of the object (default: the agent's) and a goal uniform on SO(3) each, or,
    with `goal_angles` (min, max) [rad], uniform among the rotations that far from the
    grasp's object orientation (the training curriculum's goals). With `in_grasp_baseline`,
    also the scripted in-grasp rotation that sees the true pose (`in_grasp_*` keys) and the
    same on the tactile estimate (`in_grasp_estimate_*`). With `success_at_tau`, also the
    agent and holding still on the same trials judged by the paper's protocol, within the
    success angle after the 10 s (`success_at_tau_*`, `hold_still_success_at_tau_*`, and
    with `in_grasp_baseline` `in_grasp_success_at_tau_*`, `in_grasp_estimate_success_at_tau_*`).
    `in_grasp`: the scripted rotation's gains (recorded under "in_grasp_config"). `stop_angle`
    [rad]: the agent stops while its estimate is this near the goal (`StopAtGoal`; 0: never).
    `trials_csv`: also every trial's outcomes there, one row per trial (`trial_rows`).
    `by_goal_angle` (and `success_at_tau_by_goal_angle`): the agent's rates in bins of the
    goal's angle from the grasp's orientation (`GOAL_ANGLE_BINS`)."""
    if trials < 1:
        raise ValueError(f"trials must be at least 1; got {trials}")
    agent = InHandAgent.load(agent_name)
    name = object_name or agent.object_name
    if name == SHAPES:
        raise ValueError("the shape agent is evaluated on one named object: give --object NAME")
    grasps, scripted = evaluation_trials(agent, name, trials, seed, goal_angles)
    policy = run_trials_parallel(agent, name, scripted, seed, options, stop_angle=stop_angle)
    hold = run_trials_parallel(agent, name, scripted, seed, options, policy="hold-still")
    # Outcomes by trial_rows' column prefix: the policy's name, with "_at_tau" at tau.
    passes = {"agent": policy, "hold_still": hold}
    summary = summarize(policy)
    group = object_symmetry_group(get_object(name))
    errors_modulo = rotation_distances_modulo_symmetry(
        policy["R_HO"], policy["R_HO_estimate"], group
    )
    summary["estimator_rot_err_modulo_symmetry_median_rad"] = float(np.median(errors_modulo))
    held = summarize(hold)
    summary["hold_still_success_rate"] = held["success_rate"]
    summary["hold_still_success_rate_ci95"] = held["success_rate_ci95"]
    summary["hold_still_drop_rate"] = held["drop_rate"]
    goal_angles_rad = goal_angles_from_grasps(grasps, scripted)
    summary["by_goal_angle"] = by_goal_angle(
        {"success": policy["success"], "drop": policy["drop"]}, goal_angles_rad
    )
    # (key prefix, policy) of the scripted rotations: in_grasp_*, in_grasp_estimate_*.
    baselines = (
        [(policy_name.replace("-", "_") + "_", policy_name) for policy_name in IN_GRASP_POLICIES]
        if in_grasp_baseline
        else []
    )
    for prefix, policy_name in baselines:
        outcomes = run_trials_parallel(
            agent, name, scripted, seed, options, policy=policy_name, in_grasp=in_grasp
        )
        passes[policy_name.replace("-", "_")] = outcomes
        scripted_rotation = summarize(outcomes)
        for key in ("success_rate", "success_rate_ci95", "drop_rate"):
            summary[prefix + key] = scripted_rotation[key]
    if success_at_tau:
        for prefix, policy_name in [("", "agent"), ("hold_still_", "hold-still"), *baselines]:
            outcomes = run_trials_parallel(
                agent,
                name,
                scripted,
                seed,
                options,
                policy_name,
                success_at_timeout=True,
                in_grasp=in_grasp,
                stop_angle=stop_angle if policy_name == "agent" else 0.0,
            )
            passes[policy_name.replace("-", "_") + "_at_tau"] = outcomes
            at_tau = summarize(outcomes)
            for key, at_tau_key in AT_TAU_KEYS.items():
                summary[prefix + at_tau_key] = at_tau[key]
            if policy_name == "agent":
                summary["success_at_tau_by_goal_angle"] = by_goal_angle(
                    {"success": outcomes["success"], "drop": outcomes["drop"]}, goal_angles_rad
                )
    if trials_csv is not None:
        write_rows_csv(trials_csv, trial_rows(grasps, scripted, passes))
    if in_grasp_baseline:
        # Every gain (each baseline run sets its own pose_source from its policy).
        summary["in_grasp_config"] = {
            key: value for key, value in asdict(in_grasp).items() if key != "pose_source"
        }
    summary["agent"] = agent.name
    summary.update(options.env_overrides.summary())
    summary["stop_angle"] = stop_angle
    summary["object"] = name
    summary["seed"] = seed
    summary["goals"] = "uniform" if goal_angles is None else list(goal_angles)
    summary["success_modulo_symmetry"] = agent.config.env.success_modulo_symmetry
    return summary
