"""Refitting the critic to one-goal trials: it learns what the trials show, keeps the actor,
and rejects bad input with a clear error."""

import numpy as np
import pytest
import torch

from drake_dex.assets import models_dir
from drake_dex.cli import main
from drake_dex.geometry import rotation_distance
from drake_dex.learning.agent import InHandAgent
from drake_dex.learning.networks import TwoHeadCritic
from drake_dex.objects import get_object
from drake_dex.observation import CRITIC_OBS_DIM, ShapeEncoder
from drake_dex.planning.grasp import load_grasps
from drake_dex.scoring.critic_fit import (
    PROTOCOL,
    CriticFitData,
    CriticFitOptions,
    draw_fit_trials,
    fit_critic,
    refit_agent,
)
from drake_dex.scoring.critic_scoring import trial_critic_inputs


@pytest.fixture(scope="module")
def grasps():
    return load_grasps(models_dir() / "grasps" / "cuboid.npz", stable_only=True)


def synthetic_trials(grasps, trials: int, seed: int) -> CriticFitData:
    """Trials whose outcome is known: success (after 9 steps, gamma 0.99) exactly when the
    goal lies within 0.8 rad of the grasp's orientation; the dense return falls with the angle."""
    scripted = draw_fit_trials(grasps, trials, np.random.default_rng(seed))
    index = np.array([g for g, _ in scripted])
    R_HG = np.stack([R for _, R in scripted])
    R_HO = np.stack([grasps[g].X_HO.rotation().matrix() for g in index])
    angle = rotation_distance(R_HO, R_HG)
    success = angle < 0.8
    return CriticFitData(
        grasp_index=index,
        R_HG=R_HG,
        return_dense=-5.0 * angle,
        return_sparse=np.where(success, 0.99**9, 0.0),
        success=success,
        drop=np.zeros(len(index), bool),
    )


def test_fit_trials_are_half_uniform_and_half_spread_evenly_over_the_angle(grasps):
    data = synthetic_trials(grasps, 400, 0)
    R_HO = np.stack([grasps[g].X_HO.rotation().matrix() for g in data.grasp_index])
    angle = rotation_distance(R_HO, data.R_HG)
    uniform, spread = angle[:400], angle[400:]
    # Uniform on SO(3): the angle's density is (1 - cos) / pi, mean pi/2 + 2/pi = 2.21 rad.
    assert uniform.mean() == pytest.approx(np.pi / 2 + 2 / np.pi, abs=0.1)
    assert spread.mean() == pytest.approx(np.pi / 2, abs=0.15)
    assert np.mean(spread < 0.8) > 4 * np.mean(uniform < 0.8)
    with pytest.raises(ValueError, match="trials"):
        draw_fit_trials(grasps, 0, np.random.default_rng(0))


def test_the_fit_learns_which_goals_succeed_and_leaves_the_original_critic(grasps):
    data = synthetic_trials(grasps, 400, 1)
    encoder = ShapeEncoder(get_object("cuboid"), num_surface_points=3000)
    inputs = trial_critic_inputs(grasps, data.grasp_index, data.R_HG, encoder)
    critic = TwoHeadCritic(CRITIC_OBS_DIM, [64, 32], generator=torch.Generator().manual_seed(0))
    critic.obs_normalizer.update(torch.as_tensor(inputs, dtype=torch.float64))
    original = {k: v.clone() for k, v in critic.state_dict().items()}
    fitted, history, summary = fit_critic(
        critic, inputs, data, seed=0, options=CriticFitOptions(epochs=150, learning_rate=1e-3)
    )
    before, after = summary["before"], summary["after"]
    assert summary["improved"] and summary["validation_trials"] == 160
    assert after["v_sparse_mse"] < 0.3 * before["v_sparse_mse"]
    assert after["v_sparse_auc"] > 0.9
    assert after["v_dense_mse"] < 0.3 * before["v_dense_mse"]
    assert len(history) == summary["epochs_run"]
    for key, value in critic.state_dict().items():
        torch.testing.assert_close(value, original[key])
    # The normaliser is held: the fit changes the value network only.
    torch.testing.assert_close(fitted.obs_normalizer.mean, critic.obs_normalizer.mean)


def test_refit_agent_keeps_the_actor_and_writes_its_files(tiny_agent, tmp_path, grasps):
    agent = InHandAgent.load(tiny_agent)
    agent_grasps = load_grasps(agent.grasp_file("cuboid"), stable_only=True)
    data = synthetic_trials(agent_grasps, 100, 2)
    trials_file = data.save(tmp_path / "trials.npz")
    out = tmp_path / "tiny_refit"
    summary = refit_agent(
        str(tiny_agent),
        out,
        trials=1,
        seed=0,
        fit_options=CriticFitOptions(epochs=20, learning_rate=1e-3),
        trials_file=trials_file,
    )
    for name in ("agent.pt", "estimator.pt", "config.yaml", "critic_fit.csv", "critic_fit.png"):
        assert (out / name).is_file(), name
    assert summary["after"]["v_sparse_mse"] <= summary["before"]["v_sparse_mse"]
    assert summary["protocol"] == "first_entry" and summary["stop_angle"] == 0.0
    refit = InHandAgent.load(out)
    for key, value in agent.actor.state_dict().items():
        torch.testing.assert_close(refit.actor.state_dict()[key], value)
    changed = [
        not torch.equal(value, agent.critic.state_dict()[key])
        for key, value in refit.critic.state_dict().items()
    ]
    assert any(changed)
    np.testing.assert_array_equal(CriticFitData.load(out / "critic_fit_trials.npz").R_HG, data.R_HG)


def test_saved_trials_keep_their_protocol(tmp_path, grasps):
    data = synthetic_trials(grasps, 5, 0)
    assert not CriticFitData.load(data.save(tmp_path / "first_entry.npz")).success_at_timeout
    data.success_at_timeout, data.stop_angle = True, 0.3
    loaded = CriticFitData.load(data.save(tmp_path / "at_tau.npz"))
    assert loaded.success_at_timeout and loaded.stop_angle == 0.3
    np.testing.assert_array_equal(loaded.return_sparse, data.return_sparse)
    # A file saved before the protocol was stored: first entry, an agent that never stopped.
    arrays = {k: getattr(data, k) for k in data.__dataclass_fields__ if k not in PROTOCOL}
    np.savez(tmp_path / "old.npz", **arrays)
    old = CriticFitData.load(tmp_path / "old.npz")
    assert not old.success_at_timeout and old.stop_angle == 0.0


def test_bad_inputs_give_clear_errors(tiny_agent, tmp_path, grasps):
    with pytest.raises(ValueError, match="own folder"):
        refit_agent(str(tiny_agent), tiny_agent, trials=1, seed=0)
    np.savez(tmp_path / "partial.npz", grasp_index=np.zeros(3, int))
    with pytest.raises(ValueError, match="lacks the arrays"):
        CriticFitData.load(tmp_path / "partial.npz")
    data = synthetic_trials(grasps, 5, 0)
    data.grasp_index[0] = 10_000
    with pytest.raises(ValueError, match="grasp 10000"):
        refit_agent(
            str(tiny_agent), tmp_path / "out", 1, 0, trials_file=data.save(tmp_path / "bad.npz")
        )
    at_tau = synthetic_trials(grasps, 5, 0)
    at_tau.success_at_timeout = True
    with pytest.raises(ValueError, match=r"run with success_at_timeout=True \(asked: False\)"):
        refit_agent(
            str(tiny_agent), tmp_path / "out", 1, 0, trials_file=at_tau.save(tmp_path / "t.npz")
        )
    with pytest.raises(ValueError, match=r"stop_angle=0.0 \(asked: 0.3\)"):
        refit_agent(
            str(tiny_agent),
            tmp_path / "out",
            1,
            0,
            trials_file=at_tau.save(tmp_path / "t.npz"),
            success_at_timeout=True,
            stop_angle=0.3,
        )
    with pytest.raises(ValueError, match="one object; shapes is not"):
        refit_agent("shapes", tmp_path / "out", 1, 0)
    with pytest.raises(ValueError, match="validation_fraction"):
        CriticFitOptions(validation_fraction=1.5)


def test_fit_critic_command_needs_a_new_agent_name(tiny_agent, capsys):
    assert main(["inhand", "fit-critic", "--agent", str(tiny_agent)]) == 2
    assert "--out-agent" in capsys.readouterr().err
