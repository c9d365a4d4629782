"""The model tracker (a particle filter with the simulator as its model): with the env's own
physics and no noise it follows the object the env moves; the joint angles measured pick the
particle that started at the true pose out of perturbed ones and a blown-up particle weighs
nothing; the best particle's joint misfit is the noise at the true pose and grows off it;
a model with the trial's friction follows what the middle one loses; the particles start
spread by the vision noise or their own spread; a model whose state blew up goes on once
set again; an env with `model_tracking` reports the tracker's estimate, and so do trials
run with it; bad settings are clear errors."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from drake_dex.geometry import rotation_distance
from drake_dex.learning.agent import InHandAgent
from drake_dex.learning.evaluation import (
    TrialChunk,
    TrialEnvOverrides,
    TrialRunOptions,
    chunk_environment,
    draw_trials,
    run_trials_parallel,
)
from drake_dex.learning.inhand_env import InHandEnv, InHandEnvConfig, RandomizationConfig
from drake_dex.learning.model_tracking import ModelTracker, ModelTrackingConfig
from drake_dex.planning.grasp import load_grasps

GRASPS = "models/grasps/cuboid_fingertips.npz"
NO_RANDOMIZATION = RandomizationConfig(  # every range a point: the middle is the env's physics
    mass_scale=[1.0, 1.0],
    friction=[0.9, 0.9],
    gain_scale=[1.0, 1.0],
    contact_stiffness_scale=[1.0, 1.0],
    q_noise_std=0.0,
    initial_pose_noise=[0.0, 0.0],
)
STILL_PARTICLES = ModelTrackingConfig(particles=3, rotation_noise=0.0, position_noise=0.0)
STILL_PARTICLES_4 = replace(STILL_PARTICLES, particles=4)


def env_config(num_copies: int, **fields) -> InHandEnvConfig:
    return InHandEnvConfig(
        object="cuboid",
        grasps=GRASPS,
        num_copies=num_copies,
        randomization=NO_RANDOMIZATION,
        **fields,
    )


def pose_errors(X_a: np.ndarray, X_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation [rad] and position [m] differences of (N, 4, 4) poses."""
    rotation = rotation_distance(X_a[..., :3, :3], X_b[..., :3, :3])
    return rotation, np.linalg.norm(X_a[..., :3, 3] - X_b[..., :3, 3], axis=-1)


def test_with_the_envs_physics_the_tracked_estimate_follows_the_object():
    env = InHandEnv(env_config(2, model_tracking=True, tracking=STILL_PARTICLES))
    env.set_coupling(0.0)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    _, X_start, _ = env.plant_state()
    for _ in range(15):  # small random moves of the targets: the object shifts in the grip
        batch = env.step(rng.uniform(-0.3, 0.3, (2, 12)))
        assert not (batch.terminated | batch.truncated).any()
    _, X_HO, _ = env.plant_state()
    X_hat, _, _ = env.estimated_state()
    moved_rotation, moved_position = pose_errors(X_HO, X_start)
    rotation, position = pose_errors(X_hat, X_HO)
    assert np.all(moved_rotation > 0.01) or np.all(moved_position > 1e-3)  # it did move
    # Not exact: the plant's contact solve couples the copies within its tolerance.
    assert np.all(rotation < 0.01) and np.all(position < 1e-3)
    assert np.all(rotation < moved_rotation / 3)


def test_a_model_on_its_own_clock_takes_the_envs_plant_updates():
    # The env's clock and a model's, advanced by other sums of the same periods, differ by
    # rounding (after two policy steps 0.1 against 0.09999999999999999); a policy step set
    # from the env's state must still take the env's plant updates, not one more or less.
    config = env_config(1, time_step=1.0 / 60.0)
    env, model = InHandEnv(config), InHandEnv(config)
    env.set_coupling(0.0)
    env.reset(seed=0)
    model.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(6):
        start = env.copy_state(0)
        env.step(rng.uniform(-0.6, 0.6, (1, 12)))
        model.set_copy_state(0, start)
        for q_measured in env.measured_joint_angles()[0]:
            model.simulate(env.joint_targets(), config.sensor_period)
            np.testing.assert_allclose(model.plant_state()[0][0], q_measured, atol=1e-5)


@pytest.mark.parametrize("estimate", ["mean", "heaviest"])
def test_the_measured_joints_pick_the_particle_that_started_at_the_true_pose(estimate):
    config = env_config(1)
    env = InHandEnv(config)
    env.set_coupling(0.0)
    env.reset(seed=0)
    tracking = ModelTrackingConfig(
        particles=8, rotation_noise=0.0, position_noise=0.0, estimate=estimate
    )
    tracker = ModelTracker(InHandEnv(replace(config, num_copies=8)), 1, tracking)
    _, X_HO, _ = env.plant_state()
    tracker.reset(0, X_HO[0], position_std=0.004, rotation_std=0.05)  # first: the true pose
    spread_rotation, spread_position = pose_errors(tracker.particles(0)[0][1:], X_HO[0])
    assert np.all((spread_rotation > 0.01) | (spread_position > 2e-3))
    start = env.copy_state(0)
    env.step(np.full((1, 12), 0.5))
    _, X_after, _ = env.plant_state()
    X_hat = tracker.update(0, start, env.joint_targets()[0], env.measured_joint_angles()[0])
    heaviest = tracker.particles(0)[0][0]
    rotation, position = pose_errors(heaviest, X_after[0])
    assert rotation < 1e-3 and position < 1e-4
    rotation, position = pose_errors(X_hat, X_after[0])
    assert rotation < 0.5 * np.median(spread_rotation) and position < 1e-3
    if estimate == "heaviest":
        assert np.array_equal(X_hat, heaviest)


@pytest.mark.parametrize("noise", [0.0, 0.004])
def test_the_joint_misfit_is_the_noise_at_the_true_pose_and_grows_off_it(noise):
    # The env's own physics and no jitter: particles all at the true pose fit the measured
    # joints to their noise; all 0.15 rad off it, the fingers stop elsewhere than measured
    # (by a few milliradians: the joints tell an orientation error only weakly).
    config = replace(env_config(1), randomization=replace(NO_RANDOMIZATION, q_noise_std=noise))
    env = InHandEnv(config)
    env.set_coupling(0.0)
    env.reset(seed=0)
    _, X_HO, _ = env.plant_state()
    X_off = X_HO[0].copy()
    X_off[:3, :3] = X_off[:3, :3] @ Rotation.from_rotvec([0.15, 0.0, 0.0]).as_matrix()
    trackers = []
    for X_start in (X_HO[0], X_off):
        tracker = ModelTracker(InHandEnv(replace(config, num_copies=3)), 1, STILL_PARTICLES)
        tracker.reset(0, X_start, position_std=0.0, rotation_std=0.0)
        assert tracker.misfits()[0] == 0.0  # nothing measured yet
        trackers.append(tracker)
    start = env.copy_state(0)
    env.step(np.full((1, 12), 0.5))
    for tracker in trackers:
        tracker.update(0, start, env.joint_targets()[0], env.measured_joint_angles()[0])
    at_true, off = (tracker.misfits()[0] for tracker in trackers)
    if noise == 0.0:
        assert at_true < 1e-4 and off > 1e-3
    else:
        assert 0.5 * noise < at_true < 1.5 * noise  # the RMS of the noise alone


def test_bad_tracking_settings_are_named():
    with pytest.raises(ValueError, match="particles=1"):
        ModelTrackingConfig(particles=1)
    with pytest.raises(ValueError, match="joint_sigma"):
        ModelTrackingConfig(joint_sigma=0.0)
    with pytest.raises(ValueError, match="rotation_noise=-0.1"):
        ModelTrackingConfig(rotation_noise=-0.1)
    with pytest.raises(ValueError, match="estimate='median'"):
        ModelTrackingConfig(estimate="median")
    model = InHandEnv(env_config(2))
    with pytest.raises(ValueError, match="2 copies"):
        ModelTracker(model, 1, ModelTrackingConfig(particles=4))
    with pytest.raises(ValueError, match="tracked_misfits needs an env with"):
        model.tracked_misfits()


def test_trials_run_with_model_tracking_report_the_trackers_estimate(tiny_agent):
    # Holding still for 0.5 s: the untrained agent's estimator wanders off, the tracker stays
    # near the object the vision estimate started it at. Over 8 trials, on average: a trial
    # alone can go either way (the estimator's 0.05-0.28 rad against the tracker's 0.01-0.11).
    agent = InHandAgent.load(tiny_agent)
    grasps = load_grasps(agent.grasp_file(agent.object_name), stable_only=True)
    scripted = draw_trials(grasps, 8, np.random.default_rng(0), None)
    errors = {}
    for tracking in (False, True):
        options = TrialRunOptions(
            num_copies=2,
            workers=1,
            progress=False,
            env_overrides=TrialEnvOverrides(ModelTrackingConfig() if tracking else None),
        )
        outcomes = run_trials_parallel(agent, "cuboid", scripted, 0, options, policy="hold-still")
        errors[tracking] = outcomes["estimator_rotation_error"]
    assert errors[True].mean() < 0.1
    assert errors[True].mean() < 0.75 * errors[False].mean()


def test_trials_without_vision_noise_start_from_the_true_pose_on_the_same_trials(tiny_agent):
    # vision_noise (0, 0): the tactile estimate (and the tracker's particles) start at the
    # true pose; the trials draw the same grasps, goals and physics as with the env's error.
    agent = InHandAgent.load(tiny_agent)
    grasps = load_grasps(agent.grasp_file(agent.object_name), stable_only=True)
    scripted = tuple(draw_trials(grasps, 2, np.random.default_rng(0), None))
    starts = {}
    for noise in (None, (0.0, 0.0)):
        overrides = TrialEnvOverrides(vision_noise=noise)
        chunk = TrialChunk(str(tiny_agent), "cuboid", 2, 0, scripted, env_overrides=overrides)
        _, env = chunk_environment(chunk)
        env.set_trials(list(scripted))
        env.reset(seed=0)
        physics = [(s.friction, s.mass) for s in map(env.copy_state, range(2))]
        starts[noise] = env.privileged_state()[0], env.estimated_state()[0], physics
    (X_HO, X_HO_hat, physics), (X_HO_noisy, X_HO_hat_noisy, physics_noisy) = (
        starts[(0.0, 0.0)],
        starts[None],
    )
    np.testing.assert_allclose(X_HO_hat, X_HO, atol=1e-6)
    assert np.linalg.norm(X_HO_hat_noisy[:, :3, 3] - X_HO_noisy[:, :3, 3], axis=1).min() > 1e-4
    np.testing.assert_array_equal(X_HO, X_HO_noisy)
    assert physics == physics_noisy
    with pytest.raises(ValueError, match=r"vision_noise must be .* got \(0.003, -0.1\)"):
        TrialEnvOverrides(vision_noise=(0.003, -0.1))


def test_a_particle_whose_simulation_blew_up_weighs_nothing():
    config = env_config(1)
    env = InHandEnv(config)
    env.reset(seed=0)
    model = InHandEnv(replace(config, num_copies=4))
    tracker = ModelTracker(model, 1, STILL_PARTICLES_4)
    _, X_HO, _ = env.plant_state()
    tracker.reset(0, X_HO[0], position_std=0.0, rotation_std=0.0)
    simulated = model.plant_state

    def blown_up():  # the last particle's simulation ends in NaN
        q, X, V = simulated()
        X[-1] = np.nan
        return q, X, V

    model.plant_state = blown_up
    start = env.copy_state(0)
    env.step(np.zeros((1, 12)))
    estimate = tracker.update(0, start, env.joint_targets()[0], env.measured_joint_angles()[0])
    _, X_after, _ = env.plant_state()
    rotation, position = pose_errors(estimate, X_after[0])
    assert rotation < 1e-3 and position < 1e-4
    assert np.isfinite(tracker.particles(0)[0]).all()


def test_a_model_whose_state_blew_up_gives_nan_until_its_state_is_set_again():
    model = InHandEnv(env_config(2))
    model.reset(seed=0)
    state = model.copy_state(0)
    blown_up = state.X_HO.copy()
    blown_up[0, 3] = np.nan
    model.set_copy_state(1, replace(state, X_HO=blown_up))
    targets = model.joint_targets()
    assert np.isnan(model.simulate(targets, 0.05)).all()
    for k in range(2):
        model.set_copy_state(k, state)
    X_HO = model.simulate(targets, 0.05)
    fresh = InHandEnv(env_config(1))
    fresh.reset(seed=0)
    fresh.set_copy_state(0, state)
    X_fresh = fresh.simulate(targets[:1], 0.05)
    rotation, position = pose_errors(X_HO, X_fresh)
    assert np.all(rotation < 1e-3) and np.all(position < 1e-4)  # as a fresh model goes on


def test_the_particles_cannot_fall_out_of_the_hand_while_the_trial_goes_on():
    # The model's hand opens while the joints measured stay where they were: every particle
    # falls in the model, and none may leave the drop distance of the trial's start.
    config = env_config(1)
    env = InHandEnv(config)
    env.reset(seed=0)
    model = InHandEnv(replace(config, num_copies=4))
    tracker = ModelTracker(model, 1, replace(STILL_PARTICLES_4, rotation_noise=0.01))
    start = env.copy_state(0)
    tracker.reset(0, start.X_HO, position_std=0.0, rotation_std=0.0)
    opened = np.full(12, -1.0)  # clipped to the joint limits: the hand lets go
    measured = np.tile(env.plant_state()[0][0], (3, 1))
    offsets = []
    for _ in range(12):
        X_hat = tracker.update(0, start, opened, measured)
        offsets.append(np.linalg.norm(X_hat[:3, 3] - start.X_HO[:3, 3]))
    particles, _ = tracker.particles(0)
    assert np.isfinite(particles).all()
    assert max(offsets) < config.drop_distance


def test_friction_particles_spread_over_the_range_and_follow_the_measured_joints():
    # The env's friction is 0.7, the low end of the tracker's range [0.7, 1.1] (its middle
    # 0.9 is what a tracker without friction particles simulates). Eight particles start at
    # the true pose with frictions 0.7 ... 1.1; after 15 steps of random targets the joints
    # measured have kept those whose friction is near 0.7.
    config = replace(env_config(1), randomization=replace(NO_RANDOMIZATION, friction=[0.7, 0.7]))
    env = InHandEnv(config)
    env.set_coupling(0.0)
    env.reset(seed=0)
    tracking = ModelTrackingConfig(
        particles=8, rotation_noise=0.0, position_noise=0.0, friction_particles=True
    )
    model = InHandEnv(replace(config, num_copies=8))
    tracker = ModelTracker(model, 1, tracking, friction_range=[0.7, 1.1])
    _, X_HO, _ = env.plant_state()
    tracker.reset(0, X_HO[0], position_std=0.0, rotation_std=0.0)
    np.testing.assert_allclose(np.sort(tracker.frictions(0)), np.linspace(0.7, 1.1, 8))
    assert tracker.friction_estimates()[0] == pytest.approx(0.9)
    rng = np.random.default_rng(0)
    for _ in range(15):
        start = env.copy_state(0)
        env.step(rng.uniform(-0.6, 0.6, (1, 12)))
        tracker.update(0, start, env.joint_targets()[0], env.measured_joint_angles()[0])
    frictions = tracker.frictions(0)
    assert np.all((0.7 <= frictions) & (frictions <= 1.1))
    assert tracker.friction_estimates()[0] < 0.8  # nearer the true 0.7 than the middle 0.9
    without = ModelTracker(
        InHandEnv(replace(config, num_copies=8)), 1, replace(tracking, friction_particles=False)
    )
    np.testing.assert_array_equal(without.frictions(0), np.full(8, 0.7))  # the model's own
    with pytest.raises(ValueError, match=r"friction_particles=True needs the env's friction"):
        ModelTracker(InHandEnv(replace(config, num_copies=8)), 1, tracking)
    with pytest.raises(ValueError, match=r"friction_noise=-0.01"):
        ModelTrackingConfig(friction_noise=-0.01)


def test_a_copy_reset_with_a_generator_draws_its_particles_from_it_alone():
    """Two copies reset from the same pose with equally seeded generators (one after draws of
    its own) scatter, weigh and resample their particles alike: the env gives each trial its
    own generator, so a trial's tracking does not depend on which copy runs it."""
    env = InHandEnv(env_config(1))
    env.reset(seed=0)
    model = InHandEnv(replace(env_config(1), num_copies=4))
    tracker = ModelTracker(model, 2, ModelTrackingConfig(particles=4))
    _, X_HO, _ = env.plant_state()
    tracker.reset(1, X_HO[0], position_std=0.003, rotation_std=0.03)  # draws of its own
    for k in (0, 1):
        tracker.reset(k, X_HO[0], 0.003, 0.03, rng=np.random.default_rng(7))
    np.testing.assert_array_equal(tracker.particles(0)[0], tracker.particles(1)[0])
    start = env.copy_state(0)
    env.step(np.zeros((1, 12)))
    estimates = [
        tracker.update(k, start, env.joint_targets()[0], env.measured_joint_angles()[0])
        for k in (0, 1)
    ]
    np.testing.assert_array_equal(estimates[0], estimates[1])
    np.testing.assert_array_equal(tracker.particles(0)[0], tracker.particles(1)[0])
    assert np.abs(tracker.particles(0)[0][1:, :3, 3] - X_HO[0, :3, 3]).max() > 1e-4  # scattered


def test_a_model_with_the_trials_friction_follows_the_object_the_middle_one_loses():
    # The env's friction is 0.7; a model of friction 0.9 (the middle of a range) tracks the
    # random moves less well than the same model taking the trial's friction (privileged).
    config = replace(env_config(1), randomization=replace(NO_RANDOMIZATION, friction=[0.7, 0.7]))
    env = InHandEnv(config)
    env.set_coupling(0.0)
    env.reset(seed=0)
    middle = replace(config, num_copies=3, randomization=NO_RANDOMIZATION)  # friction 0.9
    trackers = [
        ModelTracker(InHandEnv(middle), 1, replace(STILL_PARTICLES, trial_physics=physics))
        for physics in ([], ["friction"])
    ]
    _, X_HO, _ = env.plant_state()
    for tracker in trackers:
        tracker.reset(0, X_HO[0], position_std=0.0, rotation_std=0.0)
    rng = np.random.default_rng(0)
    for _ in range(15):
        start = env.copy_state(0)
        env.step(rng.uniform(-0.6, 0.6, (1, 12)))
        estimates = [
            tracker.update(0, start, env.joint_targets()[0], env.measured_joint_angles()[0])
            for tracker in trackers
        ]
    _, X_HO, _ = env.plant_state()
    (rotation_middle, rotation_trial), _ = pose_errors(np.stack(estimates), X_HO)
    assert rotation_trial < 1e-3  # the env's physics: the object followed (3e-6 rad)
    assert rotation_middle > 0.005  # friction 0.9 for 0.7 (0.017 rad)
    with pytest.raises(ValueError, match=r"\['mass_scale'\] not of"):
        ModelTrackingConfig(trial_physics=["mass_scale"])
    with pytest.raises(ValueError, match="friction_particles=True and trial_physics"):
        ModelTrackingConfig(friction_particles=True, trial_physics=["friction"])


def test_the_particles_start_spread_about_the_start_by_the_vision_noise_or_their_own():
    # Without a vision error the particles all start at the true pose, unless given a
    # spread of their own.
    def start_particles(start_spread: list[float]) -> tuple[np.ndarray, np.ndarray]:
        tracking = ModelTrackingConfig(particles=4, start_spread=start_spread)
        env = InHandEnv(env_config(1, model_tracking=True, tracking=tracking))
        env.reset(seed=0)
        _, X_HO, _ = env.plant_state()
        return pose_errors(env.tracked_particles(0)[0], X_HO[0])

    rotation, position = start_particles([])
    assert rotation.max() < 1e-9 and position.max() < 1e-12
    rotation, position = start_particles([0.003, 0.03])
    assert np.all(position[1:] > 1e-4) and np.all(rotation[1:] > 1e-3)
    assert position[0] < 1e-12  # the first particle is the estimate itself
    with pytest.raises(ValueError, match=r"start_spread=\[0.003\] must be"):
        ModelTrackingConfig(start_spread=[0.003])
