"""Critic scoring: factored = naive, argmax, move-base geometry, the Drake system, errors."""

import numpy as np
import pytest
import torch
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from drake_dex.assets import models_dir
from drake_dex.learning.networks import TwoHeadCritic
from drake_dex.objects import get_object
from drake_dex.observation import CRITIC_OBS_DIM, ShapeEncoder
from drake_dex.planning.grasp import Grasp, load_grasps
from drake_dex.scoring.critic_scoring import (
    default_yaws,
    factored_values,
    goal_in_hand,
    goal_inputs,
    hand_poses,
    naive_values,
    score_grasps,
    static_critic_inputs,
    trial_critic_inputs,
)
from drake_dex.systems.critic_scorer import CriticScorer


@pytest.fixture(scope="module")
def setup():
    torch.manual_seed(0)
    critic = TwoHeadCritic(CRITIC_OBS_DIM, [64, 64, 32], generator=torch.Generator().manual_seed(0))
    # Non-trivial normaliser statistics, as after training.
    critic.obs_normalizer.update(torch.randn(500, CRITIC_OBS_DIM, dtype=torch.float64) * 0.3 + 0.1)
    encoder = ShapeEncoder(get_object("cuboid"), num_surface_points=3000)
    grasps = load_grasps(models_dir() / "grasps" / "cuboid.npz", stable_only=True)[:12]
    X_WO = RigidTransform(RollPitchYaw(0.1, -0.2, 0.7), [0.3, 0.1, 0.02])
    R_WG = RotationMatrix(RollPitchYaw(1.0, 0.5, -2.0))
    return critic, encoder, grasps, X_WO, R_WG


def test_factored_scores_equal_naive_forward_passes(setup):
    critic, encoder, grasps, X_WO, R_WG = setup
    yaws = default_yaws(9)
    factored = factored_values(
        critic, static_critic_inputs(grasps, encoder), goal_inputs(X_WO, R_WG, yaws)
    )
    naive = naive_values(critic, grasps, X_WO, R_WG, yaws, encoder)
    np.testing.assert_allclose(factored, naive, atol=1e-5)
    assert np.std(naive) > 1e-4  # the grasps and yaws do score differently


def test_argmax_is_chosen_and_zero_yaw_range_equals_fixed_wrist(setup):
    critic, encoder, grasps, X_WO, R_WG = setup
    table = score_grasps(critic, encoder, grasps, X_WO, R_WG, default_yaws(15))
    assert table.best_value == table.values.max()
    fixed = score_grasps(critic, encoder, grasps, X_WO, R_WG, np.zeros(1))
    zero_range = score_grasps(critic, encoder, grasps, X_WO, R_WG, default_yaws(5, max_yaw=0.0))
    assert zero_range.best_grasp == fixed.best_grasp
    np.testing.assert_allclose(zero_range.values[:, 0], fixed.values[:, 0], atol=1e-6)


def test_goal_in_hand_after_a_base_yaw(setup):
    _, _, grasps, X_WO, R_WG = setup
    X_WH0, X_WH1 = hand_poses(grasps[0], X_WO, 0.5)
    np.testing.assert_allclose(X_WH1.translation(), X_WH0.translation())
    # The base turns by 0.5 rad about world z.
    R_delta = X_WH1.rotation() @ X_WH0.rotation().inverse()
    np.testing.assert_allclose(
        R_delta.matrix(), RotationMatrix.MakeZRotation(0.5).matrix(), atol=1e-12
    )
    R_HG = goal_in_hand(X_WH1, R_WG)
    np.testing.assert_allclose((X_WH1.rotation() @ R_HG).matrix(), R_WG.matrix(), atol=1e-12)
    # And the goal relative to the object the scorer uses is the same rotation.
    R_HO = grasps[0].X_HO.rotation()
    expected = (R_HO.inverse() @ R_HG).matrix()
    g = goal_inputs(X_WO, R_WG, np.array([0.5]))[0, :6]
    np.testing.assert_allclose(g, np.concatenate([expected[:, 0], expected[:, 1]]), atol=1e-6)


def test_critic_scorer_system_outputs_the_best_combination(setup):
    critic, encoder, grasps, X_WO, R_WG = setup
    scorer = CriticScorer(critic, encoder, num_yaws=11)
    context = scorer.CreateDefaultContext()
    scorer.candidate_grasps_input.FixValue(context, grasps)
    scorer.X_WO_estimate_input.FixValue(context, X_WO)
    scorer.R_WG_input.FixValue(context, R_WG)
    table = scorer.score_table_output.Eval(context)
    assert table.values.shape == (len(grasps), 11)
    selected = scorer.selected_grasp_output.Eval(context)
    assert selected.quality == grasps[table.best_grasp].quality
    X_final = scorer.X_WH_final_output.Eval(context)
    R_HG = scorer.R_HG_output.Eval(context)
    np.testing.assert_allclose((X_final.rotation() @ R_HG).matrix(), R_WG.matrix(), atol=1e-9)


def test_bad_inputs_give_clear_errors(setup):
    critic, encoder, grasps, X_WO, R_WG = setup
    with pytest.raises(ValueError, match="no candidate grasps"):
        score_grasps(critic, encoder, [], X_WO, R_WG, np.zeros(1))
    nan_pose = RigidTransform(RotationMatrix(), [np.nan, 0, 0])
    with pytest.raises(ValueError, match="not finite"):
        score_grasps(critic, encoder, grasps, nan_pose, R_WG, np.zeros(1))
    other = [Grasp("sphere", g.X_OH, g.q, g.q_desired, g.quality) for g in grasps[:2]]
    with pytest.raises(ValueError, match="trained for 'cuboid'"):
        score_grasps(critic, encoder, other, X_WO, R_WG, np.zeros(1))
    with pytest.raises(ValueError, match="max_yaw"):
        default_yaws(10, max_yaw=3.0)


def test_trial_inputs_are_what_the_scorer_feeds_the_critic(setup):
    critic, encoder, grasps, _, _ = setup
    rng = np.random.default_rng(1)
    index = rng.integers(len(grasps), size=6)
    R_HG = [RotationMatrix(RollPitchYaw(*rng.uniform(-3, 3, 3))) for _ in index]
    inputs = trial_critic_inputs(grasps, index, np.stack([R.matrix() for R in R_HG]), encoder)
    with torch.no_grad():
        _, v_s = critic(torch.as_tensor(inputs))
    # The same trial scored with the hand frame as the world frame (X_WO = X_HO), wrist fixed.
    for k, (g, R) in enumerate(zip(index, R_HG, strict=True)):
        table = score_grasps(critic, encoder, [grasps[g]], grasps[g].X_HO, R, np.zeros(1))
        assert v_s[k].item() == pytest.approx(table.best_value, abs=1e-5)
