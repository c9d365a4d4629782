"""The sampling planner and the env state it copies: a copied state goes on as the original
does, a rollout's terminal cost is the distance where the same actions leave the object,
the planner turns the object to a goal that holding still misses, a plan over the tracker's
particles (or over the friction or stiffness range's ends) costs a sequence its mean (or
worst) over them, the steps whose cheapest sequence was a gait are counted and summed per
trial, and bad settings are clear errors."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_inhand_env import two_layouts
from test_reach_following import make_env, succeeds_within_a_second

from drake_dex.geometry import rotation_distance
from drake_dex.learning.evaluation import run_scripted
from drake_dex.learning.inhand_env import InHandEnv, InHandEnvConfig, RandomizationConfig
from drake_dex.learning.model_tracking import ModelTrackingConfig
from drake_dex.learning.predictive_sampling import PredictiveSampling, PredictiveSamplingConfig

GRASPS = "models/grasps/cuboid_fingertips.npz"


def reset_env(num_copies: int, middle_contact: bool) -> InHandEnv:
    """An env, reset. With `middle_contact`, every copy has the friction and contact
    stiffness at the middle of the default ranges, those of the planner's model without
    `exact_contact`; otherwise they are drawn per copy. Mass and gains are drawn per copy."""
    randomization = RandomizationConfig()
    if middle_contact:
        randomization = RandomizationConfig(friction=[0.9, 0.9], contact_stiffness_scale=[1, 1])
    config = InHandEnvConfig(
        object="cuboid",
        grasps=GRASPS,
        num_copies=num_copies,
        max_goals=1,
        randomization=randomization,
    )
    env = InHandEnv(config)
    env.reset(seed=0)
    return env


def test_a_copied_state_goes_on_as_the_original():
    # The object's mass, the gains, friction and contact stiffness are drawn per copy; the
    # copy takes them with the state.
    env = reset_env(2, middle_contact=False)
    rng = np.random.default_rng(0)
    for _ in range(3):  # moving: velocities and targets away from the grasp's
        env.step(rng.uniform(-1, 1, (2, 12)))
    friction, stiffness = env.contact_parameters()
    assert abs(friction[0] - friction[1]) > 0.01 and abs(np.log(stiffness[0] / stiffness[1])) > 0.1
    state = env.copy_state(0)
    assert np.linalg.norm(state.hand_v) > 0.01
    env.set_copy_state(1, state)
    assert np.allclose(env.copy_state(1).X_HO, state.X_HO, atol=1e-9)
    assert np.allclose(np.array(env.contact_parameters())[:, 1], [friction[0], stiffness[0]])
    X_HO = env.simulate(np.tile(state.q_desired + 0.02, (2, 1)), 0.2)
    assert np.linalg.norm(X_HO[0, :3, 3] - state.X_HO[:3, 3]) > 1e-4  # it did move
    assert np.allclose(X_HO[1], X_HO[0], atol=1e-5)


def replayed_distances(env: InHandEnv, state, sequences: np.ndarray, R_HG: np.ndarray):
    """(sequence, step) distances to R_HG where the env's copy 0, put in `state`, goes
    under each of the action sequences in turn."""
    config = env.config
    distances = np.zeros(sequences.shape[:2])
    for i, sequence in enumerate(sequences):
        env.set_copy_state(0, state)
        for h, action in enumerate(sequence):
            q_desired = env.joint_targets() + config.action_scale * action
            X_HO = env.simulate(q_desired, config.policy_period)
            distances[i, h] = rotation_distance(X_HO[0, :3, :3], R_HG)
    return distances


TERMINAL = PredictiveSamplingConfig(
    samples=3, horizon=2, position_cost=0.0, drop_cost=0.0, terminal_cost=True
)


def test_the_terminal_cost_is_the_distance_where_the_actions_leave_the_object():
    # The env's contacts are the planner model's, so the model's rollouts and the env's own
    # replay of them agree.
    env = reset_env(1, middle_contact=True)
    with pytest.raises(ValueError, match=r"copies=\[1\] must be among the env's 1 copies"):
        PredictiveSampling(env, TERMINAL, copies=[1])
    planner = PredictiveSampling(env, TERMINAL)
    state = env.copy_state(0)
    _, R_HG, p_HO_start = env.privileged_state()
    sequences = np.random.default_rng(0).uniform(-1, 1, (3, 2, 12))
    costs = planner._rollout_costs([state], sequences, R_HG[0], p_HO_start[0])
    distances = replayed_distances(env, state, sequences, R_HG[0])
    # The costs are the ends, which are not the means over the steps.
    assert np.abs(distances.mean(axis=1) - distances[:, -1]).max() > 0.01
    assert np.allclose(costs, distances[:, -1], atol=1e-3)


def test_the_offset_limit_costs_the_largest_offsets_excess_and_nothing_within_it():
    env = reset_env(1, middle_contact=True)
    state = env.copy_state(0)
    _, R_HG, p_HO_start = env.privileged_state()
    sequences = np.random.default_rng(0).uniform(-1, 1, (3, 2, 12))

    def costs(**settings) -> np.ndarray:
        planner = PredictiveSampling(env, replace(TERMINAL, **settings))
        return planner._rollout_costs([state], sequences, R_HG[0], p_HO_start[0])

    plain = costs()
    offsets = costs(position_cost=1.0) - plain  # each rollout's largest offset [m]
    assert offsets.min() > 1e-3
    limit = float(np.median(offsets))  # one sequence within it, one beyond
    limited = costs(offset_limit=limit, offset_limit_cost=100.0)
    assert np.allclose(limited - plain, 100.0 * np.maximum(offsets - limit, 0.0), atol=1e-9)
    assert np.sum(limited > plain + 1e-6) == 1
    with pytest.raises(ValueError, match=r"offset_limit=-0.01 must be >= 0"):
        replace(TERMINAL, offset_limit=-0.01)


def test_with_offset_at_end_the_costs_read_the_offset_where_the_rollout_ends(monkeypatch):
    # The model's steps scripted: each sequence's object goes out along x, at the goal's
    # orientation, and comes part of the way back.
    env = reset_env(1, middle_contact=True)
    state = env.copy_state(0)
    _, R_HG, p_HO_start = env.privileged_state()
    offsets = np.array([[0.01, 0.03, 0.02], [0.01, 0.02, 0.025], [0.04, 0.055, 0.01]])
    sequences = np.zeros((3, 3, 12))

    def costs(**settings) -> np.ndarray:
        planner = PredictiveSampling(env, replace(TERMINAL, horizon=3, **settings))
        steps = iter(offsets.T)

        def simulate(q_desired: np.ndarray, duration: float) -> np.ndarray:
            X_HO = np.tile(np.eye(4), (len(q_desired), 1, 1))
            X_HO[:, :3, :3] = R_HG[0]
            X_HO[:, :3, 3] = p_HO_start[0] + np.outer(next(steps), [1.0, 0.0, 0.0])
            return X_HO

        monkeypatch.setattr(planner._model, "simulate", simulate)
        return planner._rollout_costs([state], sequences, R_HG[0], p_HO_start[0])

    np.testing.assert_allclose(costs(position_cost=1.0), [0.03, 0.025, 0.055], atol=1e-12)
    np.testing.assert_allclose(
        costs(position_cost=1.0, offset_at_end=True), [0.02, 0.025, 0.01], atol=1e-12
    )
    walled = costs(offset_limit=0.015, offset_limit_cost=100.0, offset_at_end=True)
    np.testing.assert_allclose(walled, [0.5, 1.0, 0.0], atol=1e-9)
    # The drop reads the largest offset still: past the 5 cm drop distance mid-rollout.
    dropped = costs(drop_cost=7.0, offset_at_end=True)
    np.testing.assert_allclose(dropped, [0.0, 0.0, 7.0], atol=1e-9)


def test_with_exact_contact_the_model_follows_the_episodes_friction_and_stiffness():
    # This copy drew friction 0.77 and 1.65 times the middle stiffness: the middle model
    # ends its rollouts 0.06 rad from the env's replay, the exact one within 3e-3 (the
    # plants' solves, of 1 and 3 copies, stop at their own tolerances).
    env = reset_env(1, middle_contact=False)
    state = env.copy_state(0)
    _, R_HG, p_HO_start = env.privileged_state()
    sequences = np.random.default_rng(0).uniform(-1, 1, (3, 2, 12))
    errors = {}
    for exact in (False, True):
        env.set_copy_state(0, state)  # as the replays below leave it
        planner = PredictiveSampling(env, replace(TERMINAL, exact_contact=exact))
        costs = planner._rollout_costs(planner.model_states(0), sequences, R_HG[0], p_HO_start[0])
        errors[exact] = np.abs(costs - replayed_distances(env, state, sequences, R_HG[0])[:, -1])
    assert errors[False].max() > 0.03
    assert errors[True].max() < 0.01


def test_with_exact_friction_the_model_takes_the_episodes_friction_and_the_middle_stiffness():
    env = reset_env(1, middle_contact=False)
    state = env.copy_state(0)
    config = replace(TERMINAL, exact_friction=True)
    model = PredictiveSampling(env, config).model_states(0)[0]
    middle = PredictiveSampling(env, TERMINAL).model_states(0)[0]
    assert model.friction == state.friction != middle.friction
    assert model.contact_stiffness == middle.contact_stiffness != state.contact_stiffness
    with pytest.raises(ValueError, match=r"exact_contact=True and exact_friction=True"):
        PredictiveSamplingConfig(exact_contact=True, exact_friction=True)
    with pytest.raises(ValueError, match=r"middle_physics=True plans with the middle"):
        PredictiveSamplingConfig(middle_physics=True, exact_friction=True)


def test_with_friction_starts_a_sequence_costs_its_worst_over_the_frictions_of_the_range():
    # Each sequence is rolled out with frictions 0.7, 0.9 and 1.1 (the env's range), the
    # trial's state otherwise; `worst` costs it the largest of the three one-friction costs.
    env = reset_env(1, middle_contact=False)
    state = env.copy_state(0)
    _, R_HG, p_HO_start = env.privileged_state()
    config = replace(TERMINAL, friction_starts=3, particle_cost="worst")
    planner = PredictiveSampling(env, config)
    starts = planner.model_states(0)
    assert [s.friction for s in starts] == pytest.approx([0.7, 0.9, 1.1])
    middle = PredictiveSampling(env, TERMINAL).model_states(0)[0]
    assert all(s.contact_stiffness == middle.contact_stiffness for s in starts)
    assert all(np.array_equal(s.X_HO, state.X_HO) and s.mass == state.mass for s in starts)
    sequences = np.random.default_rng(0).uniform(-1, 1, (3, 2, 12))
    costs = planner._rollout_costs(starts, sequences, R_HG[0], p_HO_start[0])
    single = PredictiveSampling(env, TERMINAL)
    each = np.stack([single._rollout_costs([s], sequences, R_HG[0], p_HO_start[0]) for s in starts])
    np.testing.assert_allclose(costs, each.max(axis=0), atol=0.01)
    with pytest.raises(ValueError, match=r"friction_starts=1 must be 0 or >= 2"):
        PredictiveSamplingConfig(friction_starts=1)
    with pytest.raises(ValueError, match=r"friction_starts=2 rolls out .* exact_friction=True"):
        PredictiveSamplingConfig(friction_starts=2, exact_friction=True)
    with pytest.raises(
        ValueError,
        match=r"needs tracked_particles >= 2, friction_starts >= 2 or stiffness_starts >= 2",
    ):
        PredictiveSamplingConfig(particle_cost="worst")


def test_with_stiffness_starts_a_sequence_costs_its_worst_over_the_stiffness_range():
    # The env's stiffness range is 2e4 N/m times [0.5, 2]: two starts roll out with 1e4 and
    # 4e4 N/m, here with the trial's friction (`exact_friction`); with two friction starts as
    # well, every pair of the two.
    env = reset_env(1, middle_contact=False)
    state = env.copy_state(0)
    _, R_HG, p_HO_start = env.privileged_state()
    config = replace(TERMINAL, exact_friction=True, stiffness_starts=2, particle_cost="worst")
    planner = PredictiveSampling(env, config)
    starts = planner.model_states(0)
    assert [s.contact_stiffness for s in starts] == pytest.approx([1e4, 4e4])
    assert all(s.friction == state.friction for s in starts)
    sequences = np.random.default_rng(0).uniform(-1, 1, (3, 2, 12))
    costs = planner._rollout_costs(starts, sequences, R_HG[0], p_HO_start[0])
    single = PredictiveSampling(env, TERMINAL)
    each = np.stack([single._rollout_costs([s], sequences, R_HG[0], p_HO_start[0]) for s in starts])
    np.testing.assert_allclose(costs, each.max(axis=0), atol=0.01)
    both = replace(TERMINAL, friction_starts=2, stiffness_starts=2)
    assert both.start_states == 4
    pairs = [
        (s.friction, s.contact_stiffness) for s in PredictiveSampling(env, both).model_states(0)
    ]
    assert pairs == pytest.approx([(0.7, 1e4), (0.7, 4e4), (1.1, 1e4), (1.1, 4e4)])
    with pytest.raises(ValueError, match=r"stiffness_starts=1 must be 0 or >= 2"):
        PredictiveSamplingConfig(stiffness_starts=1)
    with pytest.raises(ValueError, match=r"stiffness_starts=2 rolls out .* exact_contact=True"):
        PredictiveSamplingConfig(stiffness_starts=2, exact_contact=True)


@pytest.mark.parametrize("stiffness_starts", [0, 2])
def test_the_friction_fit_finds_the_episodes_friction_from_the_motion(stiffness_starts):
    # The trial drew friction 0.745 (the model's middle: 0.9). Planning toward a goal 2.5 rad
    # away, the planner's replays of its own steps pick 0.753 of its 16 values over
    # [0.7, 1.1] (0.027 apart) after eight steps (0.727 with stiffness starts); before its
    # first step it plans with 0.9.
    # With stiffness starts the model has a copy per sequence and stiffness; the replays
    # still fit the friction (at the middle stiffness).
    env = reset_env(1, middle_contact=False)
    X_HO, _, _ = env.privileged_state()
    env.set_trials([(0, Rotation.from_rotvec([0, 0, 2.5]).as_matrix() @ X_HO[0, :3, :3])])
    env.reset(seed=0)
    true_friction = env.contact_parameters()[0][0]
    assert true_friction == pytest.approx(0.745, abs=1e-3)
    config = PredictiveSamplingConfig(
        horizon=2, terminal_cost=True, friction_estimate=True, stiffness_starts=stiffness_starts
    )
    planner = PredictiveSampling(env, config)
    middle = planner.model_states(0)[0]
    assert middle.friction == pytest.approx(0.9)
    for _ in range(8):
        env.step(planner(None))
    fitted = planner.model_states(0)[0]
    assert abs(fitted.friction - true_friction) < 0.03
    assert fitted.contact_stiffness == middle.contact_stiffness  # not fitted
    with pytest.raises(ValueError, match=r"friction_estimate=True and exact_contact=True"):
        PredictiveSamplingConfig(friction_estimate=True, exact_contact=True)
    with pytest.raises(ValueError, match=r"PredictiveSamplingConfig.friction_memory=1.0"):
        PredictiveSamplingConfig(friction_memory=1.0)


def test_the_tactile_planner_starts_its_rollouts_from_what_a_tactile_policy_knows():
    # After a few steps the (untrained) estimator's pose is far from the true one; the
    # tactile planner's model puts the object there, at rest, with the middle of the ranges
    # of mass (0.8-1.2 x), gains (0.8-1.25 x), friction and stiffness, whatever the copy drew.
    env = reset_env(2, middle_contact=False)
    rng = np.random.default_rng(0)
    for _ in range(3):
        env.step(rng.uniform(-1, 1, (2, 12)))
    X_HO_hat, _, _ = env.estimated_state()
    privileged = PredictiveSampling(env, PredictiveSamplingConfig(samples=3))
    tactile = PredictiveSampling(env, PredictiveSamplingConfig(samples=3, tactile_estimate=True))
    middle = PredictiveSampling(env, PredictiveSamplingConfig(samples=3, middle_physics=True))
    masses, kps = [], []  # (true, known) of each copy
    for k in range(2):
        true, known, at_rest = (p.model_states(k)[0] for p in (privileged, tactile, middle))
        # middle_physics: the same but for the object's pose, which is the true one.
        np.testing.assert_array_equal(at_rest.X_HO, true.X_HO)
        for name in ("hand_q", "hand_v", "V_HO", "q_desired", "mass", "gains", "friction"):
            np.testing.assert_array_equal(getattr(at_rest, name), getattr(known, name))
        assert np.linalg.norm(true.V_HO) > 1e-3 and np.array_equal(known.V_HO, np.zeros(6))
        assert rotation_distance(true.X_HO[:3, :3], X_HO_hat[k, :3, :3]) > 0.05
        np.testing.assert_allclose(known.X_HO, X_HO_hat[k])
        np.testing.assert_array_equal(known.hand_q, true.hand_q)
        assert (known.friction, known.contact_stiffness) == (
            true.friction,
            true.contact_stiffness,
        )
        masses.append((true.mass, known.mass))
        kps.append((true.gains[0], known.gains[0]))
    # The cuboid's 0.32 kg and the impedance's Kp 5.0: the copies drew others.
    assert [known for _, known in masses] == pytest.approx([0.32, 0.32])
    assert [known for _, known in kps] == pytest.approx([5.0, 5.0])
    assert masses[0][0] != masses[1][0] and kps[0][0] != kps[1][0]
    with pytest.raises(ValueError, match=r"tactile_estimate=True plans with the middle"):
        PredictiveSamplingConfig(tactile_estimate=True, exact_contact=True)
    with pytest.raises(ValueError, match=r"middle_physics=True plans with the middle"):
        PredictiveSamplingConfig(middle_physics=True, friction_estimate=True)
    with pytest.raises(ValueError, match=r"either the estimate or the true one"):
        PredictiveSamplingConfig(middle_physics=True, tactile_estimate=True)


def tracked_env(tracking: ModelTrackingConfig) -> InHandEnv:
    """A one-copy, one-goal cuboid env whose tactile estimate is `tracking`'s tracker, reset."""
    config = InHandEnvConfig(
        object="cuboid",
        grasps=GRASPS,
        num_copies=1,
        max_goals=1,
        model_tracking=True,
        tracking=tracking,
    )
    env = InHandEnv(config)
    env.reset(seed=0)
    return env


def test_planning_over_tracked_particles_costs_a_sequence_its_mean_over_them():
    # A tracker of 4 widely jittered particles; the planner rolls each sequence out from 3 of
    # them (the heaviest, then evenly through the rest: 0, 2 and 3) with their velocities and
    # the middle mass and gains. A sequence's cost is its mean over the particles: the mean
    # of one-particle plans (to 0.01: plants of 9 and 3 copies solve to their own tolerances)
    # where the particles' own costs spread 0.09-0.16; with `worst`, the largest.
    env = tracked_env(ModelTrackingConfig(particles=4, rotation_noise=0.15, position_noise=0.003))
    rng = np.random.default_rng(0)
    for _ in range(3):
        env.step(rng.uniform(-1, 1, (1, 12)))
    X_HO, V_HO = env.tracked_particles(0)
    tactile = PredictiveSamplingConfig(samples=3, horizon=2, tactile_estimate=True)
    planner = PredictiveSampling(env, replace(tactile, tracked_particles=3))
    starts = planner.model_states(0)
    for start, i in zip(starts, [0, 2, 3], strict=True):
        np.testing.assert_array_equal(start.X_HO, X_HO[i])
        np.testing.assert_array_equal(start.V_HO, V_HO[i])
        assert (start.mass, start.gains[0]) == pytest.approx((0.32, 5.0))
    assert np.linalg.norm(V_HO[0]) > 1.0  # moving, not at rest
    _, R_HG, p_HO_start = env.estimated_state()
    sequences = np.random.default_rng(0).uniform(-1, 1, (3, 2, 12))
    costs = planner._rollout_costs(starts, sequences, R_HG[0], p_HO_start[0])
    single = PredictiveSampling(env, tactile)
    each = np.stack([single._rollout_costs([s], sequences, R_HG[0], p_HO_start[0]) for s in starts])
    assert np.ptp(each, axis=0).min() > 0.05
    np.testing.assert_allclose(costs, each.mean(axis=0), atol=0.01)
    worst = PredictiveSampling(env, replace(tactile, tracked_particles=3, particle_cost="worst"))
    costs = worst._rollout_costs(starts, sequences, R_HG[0], p_HO_start[0])
    np.testing.assert_allclose(costs, each.max(axis=0), atol=0.01)
    assert np.isfinite(planner(None)).all()
    with pytest.raises(ValueError, match=r"tracked_particles=5 is more than the tracker's 4"):
        PredictiveSampling(env, replace(tactile, tracked_particles=5))
    with pytest.raises(ValueError, match=r"tracked_particles=1 needs an env with"):
        PredictiveSampling(reset_env(1, middle_contact=True), replace(tactile, tracked_particles=1))
    with pytest.raises(ValueError, match=r"tracked_particles=1 needs tactile_estimate=True"):
        PredictiveSamplingConfig(tracked_particles=1)
    with pytest.raises(ValueError, match=r"particle_cost='median' must be one of"):
        PredictiveSamplingConfig(particle_cost="median")
    with pytest.raises(ValueError, match=r"particle_cost='worst' needs tracked_particles >= 2"):
        replace(tactile, tracked_particles=1, particle_cost="worst")
    with pytest.raises(ValueError, match=r"PredictiveSamplingConfig.tracked_particles=-1"):
        PredictiveSamplingConfig(tracked_particles=-1, tactile_estimate=True)


def test_with_friction_particles_each_tracked_particles_rollouts_take_its_friction():
    # The tracker's 4 particles carry frictions spread over the env's range; the planner's
    # start states from 3 of them (0, 2 and 3) take each one's own, not the middle 0.9.
    env = tracked_env(ModelTrackingConfig(particles=4, friction_particles=True))
    env.step(np.zeros((1, 12)))
    frictions = env.tracked_frictions(0)
    assert np.ptp(frictions) > 0.1  # spread over [0.7, 1.1], jittered once
    tactile = PredictiveSamplingConfig(samples=3, horizon=2, tactile_estimate=True)
    planner = PredictiveSampling(env, replace(tactile, tracked_particles=3))
    starts = planner.model_states(0)
    assert [s.friction for s in starts] == pytest.approx(frictions[[0, 2, 3]])
    assert np.isfinite(planner(None)).all()
    with pytest.raises(ValueError, match=r"friction_starts=2 with the tracker's friction_part"):
        PredictiveSampling(env, replace(tactile, tracked_particles=1, friction_starts=2))


def test_averaging_the_elite_sequences_makes_the_action_vary_less_between_noise_draws():
    # Four planners with their own noise act in the same state; the spread of their actions
    # (summed over the joints) is 1.03 with the cheapest sequence alone, 0.14 with the mean
    # of the cheapest 4 of 8.
    env = reset_env(1, middle_contact=True)
    spread = {}
    for elites in (1, 4):
        config = PredictiveSamplingConfig(samples=8, horizon=1, elites=elites)
        actions = [PredictiveSampling(env, replace(config, seed=s))(None)[0] for s in range(4)]
        spread[elites] = np.var(actions, axis=0).sum()
    assert spread[1] > 0.5 and spread[4] < 0.5 * spread[1]


@pytest.mark.parametrize("warm_start", [True, False])
def test_without_warm_start_the_action_is_a_function_of_the_state(warm_start):
    # Two planners with the same noise plan a step from different states of the same trial,
    # then from the same one: only the warm-started planners, carrying their first plans,
    # act differently.
    env_a, env_b = reset_env(1, middle_contact=True), reset_env(1, middle_contact=True)
    other = reset_env(1, middle_contact=True)
    other.step(np.full((1, 12), 0.5, dtype=np.float32))  # a goal reached: its next grasp
    env_b.set_copy_state(0, other.copy_state(0))  # the same trial and goal, another state
    config = PredictiveSamplingConfig(samples=6, horizon=3, warm_start=warm_start, seed=3)
    planner_a, planner_b = PredictiveSampling(env_a, config), PredictiveSampling(env_b, config)
    assert not np.array_equal(planner_a(None), planner_b(None))
    env_b.set_copy_state(0, env_a.copy_state(0))
    (X_a, R_HG_a, _), (X_b, R_HG_b, _) = env_a.privileged_state(), env_b.privileged_state()
    np.testing.assert_allclose(X_a, X_b, atol=1e-12)  # the same state, to the plant's rounding
    np.testing.assert_array_equal(R_HG_a, R_HG_b)  # and goal
    same = np.array_equal(planner_a(None), planner_b(None))
    assert same == (not warm_start)


def test_knotted_noise_is_interpolated_linearly_over_the_horizon():
    env = reset_env(1, middle_contact=True)
    nominal = np.zeros((3, 12))
    sequences = {}
    for knots in (0, 1, 2):
        config = PredictiveSamplingConfig(samples=5, horizon=3, knots=knots, warm_start=False)
        sequences[knots] = PredictiveSampling(env, config)._candidates(
            nominal, np.random.default_rng(0)
        )
        assert sequences[knots].shape == (5, 3, 12)
        assert np.all(sequences[knots][0] == 0.0)  # holding still, once
    held, ramp, free = sequences[1][1:], sequences[2][1:], sequences[0][1:]
    assert np.abs(held - held[:, :1]).max() == 0.0 and np.abs(held).max() > 0.1
    assert np.allclose(ramp[:, 1], 0.5 * (ramp[:, 0] + ramp[:, 2]))  # none clipped at +-1
    assert np.abs(free[:, 1] - 0.5 * (free[:, 0] + free[:, 2])).max() > 0.1
    with pytest.raises(ValueError, match=r"PredictiveSamplingConfig.knots=4 must be in 0..hor"):
        PredictiveSamplingConfig(horizon=3, knots=4)


def test_a_gait_lifts_one_finger_and_places_it_again():
    env = reset_env(1, middle_contact=True)
    nominal = np.zeros((5, 12))
    config = PredictiveSamplingConfig(samples=12, horizon=5, gaits=10, noise=0.2)
    sequences = PredictiveSampling(env, config)._candidates(nominal, np.random.default_rng(0))
    assert sequences.shape == (12, 5, 12)
    profile = np.array([-1.0, -1.0, 0.0, 1.0, 1.0])  # open, (odd middle step), close
    flexion = sequences[2:].reshape(10, 5, 4, 3)[..., 1:]  # (gaits, horizon, finger, 2)
    lifted = np.all(flexion == profile[None, :, None, None], axis=(1, 3))  # (gaits, finger)
    assert np.all(lifted.sum(axis=1) == 1)  # one finger each, the others' noise untouched
    assert len(set(np.argmax(lifted, axis=1))) > 1  # the lifted finger is drawn
    assert np.all(flexion.sum(axis=1)[lifted] == 0.0)  # its targets end where they started
    with pytest.raises(ValueError, match=r"PredictiveSamplingConfig.gaits=11 must be in 0..10"):
        PredictiveSamplingConfig(samples=12, gaits=11)
    with pytest.raises(ValueError, match=r"gaits=1 needs horizon >= 2"):
        PredictiveSamplingConfig(horizon=1, gaits=1)


def test_the_planner_counts_the_steps_whose_cheapest_sequence_lifted_a_finger(monkeypatch):
    # Sequences 0-1 are the nominal and holding still, 2-3 noisy, 4-5 the gaits.
    env = reset_env(2, middle_contact=True)
    planner = PredictiveSampling(env, PredictiveSamplingConfig(samples=6, horizon=2, gaits=2))
    cheapest = iter([4, 3, 5, 0])  # copy 0 then copy 1, two calls
    monkeypatch.setattr(
        planner, "_rollout_costs", lambda *args: np.eye(6)[next(cheapest)] * -1.0 + 1.0
    )
    planner(None)
    np.testing.assert_array_equal(planner.step_counts()["gait_steps"], [1.0, 0.0])
    planner(None)
    np.testing.assert_array_equal(planner.step_counts()["gait_steps"], [1.0, 0.0])


class HoldCounting:
    """Holds the targets and counts one "ticks" a copy a step."""

    def __init__(self, num_envs: int):
        self.num_envs = num_envs

    def __call__(self, policy_obs: np.ndarray) -> np.ndarray:
        return np.zeros((self.num_envs, 12))

    def step_counts(self) -> dict[str, np.ndarray]:
        return {"ticks": np.ones(self.num_envs)}


def test_a_policys_step_counts_are_summed_over_each_trials_steps():
    env = reset_env(2, middle_contact=True)
    scripted = [(g, np.eye(3)) for g in (0, 1, 2)]  # copy 0 takes a third trial after its first
    policy = HoldCounting(2)
    outcomes = run_scripted(
        env, policy, scripted, seed=0, progress=False, step_counts=policy.step_counts
    )
    np.testing.assert_array_equal(outcomes["ticks"], outcomes["steps"])
    episode_steps = round(env.config.goal_timeout / env.config.policy_period)
    held = ~outcomes["drop"] & ~outcomes["success"]
    assert held.any() and np.all(outcomes["steps"][held] == episode_steps)
    assert np.all((outcomes["steps"] >= 1) & (outcomes["steps"] <= episode_steps))


@pytest.mark.parametrize("policy", ["predictive-sampling", "hold-still"])
def test_the_planner_turns_the_object_to_a_goal_that_holding_still_misses(policy):
    # 0.9 rad about the cuboid's long axis: the planner gets there within a second; holding
    # still settles about 0.74 rad away.
    env = make_env([0.0, 0.0, -0.9])
    planner = PredictiveSampling(env) if policy == "predictive-sampling" else None
    assert succeeds_within_a_second(env, planner) == (policy == "predictive-sampling")


def test_a_planner_whose_model_steps_at_25_ms_still_turns_the_object():
    # The same goal with the model's SAP step 2.5x the env's (2 solves a policy step, not 5).
    env = make_env([0.0, 0.0, -0.9])
    assert succeeds_within_a_second(
        env, PredictiveSampling(env, PredictiveSamplingConfig(model_time_step=0.025))
    )


def test_a_model_time_step_that_does_not_divide_the_policy_step_is_refused():
    env = make_env([0.0, 0.0, -0.9])
    with pytest.raises(
        ValueError, match=r"model_time_step=0.02 must divide the env's policy_period"
    ):
        PredictiveSampling(env, PredictiveSamplingConfig(model_time_step=0.02))


def test_bad_planner_settings_are_named():
    with pytest.raises(ValueError, match=r"PredictiveSamplingConfig.samples=2"):
        PredictiveSamplingConfig(samples=2)
    with pytest.raises(ValueError, match=r"PredictiveSamplingConfig.horizon=0"):
        PredictiveSamplingConfig(horizon=0)
    with pytest.raises(ValueError, match=r"PredictiveSamplingConfig.noise=-0.1"):
        PredictiveSamplingConfig(noise=-0.1)
    with pytest.raises(
        ValueError, match=r"PredictiveSamplingConfig.elites=17 must be in 1..samples=16"
    ):
        PredictiveSamplingConfig(elites=17)
    with pytest.raises(ValueError, match=r"PredictiveSamplingConfig.elites=0"):
        PredictiveSamplingConfig(elites=0)
    with pytest.raises(ValueError, match=r"PredictiveSamplingConfig.model_time_step=-0.01"):
        PredictiveSamplingConfig(model_time_step=-0.01)


def test_following_the_student_labels_a_correction_to_the_students_action():
    # Without noise the candidates are the nominal and holding still: a follower's label is
    # each copy's student action or zero, and it keeps the student's somewhere; the planner
    # of its own plan (zero on a fresh trial) can only hold still.
    env = reset_env(4, middle_contact=True)
    student = np.random.default_rng(2).uniform(-0.3, 0.3, (4, 12))
    config = PredictiveSamplingConfig(samples=3, horizon=2, noise=0.0)
    follower = PredictiveSampling(env, replace(config, follow_student=True))
    labels = follower(None, student)
    kept = np.all(labels == student, axis=1)
    assert np.all(kept | np.all(labels == 0.0, axis=1)) and kept.any()
    assert np.all(PredictiveSampling(env, config)(None, student) == 0.0)
    with pytest.raises(ValueError, match=r"follow_student=True needs the student's actions"):
        follower(None)
    with pytest.raises(ValueError, match=r"follow_student=True needs warm_start=True"):
        PredictiveSamplingConfig(warm_start=False, follow_student=True)


def test_a_scripted_trials_plans_sample_the_same_whichever_copy_runs_it(monkeypatch):
    """Trial 1 on copy 0 of a one-copy env after the planner drove trial 0, and on copy 1 of
    a two-copy env from the reset: the planner samples the same sequences for its first step
    (each copy's generator is its trial's, not one drawn on over copies and steps)."""
    sampled = []
    candidates = PredictiveSampling._candidates

    def recording(self, nominal, rng):
        sequences = candidates(self, nominal, rng)
        sampled.append((self, sequences))
        return sequences

    monkeypatch.setattr(PredictiveSampling, "_candidates", recording)
    config = PredictiveSamplingConfig(samples=4, horizon=2)
    one, two = two_layouts(goal_timeout=0.1)
    planners = [PredictiveSampling(env, config) for env in (one, two)]
    while one._trial_of_copy[0] != 1:  # the planner drives trial 0 on the one copy
        one.step(planners[0](None))
    planners[0](None)
    planners[1](None)
    first_of_trial_1 = [s for p, s in sampled if p is planners[0]][-1]
    copy_1_at_reset = [s for p, s in sampled if p is planners[1]][1]
    assert np.abs(first_of_trial_1[2:]).max() > 0.1  # noisy samples to compare
    np.testing.assert_array_equal(first_of_trial_1, copy_1_at_reset)
