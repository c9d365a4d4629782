"""Training on the Drake environment: the estimator fitted in the background, and a resumed
run that repeats the uninterrupted one exactly."""

import csv
from pathlib import Path

import numpy as np
import pytest
import torch

from drake_dex.learning.rollout import make_collector
from drake_dex.learning.train_inhand import (
    InHandTrainConfig,
    _EnvFactory,
    load_train_config,
    train_inhand,
)


def tiny_config(num_iterations: int) -> InHandTrainConfig:
    config = InHandTrainConfig(workers=1)
    config.env.num_copies = 2
    config.env.estimator.encoder_hidden_sizes = [32]
    config.env.estimator.transition_hidden_sizes = [32]
    config.env.estimator.sigma_hidden_sizes = [16]
    config.env.estimator.replay_rollouts = 2
    config.ppo.num_iterations = num_iterations
    config.ppo.rollout_steps = 4
    config.ppo.minibatch_size = 8
    config.ppo.checkpoint_every = 2
    config.ppo.actor_hidden_sizes = [16]
    config.ppo.critic_hidden_sizes = [16]
    return config


def rows(run_dir: Path) -> list[dict[str, str]]:
    with open(run_dir / "progress.csv") as f:
        # Everything but the wall-clock speed.
        return [
            {k: v for k, v in row.items() if k != "charts/steps_per_s"} for row in csv.DictReader(f)
        ]


def test_resumed_training_repeats_the_uninterrupted_run(tmp_path: Path) -> None:
    _, straight = train_inhand(tiny_config(4), tmp_path / "a", progress_bar=False)
    train_inhand(tiny_config(2), tmp_path / "b", progress_bar=False)
    _, resumed = train_inhand(tiny_config(4), tmp_path / "b", progress_bar=False)

    a, b = rows(tmp_path / "a"), rows(tmp_path / "b")
    assert [row["iteration"] for row in b] == ["0", "1", "2", "3"]
    assert a == b
    # The first fit finishes at the second rollout's end; every later row reports one.
    assert a[0]["estimator/loss"] == "nan" and a[1]["estimator/loss"] != "nan"
    for x, y in zip(straight.state_dict().values(), resumed.state_dict().values(), strict=True):
        assert torch.equal(x, y)
    assert (tmp_path / "a" / "estimator.pt").is_file()

    # The export is a loadable agent whose log ends at its checkpoint.
    from drake_dex.learning.agent import InHandAgent, export_agent

    folder = export_agent(tmp_path / "a", tmp_path / "agents" / "tiny")
    agent = InHandAgent.load(folder)
    assert agent.object_name == "cuboid" and (folder / "learning_curve.png").stat().st_size > 0
    assert [row["iteration"] for row in rows(folder)] == ["0", "1", "2", "3"]
    for x, y in zip(
        agent.estimator.state_dict().values(), straight.state_dict().values(), strict=True
    ):
        assert torch.equal(x, y)


def test_resumed_training_keeps_the_curriculum(tmp_path: Path) -> None:
    def growing(num_iterations: int) -> InHandTrainConfig:
        config = tiny_config(num_iterations)
        config.ppo.rollout_steps = 40  # 2 s a rollout
        config.env.goal_timeout = 1.0  # every copy's goal is judged in each rollout
        # Any judged goal grows the band: a run that restarted the curriculum would log less.
        config.env.curriculum.window = 1
        config.env.curriculum.threshold = -1.0
        return config

    train_inhand(growing(4), tmp_path / "a", progress_bar=False)
    train_inhand(growing(2), tmp_path / "b", progress_bar=False)
    train_inhand(growing(4), tmp_path / "b", progress_bar=False)
    a, b = rows(tmp_path / "a"), rows(tmp_path / "b")
    angles = [float(row["charts/goal_max_angle"]) for row in a]
    assert angles[-1] > angles[1] > growing(4).env.curriculum.start_angle
    assert a == b


def test_training_runs_plot_overlays_logs_and_names_a_short_one(tmp_path):
    from drake_dex.learning.agent import TRAINING_RUN_COLUMNS, plot_training_runs, read_progress

    header = ["charts/env_steps", *(name for name, _ in TRAINING_RUN_COLUMNS)]
    paths = {}
    for label, rows in (("long", 50), ("short", 5)):
        paths[label] = tmp_path / f"{label}.csv"
        with open(paths[label], "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(header)
            writer.writerows([[1024 * (i + 1), 0.3, "", -0.01, 0.25] for i in range(rows)])
    log = read_progress(paths["long"])
    assert log["charts/env_steps"][-1] == 1024 * 50 and np.isnan(log["info/drop"]).all()
    out = plot_training_runs({"long": paths["long"]}, tmp_path / "runs.png")
    assert out.stat().st_size > 0
    with pytest.raises(ValueError, match="run 'short' has 5 rows"):
        plot_training_runs(paths, tmp_path / "both.png")


def test_in_grasp_teacher_labels_the_rollouts_and_bad_teacher_configs_are_named(tmp_path):
    config = tiny_config(1)
    config.teacher, config.ppo.imitation_coef = "in-grasp", 1.0
    train_inhand(config, tmp_path / "taught", progress_bar=False)
    (row,) = rows(tmp_path / "taught")
    # The student's fresh actions are far from the scripted rotation's (12 dims, each ~0.1-1).
    assert float(row["losses/imitation_loss"]) > 0.01

    config.teacher = "oracle"
    with pytest.raises(ValueError, match=r"teacher 'oracle' unknown"):
        config.validate()
    config.teacher = ""
    with pytest.raises(ValueError, match=r"imitation_coef=1.0 needs a teacher"):
        config.validate()
    config.teacher, config.teacher_hold_angle = "in-grasp", -0.1
    with pytest.raises(ValueError, match=r"teacher_hold_angle=-0.1"):
        config.validate()
    config.teacher_hold_angle, config.teacher_squeeze_gain = 0.0, -2.0
    with pytest.raises(ValueError, match=r"teacher_squeeze_gain=-2.0"):
        config.validate()


def test_the_sampling_teacher_labels_its_copies_and_bad_settings_are_named(tmp_path):
    # It labels the first of each worker's two copies; the other's NaN labels stay out of
    # the imitation term (a NaN there would make the loss NaN).
    config = tiny_config(1)
    config.teacher, config.teacher_copies = "predictive-sampling", 1
    config.teacher_sampling.horizon, config.ppo.imitation_coef = 2, 1.0
    train_inhand(config, tmp_path / "taught", progress_bar=False)
    (row,) = rows(tmp_path / "taught")
    assert np.isfinite(float(row["losses/imitation_loss"]))
    assert float(row["losses/imitation_loss"]) > 0.01

    config.teacher_copies = 3
    with pytest.raises(ValueError, match=r"teacher_copies=3 must be in 0..env.num_copies \(2"):
        config.validate()
    config.teacher_copies = 0
    sampling = config.teacher_sampling
    sampling.horizon = 0
    with pytest.raises(ValueError, match=r"teacher_sampling.horizon=0 must be >= 1"):
        config.validate()
    sampling.horizon, sampling.elites = 2, 17
    with pytest.raises(ValueError, match=r"teacher_sampling.elites=17 must be in 1..samples=16"):
        config.validate()
    sampling.samples = 32  # 17 elites of 32 samples are valid
    config.validate()
    sampling.samples = 2
    with pytest.raises(ValueError, match=r"teacher_sampling.samples=2 must be >= 3"):
        config.validate()
    sampling.samples, sampling.elites, sampling.knots = 16, 1, 3
    with pytest.raises(ValueError, match=r"teacher_sampling.knots=3 must be in 0..horizon=2"):
        config.validate()
    sampling.knots, sampling.follow_student, sampling.warm_start = 1, True, False
    with pytest.raises(
        ValueError,
        match=r"teacher_sampling.follow_student=True needs teacher_sampling.warm_start",
    ):
        config.validate()
    sampling.warm_start, sampling.samples = True, 32
    sampling.noise, sampling.position_cost, sampling.drop_cost = 0.2, 40.0, 30.0
    config.validate()
    factory = _EnvFactory(config.env, config.teacher, teacher_sampling=sampling)
    planned = factory.make_teacher(factory(0, seed=5)).config  # the values reach the planner
    assert (planned.samples, planned.follow_student) == (32, True)
    assert (planned.noise, planned.position_cost, planned.drop_cost) == (0.2, 40.0, 30.0)
    sampling.drop_cost = -1.0
    with pytest.raises(ValueError, match=r"teacher_sampling.drop_cost=-1.0 must be >= 0"):
        config.validate()


def test_the_sampling_teacher_loads_from_yaml_and_a_bad_value_is_named(tmp_path):
    path = tmp_path / "train.yaml"
    path.write_text(
        "teacher: predictive-sampling\n"
        "teacher_sampling: {horizon: 8, noise: 0.2, position_cost: 60.0, follow_student: true}\n"
    )
    sampling = load_train_config(path).teacher_sampling
    assert (sampling.horizon, sampling.noise, sampling.position_cost) == (8, 0.2, 60.0)
    assert sampling.follow_student and sampling.samples == 16  # the rest keep their defaults
    with pytest.raises(ValueError, match=r"teacher_sampling.horizon=0 must be >= 1"):
        load_train_config(path, "teacher_sampling: {horizon: 0}")


def test_a_driving_teacher_needs_copies_left_to_the_student():
    config = tiny_config(1)
    config.teacher, config.teacher_sampling.horizon = "predictive-sampling", 2
    config.teacher_drives = True
    for copies in (0, 2):  # 0: it would label, and drive, every copy
        config.teacher_copies = copies
        with pytest.raises(ValueError, match=rf"teacher_copies in 1..1 .*teacher_copies {copies}"):
            config.validate()
    config.teacher_copies = 1
    config.validate()
    factory = _EnvFactory(
        config.env, config.teacher, teacher_sampling=config.teacher_sampling,
        teacher_copies=1, teacher_drives=True,
    )  # fmt: skip
    collector = make_collector(factory(0, seed=5), factory)
    assert collector.teacher_drives and collector.teacher is not None
    config.teacher = "in-grasp"  # labels every copy
    with pytest.raises(ValueError, match=r"teacher_drives=True needs teacher: predictive-samp"):
        config.validate()


def test_each_workers_sampling_teacher_draws_its_own_noise():
    # Seeded alike, the workers' planners would try the same noisy sequences.
    config = tiny_config(1)
    config.teacher, config.teacher_sampling.horizon = "predictive-sampling", 2
    factory = _EnvFactory(config.env, config.teacher, teacher_sampling=config.teacher_sampling)
    seeds = [factory.make_teacher(factory(w, seed=5)).config.seed for w in range(2)]
    assert seeds == [5000, 5001]
    config.teacher_sampling.seed = 7  # an offset on every worker's seed
    factory = _EnvFactory(config.env, config.teacher, teacher_sampling=config.teacher_sampling)
    seeds = [factory.make_teacher(factory(w, seed=5)).config.seed for w in range(2)]
    assert seeds == [5007, 5008]


class _RecordingEnv:
    """Stands in for the workers: records what the estimator coupling sends them."""

    def __init__(self):
        self.calls: list[str] = []

    def call(self, name: str, *args):
        self.calls.append(name)


def test_a_new_run_starts_from_a_committed_agent(tmp_path: Path) -> None:
    from drake_dex.learning.agent import InHandAgent, export_agent
    from drake_dex.learning.train_inhand import EstimatorCoupling

    train_inhand(tiny_config(2), tmp_path / "a", progress_bar=False)
    folder = export_agent(tmp_path / "a", tmp_path / "agents" / "start")
    start = InHandAgent.load(folder)
    config = tiny_config(1)
    config.init_agent = str(folder)
    # A vanishing step: after one iteration the weights are still the agent's.
    config.ppo.learning_rate = config.ppo.min_learning_rate = 1e-12
    result, _ = train_inhand(config, tmp_path / "b", progress_bar=False)
    assert [row["iteration"] for row in rows(tmp_path / "b")] == ["0"]
    for trained, module in ((result.actor, start.actor), (result.critic, start.critic)):
        for name, value in module.state_dict().items():
            if "normalizer" not in name:  # the statistics follow the new run's rollouts
                torch.testing.assert_close(trained.state_dict()[name], value, atol=1e-6, rtol=0)
    # A fresh run would start from init_log_std; the agent's was trained away from it.
    assert not torch.allclose(start.actor.log_std, torch.tensor(config.ppo.init_log_std))

    env = _RecordingEnv()
    coupling = EstimatorCoupling(env, config.env, 0, folder / "estimator.pt")
    for name, value in start.estimator.state_dict().items():
        assert torch.equal(coupling.estimator.state_dict()[name], value)
    assert env.calls == ["set_estimator_state"]
    coupling.close()
    config.env.estimator.encoder_hidden_sizes = [8]
    with pytest.raises(ValueError, match="does not fit env.estimator"):
        EstimatorCoupling(env, config.env, 0, folder / "estimator.pt")
    config.init_agent = "no_such_agent"
    with pytest.raises(ValueError, match="init_agent 'no_such_agent'"):
        config.validate()
