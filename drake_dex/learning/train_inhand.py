"""Training the in-hand agent: PPO over the Drake environment in worker processes, with the
ECRL pose estimator trained between rollouts on the rollouts' true poses.

`drake-dex inhand train --config models/agents/cuboid/config.yaml --run-dir runs/cuboid`
resumes from `run_dir/checkpoint.pt` when present, so a killed run continues. With
`init_agent`, a new run starts from a committed agent's actor, critic and estimator (a run
folder that is gone can be continued from its export).

With `teacher: in-grasp`, each worker also runs the privileged scripted rotation
(`InGraspRotation`) in the states the student visits, and PPO's imitation term
(`ppo.imitation_coef`) pulls the student's actions toward it. With `teacher:
predictive-sampling`, the teacher is the sampling planner (`PredictiveSampling`, settings
`teacher_sampling`), which is costly: it labels only the first `teacher_copies` copies of each
worker. With `teacher_drives: true` those copies act on the teacher's action instead of the
student's (behaviour cloning of the teacher's own trajectories, whose past actions the student
sees in its joint targets; PPO learns from the other copies only). The student still sees only
its own observations; the teacher is used in training only, never by an exported agent.
"""

from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from drake_dex.assets import agent_folder
from drake_dex.config_io import load_config
from drake_dex.io import atomic_write, write_text
from drake_dex.learning.batched_env import SubprocessBatchedEnv
from drake_dex.learning.estimator import (
    FIT_STAT_NAMES,
    PoseEstimator,
    PoseSequences,
    coupling_rho,
    fit_sequences,
    make_optimizer,
)
from drake_dex.learning.in_grasp import (
    DEFAULT_IN_GRASP,
    IN_GRASP_POLICIES,
    InGraspConfig,
    InGraspRotation,
)
from drake_dex.learning.inhand_env import InHandEnv, InHandEnvConfig
from drake_dex.learning.ppo import PPOConfig, RolloutInfo, TrainCallback, train
from drake_dex.learning.predictive_sampling import (
    DEFAULT_PREDICTIVE_SAMPLING,
    PREDICTIVE_SAMPLING,
    PredictiveSampling,
    PredictiveSamplingConfig,
)
from drake_dex.learning.rollout import Teacher

TEACHERS = ("", *IN_GRASP_POLICIES, PREDICTIVE_SAMPLING)
"""Teachers a run can imitate ("" = none): the scripted in-grasp rotation on the true pose
(privileged) or on the tactile estimate the student sees too, or the sampling planner
(privileged)."""

if TYPE_CHECKING:
    from drake_dex.learning.ray_env import RayBatchedEnv


@dataclass
class InHandTrainConfig:
    """Everything a training run needs (saved beside its checkpoints)."""

    env: InHandEnvConfig = field(default_factory=InHandEnvConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    workers: int = 2  # worker processes (or Ray actors), each with `env.num_copies` copies
    backend: str = "processes"  # processes | ray (rollout workers as Ray actors)
    ray_address: str = ""  # Ray cluster address; "" = RAY_ADDRESS or a local instance
    teacher: str = ""  # one of TEACHERS: labels for ppo.imitation_coef
    teacher_hold_angle: float = 0.0  # [rad] the teacher holds still this near the goal
    teacher_squeeze_gain: float = 0.0  # [1/s] the teacher's InGraspConfig.squeeze_gain
    teacher_sampling: PredictiveSamplingConfig = field(default_factory=PredictiveSamplingConfig)
    """The sampling teacher's settings (`teacher: predictive-sampling`); its `seed` is added
    to each worker's env seed, so the workers' noise differs."""
    teacher_copies: int = 0  # copies a worker the sampling teacher labels (0: all)
    teacher_drives: bool = False  # the labelled copies act on the teacher's action
    init_agent: str = ""  # agent (name under models/agents, or folder) a new run starts from

    def init_agent_folder(self) -> Path | None:
        """The folder of `init_agent` (None without one); an error names a missing agent."""
        if not self.init_agent:
            return None
        return agent_folder(self.init_agent, ("agent.pt", "estimator.pt"), role="init_agent")

    def teacher_gains(self) -> InGraspConfig:
        """The teacher's InGraspConfig (its pose source follows `teacher`); a bad gain is an
        error naming its `teacher_*` field."""
        try:
            return InGraspConfig(
                hold_angle=self.teacher_hold_angle, squeeze_gain=self.teacher_squeeze_gain
            )
        except ValueError as error:  # InGraspConfig names the field without the prefix
            raise ValueError(f"teacher_{error}") from None

    def validate_teacher_sampling(self) -> None:
        """Checks `teacher_sampling` (YAML loading does not run its checks); a bad value is
        an error naming its `teacher_sampling.` field."""
        try:
            replace(self.teacher_sampling)
        except ValueError as error:  # PredictiveSamplingConfig names its own fields
            message = str(error).replace("PredictiveSamplingConfig.", "teacher_sampling.")
            message = message.replace("needs warm_start", "needs teacher_sampling.warm_start")
            raise ValueError(message) from None

    def validate(self) -> None:
        if self.backend not in ("processes", "ray"):
            raise ValueError(f"backend {self.backend!r} unknown; use processes or ray")
        if self.teacher not in TEACHERS:
            raise ValueError(f"teacher {self.teacher!r} unknown; use one of {list(TEACHERS)}")
        if self.ppo.imitation_coef > 0 and not self.teacher:
            raise ValueError(
                f"ppo.imitation_coef={self.ppo.imitation_coef} needs a teacher; set teacher: "
                "in-grasp (or imitation_coef: 0)"
            )
        if self.workers < 1:
            raise ValueError(f"workers={self.workers} must be at least 1")
        self.teacher_gains()
        self.validate_teacher_sampling()
        if not 0 <= self.teacher_copies <= self.env.num_copies:
            raise ValueError(
                f"teacher_copies={self.teacher_copies} must be in 0..env.num_copies "
                f"({self.env.num_copies}; 0: all)"
            )
        if self.teacher_drives and not (
            self.teacher == PREDICTIVE_SAMPLING and 0 < self.teacher_copies < self.env.num_copies
        ):
            raise ValueError(
                f"teacher_drives=True needs teacher: {PREDICTIVE_SAMPLING} with teacher_copies "
                f"in 1..{self.env.num_copies - 1} (env.num_copies - 1), so that the student "
                f"drives the other copies; got teacher {self.teacher!r}, teacher_copies "
                f"{self.teacher_copies}"
            )
        self.init_agent_folder()
        self.env.validate()
        self.ppo.validate()


def load_train_config(path: Path | None, overrides: str | None = None) -> InHandTrainConfig:
    """Loads an InHandTrainConfig from YAML (file, then overrides); unknown keys are errors."""
    config = load_config(InHandTrainConfig, path, overrides, "training config")
    config.validate()
    return config


def make_batched_env(config: InHandTrainConfig) -> "SubprocessBatchedEnv | RayBatchedEnv":
    """The rollout workers: processes here, or Ray actors anywhere on a cluster."""
    factory = _EnvFactory(
        config.env,
        config.teacher,
        config.teacher_gains(),
        config.teacher_sampling,
        config.teacher_copies,
        config.teacher_drives,
    )
    if config.backend == "ray":
        from drake_dex.learning.ray_env import RayBatchedEnv

        return RayBatchedEnv(
            factory, config.workers, seed=config.ppo.seed, address=config.ray_address or None
        )
    return SubprocessBatchedEnv(factory, config.workers, seed=config.ppo.seed)


class _EnvFactory:
    """Picklable factory: worker w gets copies seeded from (seed, w), and the named teacher."""

    def __init__(
        self,
        config: InHandEnvConfig,
        teacher: str = "",
        teacher_gains: InGraspConfig = DEFAULT_IN_GRASP,
        teacher_sampling: PredictiveSamplingConfig = DEFAULT_PREDICTIVE_SAMPLING,
        teacher_copies: int = 0,
        teacher_drives: bool = False,
    ):
        self.config, self.teacher, self.teacher_gains = config, teacher, teacher_gains
        self.teacher_sampling, self.teacher_copies = teacher_sampling, teacher_copies
        self.teacher_drives = teacher_drives

    def make_teacher(self, env: InHandEnv) -> Teacher | None:
        if not self.teacher:
            return None
        if self.teacher == PREDICTIVE_SAMPLING:
            copies = range(self.teacher_copies) if self.teacher_copies else None
            sampling = replace(  # noise per worker
                self.teacher_sampling, seed=self.teacher_sampling.seed + env.config.seed
            )
            return PredictiveSampling(env, sampling, copies)
        pose_source = IN_GRASP_POLICIES[self.teacher]
        return InGraspRotation(env, replace(self.teacher_gains, pose_source=pose_source))

    def __call__(self, worker_index: int, seed: int) -> InHandEnv:
        env_config = yaml_load_typed(
            schema=InHandEnvConfig, data=yaml_dump_typed(self.config), defaults=InHandEnvConfig()
        )
        env_config.seed = seed * 1000 + worker_index
        env_config.copy_offset = worker_index * env_config.num_copies  # shapes: other objects
        return InHandEnv(env_config)


class EstimatorCoupling(TrainCallback):
    """ECRL: fits the estimator on the recent rollouts, sends it to the envs, decays rho.

    The fit runs in a background thread while PPO updates and the next rollout is collected
    (the workers would otherwise idle through it); its weights reach the envs at the next
    rollout's end, so a rollout runs the estimator fitted two rollouts before (one at the
    first). Each iteration logs the statistics of the fit that just finished (NaN when none
    did). It also logs the envs' goal-angle curriculum. `state_dict` waits for a running fit
    and sends its weights at once, and stores each worker's curriculum, so a run resumed from
    a checkpoint continues exactly as the uninterrupted run does (checkpoints written before
    the curriculum was stored resume at `curriculum.start_angle`). `initial_estimator`: the
    weights (`estimator.pt`) a new run starts from.
    """

    def __init__(
        self,
        env: "SubprocessBatchedEnv | RayBatchedEnv",
        config: InHandEnvConfig,
        seed: int,
        initial_estimator: Path | None = None,
    ):
        self._env = env
        self.estimator = PoseEstimator(
            config.estimator, generator=torch.Generator().manual_seed(seed)
        )
        if initial_estimator is not None:
            try:
                self.estimator.load_state_dict(torch.load(initial_estimator, weights_only=True))
            except RuntimeError as error:
                raise ValueError(
                    f"{initial_estimator} does not fit env.estimator {config.estimator}: {error}"
                ) from None
        self._optimizer = make_optimizer(self.estimator)
        self._rng = np.random.default_rng(seed)
        self._config = config
        self._replay: deque[PoseSequences] = deque(maxlen=config.estimator.replay_rollouts)
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="estimator_fit")
        self._fit: Future | None = None
        # The first rollouts run these initial weights, not each worker's own draw.
        self._env.call("set_estimator_state", self.estimator.state_dict())

    def _finish_fit(self) -> dict[str, float]:
        """Waits for the running fit, sends its weights to the envs; its statistics."""
        if self._fit is None:
            return {name: float("nan") for name in FIT_STAT_NAMES}
        stats = self._fit.result()
        self._fit = None
        self._env.call(
            "set_estimator_state", {k: v.clone() for k, v in self.estimator.state_dict().items()}
        )
        return stats

    def on_rollout_end(self, rollout: RolloutInfo, iteration: int) -> dict[str, float]:
        stats = self._finish_fit()
        self._replay.append(
            PoseSequences.from_rollout(rollout.info, rollout.terminated | rollout.truncated)
        )
        sequences = PoseSequences.concatenate(list(self._replay))
        self._fit = self._executor.submit(
            fit_sequences, self.estimator, self._optimizer, sequences, self._rng
        )
        rho = coupling_rho(
            iteration, self._config.estimator.rho_0, self._config.estimator.delta_rho
        )
        self._env.call("set_coupling", rho)
        angles = self._env.call("curriculum_angle")
        return {**stats, "charts/rho": rho, "charts/goal_max_angle": float(np.mean(angles))}

    def close(self) -> None:
        """Finishes a running fit (its weights are then in `estimator`)."""
        self._finish_fit()
        self._executor.shutdown()

    def state_dict(self) -> dict[str, Any]:
        self._finish_fit()
        return {
            "estimator": self.estimator.state_dict(),
            "optimizer": self._optimizer.state_dict(),
            "rng": self._rng.bit_generator.state,
            "replay": [_sequences_to_tensors(sequences) for sequences in self._replay],
            "curriculum": self._env.call("curriculum_state"),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.estimator.load_state_dict(state["estimator"])
        self._optimizer.load_state_dict(state["optimizer"])
        self._rng.bit_generator.state = state["rng"]
        self._replay.clear()
        self._replay.extend(_sequences_from_tensors(s) for s in state.get("replay", []))
        self._env.call("set_estimator_state", self.estimator.state_dict())
        if "curriculum" in state:
            self._env.call_each("set_curriculum_state", [(c,) for c in state["curriculum"]])


def _sequences_to_tensors(sequences: PoseSequences) -> dict[str, torch.Tensor | None]:
    """Checkpoints load with weights_only=True: tensors, not numpy arrays."""
    return {
        f.name: None
        if getattr(sequences, f.name) is None
        else torch.from_numpy(np.ascontiguousarray(getattr(sequences, f.name)))
        for f in fields(PoseSequences)
    }


def _sequences_from_tensors(state: dict[str, torch.Tensor | None]) -> PoseSequences:
    return PoseSequences(**{k: None if v is None else v.numpy() for k, v in state.items()})


def train_inhand(config: InHandTrainConfig, run_dir: Path, progress_bar: bool = True):
    """Runs (or resumes) a training run in `run_dir`; returns the trained modules."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    # ppo.train writes its own PPOConfig as config.yaml; the full config goes beside it.
    write_text(run_dir / "train_config.yaml", yaml_dump_typed(config))
    config.validate()
    init = config.init_agent_folder()
    with make_batched_env(config) as env:
        coupling = EstimatorCoupling(
            env, config.env, config.ppo.seed, init / "estimator.pt" if init else None
        )
        try:
            result = train(
                config.ppo,
                env,
                run_dir,
                callbacks=[coupling],
                progress_bar=progress_bar,
                init_export=init / "agent.pt" if init else None,
            )
        finally:
            coupling.close()
        state = coupling.estimator.state_dict()
        atomic_write(run_dir / "estimator.pt", lambda f: torch.save(state, f), binary=True)
    return result, coupling.estimator
