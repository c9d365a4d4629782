"""Refitting the estimator to the agent's own trials: the recorded sequences are what the env's
estimator saw, the refit keeps the actor and critic, and bad input is named."""

import numpy as np
import pytest
import torch

from drake_dex.cli import main
from drake_dex.learning.agent import InHandAgent
from drake_dex.learning.estimator import PoseSequences, unroll
from drake_dex.learning.estimator_refit import (
    EstimatorRefitOptions,
    record_chunk,
    refit_estimator,
    window_sequences,
)
from drake_dex.learning.evaluation import (
    TrialEnvOverrides,
    TrialRunOptions,
    draw_trials,
    run_trial_chunk,
    trial_chunks,
)
from drake_dex.learning.model_tracking import ModelTrackingConfig
from drake_dex.learning.predictive_sampling import PredictiveSamplingConfig
from drake_dex.planning.grasp import load_grasps

IN_PROCESS = TrialRunOptions(num_copies=2, chunk_size=3, workers=1, progress=False)


def recorded(num_sequences: int, num_steps: int) -> PoseSequences:
    rng = np.random.default_rng(0)
    return PoseSequences(
        z=rng.normal(size=(num_sequences, num_steps, 144)).astype(np.float32),
        shape=rng.normal(size=(num_sequences, num_steps, 192)).astype(np.float32),
        true_pose=rng.normal(size=(num_sequences, num_steps, 9)).astype(np.float32),
        pose_before=rng.normal(size=(num_sequences, num_steps, 9)).astype(np.float32),
        state_before=rng.normal(size=(num_sequences, num_steps, 32)).astype(np.float32),
        restart=rng.random((num_sequences, num_steps)) < 0.1,
    )


def test_windows_are_consecutive_slices_and_drop_the_remainder():
    sequences = recorded(2, 23)
    windows = window_sequences(sequences, 10)
    assert windows.true_pose.shape == (4, 10, 9)  # 2 windows of each sequence, 3 steps dropped
    # concatenated window by window: [seq 0 steps 0-9, seq 1 steps 0-9, seq 0 10-19, ...]
    np.testing.assert_array_equal(windows.z[1], sequences.z[1, :10])
    np.testing.assert_array_equal(windows.state_before[2], sequences.state_before[0, 10:20])
    np.testing.assert_array_equal(windows.restart[3], sequences.restart[1, 10:20])
    with pytest.raises(ValueError, match="window=24"):
        window_sequences(sequences, 24)


def test_recorded_sequences_replay_to_the_envs_own_estimates(tiny_agent):
    agent = InHandAgent.load(tiny_agent)
    grasps = load_grasps(agent.grasp_file("cuboid"), stable_only=True)
    scripted = draw_trials(grasps, 3, np.random.default_rng(0))
    (chunk,) = trial_chunks(agent, "cuboid", scripted, 0, IN_PROCESS)
    estimates = []
    outcomes = run_trial_chunk(chunk, on_step=lambda b: estimates.append(b.info))
    replayed_outcomes, sequences = record_chunk(chunk)
    np.testing.assert_array_equal(replayed_outcomes["success"], outcomes["success"])
    pose_after = np.swapaxes(np.stack([i["estimator/pose_after"] for i in estimates]), 0, 1)
    # 3 trials on 2 copies: one copy runs a second one (its recurrence restarts)
    assert sequences.true_pose.shape == (2, len(estimates), 9)
    assert sequences.restart.any()
    tensors = [
        torch.as_tensor(x)
        for x in (
            sequences.z,
            sequences.shape,
            sequences.pose_before,
            sequences.state_before,
            sequences.restart,
        )
    ]
    with torch.no_grad():
        poses, _, _ = unroll(agent.estimator, *tensors)
    np.testing.assert_allclose(poses.numpy(), pose_after, atol=1e-5)


def test_refit_changes_only_the_estimator_and_writes_every_round(tiny_agent, tmp_path):
    out = tmp_path / "tiny_estimator"
    options = EstimatorRefitOptions(rounds=2, trials=3, epochs=1, window=8)
    summary = refit_estimator(str(tiny_agent), out, 0, options, IN_PROCESS)
    for name in ("agent.pt", "estimator.pt", "config.yaml", "estimator_refit.png"):
        assert (out / name).is_file(), name
    rows = (out / "estimator_refit.csv").read_text().splitlines()
    assert len(rows) == 1 + 3 and rows[0].startswith("round,trials,")
    measured = summary["rounds_measured"]
    assert [row["round"] for row in measured] == [0, 1, 2]
    assert measured[1]["sequences"] > measured[0]["sequences"]  # the rounds aggregate
    assert "sequences" not in measured[2]  # the last round only measures
    agent, refit = InHandAgent.load(tiny_agent), InHandAgent.load(out)
    for key, value in agent.actor.state_dict().items():
        torch.testing.assert_close(refit.actor.state_dict()[key], value)
    for key, value in agent.critic.state_dict().items():
        torch.testing.assert_close(refit.critic.state_dict()[key], value)
    changed = [
        not torch.equal(value, agent.estimator.state_dict()[key])
        for key, value in refit.estimator.state_dict().items()
    ]
    assert any(changed)


def test_the_rounds_can_be_the_tactile_sampling_planners_trials(tiny_agent, tmp_path):
    # The same seed, the same trials: the planner turns the object otherwise than the agent
    # does, so its round is other data and its fit ends elsewhere.
    planner = PredictiveSamplingConfig(samples=3, horizon=1, tactile_estimate=True)
    fits = {}
    for policy in ("agent", "predictive-sampling"):
        options = EstimatorRefitOptions(
            rounds=1, trials=2, epochs=1, window=8, policy=policy, predictive_sampling=planner
        )
        summary = refit_estimator(str(tiny_agent), tmp_path / policy, 0, options, IN_PROCESS)
        assert summary["policy"] == policy
        fits[policy] = summary["rounds_measured"][0]
    assert summary["predictive_sampling"]["tactile_estimate"] is True
    assert fits["agent"]["sequences"] == fits["predictive-sampling"]["sequences"]
    assert fits["agent"]["fit_loss"] != pytest.approx(fits["predictive-sampling"]["fit_loss"])


def test_bad_refit_inputs_are_named(tiny_agent, capsys):
    with pytest.raises(ValueError, match="own folder"):
        refit_estimator(str(tiny_agent), tiny_agent, 0, EstimatorRefitOptions(trials=1))
    with pytest.raises(ValueError, match="rounds must be at least 1; got 0"):
        EstimatorRefitOptions(rounds=0)
    with pytest.raises(ValueError, match="stop_angle"):
        EstimatorRefitOptions(stop_angle=-0.1)
    with pytest.raises(ValueError, match="policy='planner' must be one of"):
        EstimatorRefitOptions(policy="planner")
    with pytest.raises(ValueError, match="the 'predictive-sampling' policy has none"):
        EstimatorRefitOptions(policy="predictive-sampling", stop_angle=0.3)
    tracked = TrialRunOptions(env_overrides=TrialEnvOverrides(model_tracking=ModelTrackingConfig()))
    with pytest.raises(ValueError, match="the trials' estimates are the tracker's"):
        refit_estimator(str(tiny_agent), tiny_agent, 0, EstimatorRefitOptions(), tracked)
    assert main(["inhand", "fit-estimator", "--agent", str(tiny_agent)]) == 2
    assert "--out-agent" in capsys.readouterr().err
