"""The Drake in-hand environment: interface, rewards, success and drop detection."""

import numpy as np
import pytest

from drake_dex.assets import models_dir
from drake_dex.learning.inhand_env import InHandEnv, InHandEnvConfig, RandomizationConfig


@pytest.fixture(scope="module")
def env():
    return InHandEnv(InHandEnvConfig(num_copies=2, seed=0))


def test_reset_is_deterministic_and_shapes_match(env):
    a = env.reset(3)
    a.check(2, env.policy_obs_dim, env.critic_obs_dim)
    b = env.reset(3)
    np.testing.assert_array_equal(a.policy_obs, b.policy_obs)
    batch = env.step(np.zeros((2, 12)))
    batch.check(2, env.policy_obs_dim, env.critic_obs_dim)
    assert np.all(np.isfinite(batch.policy_obs))


def test_holding_still_keeps_the_object_and_penalties_are_small(env):
    env.reset(0)
    for _ in range(20):
        batch = env.step(np.zeros((2, 12)))
    # Stable grasps: holding the targets neither drops the object nor moves it far.
    assert batch.info["drop"].sum() == 0
    assert np.all(batch.info["reward/position"] > -1.0 * 0.02)
    assert np.all(batch.info["reward/action"] == 0.0)


def test_reward_signs_on_scripted_motions(env):
    env.reset(1)
    # Teleport the goal onto the object's current orientation: success, sparse reward.
    _, X_HO, _ = env._read()
    env._R_HG[:] = X_HO[:, :3, :3]
    env._prev_angle[:] = 0.5
    batch = env.step(np.zeros((2, 12)))
    assert np.all(batch.info["success"] == 1.0) and np.all(batch.reward_sparse > 0)
    # Rotation term rewards the angle decrease 0.5 -> ~0.
    assert np.all(batch.info["reward/rotation"] > 0.4)
    # Large actions cost an action penalty.
    batch = env.step(np.ones((2, 12)))
    assert np.all(batch.info["reward/action"] < 0)


def test_closeness_reward_is_positive_and_grows_toward_the_goal():
    config = InHandEnvConfig(num_copies=2, seed=0)
    config.reward.closeness = 0.1
    env = InHandEnv(config)
    env.reset(1)
    _, X_HO, _ = env._read()
    # Copy 0's goal is its current orientation, copy 1's a half turn away from it.
    env._R_HG[0] = X_HO[0, :3, :3]
    env._R_HG[1] = X_HO[1, :3, :3] @ np.diag([1.0, -1.0, -1.0])
    batch = env.step(np.zeros((2, 12)))
    closeness = batch.info["reward/closeness"]
    distance = batch.info["info/goal_distance"]
    np.testing.assert_allclose(closeness, 0.1 / (distance + 0.1))
    assert distance[0] < 0.05 and abs(distance[1] - np.pi) < 0.05
    assert closeness[0] > 0.6 and 0.0 < closeness[1] < 0.035
    with pytest.raises(ValueError, match="reward.closeness"):
        config.reward.closeness = -1.0
        config.validate()


def test_drop_is_detected_and_ends_the_episode(env):
    env.reset(2)
    # Pull the object out of the hand: more than drop_distance from its start.
    body = env._object_bodies[0]
    X = env._plant.EvalBodyPoseInWorld(env._plant_context, body)
    from pydrake.math import RigidTransform

    env._plant.SetFreeBodyPose(
        env._plant_context, body, RigidTransform(X.rotation(), X.translation() + [0, 0, -0.2])
    )
    batch = env.step(np.zeros((2, 12)))
    assert batch.terminated[0] and batch.info["drop"][0] == 1.0
    assert batch.info["reward/drop"][0] < 0
    assert not batch.terminated[1]


def test_friction_and_contact_stiffness_are_drawn_per_episode_in_the_context():
    config = InHandEnvConfig(num_copies=4, seed=3)
    env = InHandEnv(config)
    env.reset(0)
    friction, stiffness = env.contact_parameters()
    low, high = config.randomization.friction
    assert np.all((friction >= low - 1e-12) & (friction <= high + 1e-12))
    assert np.ptp(friction) > 0.01 and np.ptp(stiffness) > 100.0
    s_low, s_high = (
        np.array(config.randomization.contact_stiffness_scale) * config.contact_stiffness
    )
    assert np.all((stiffness >= s_low) & (stiffness <= s_high))
    env.reset(1)
    assert not np.allclose(env.contact_parameters()[0], friction)
    with pytest.raises(ValueError, match="randomization.friction"):
        InHandEnvConfig(randomization=RandomizationConfig(friction=[0.5, 2.0])).validate()


def test_impedance_gains_are_drawn_per_episode():
    config = InHandEnvConfig(num_copies=4, seed=3)
    env = InHandEnv(config)
    env.reset(0)
    gains = env.controller_gains()
    scale = gains[:, 0] / config.impedance.kp
    low, high = config.randomization.gain_scale
    assert np.all((scale >= low - 1e-12) & (scale <= high + 1e-12)) and np.ptp(scale) > 0.01
    np.testing.assert_allclose(gains[:, 1] / config.impedance.kd, scale)  # Kp, Kd together
    env.reset(1)
    assert not np.allclose(env.controller_gains(), gains)


def test_model_level_gains_change_a_running_simulation():
    """The env randomises gains through JointActuator.set_controller_gains on the model
    (pydrake binds no per-Context overload); this holds only while the plant reads the
    model's gains at each discrete update, which this 1-DoF joint checks."""
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import PdControllerGains, RevoluteJoint, SpatialInertia
    from pydrake.systems.analysis import Simulator

    def q_after(kp_late: float) -> float:
        plant = MultibodyPlant(0.01)
        body = plant.AddRigidBody("b", SpatialInertia.SolidSphereWithMass(1.0, 0.1))
        joint = plant.AddJoint(
            RevoluteJoint("j", plant.world_frame(), body.body_frame(), [0, 0, 1])
        )
        actuator = plant.AddJointActuator("a", joint)
        actuator.set_controller_gains(PdControllerGains(p=1.0, d=0.1))
        plant.Finalize()
        simulator = Simulator(plant)
        context = simulator.get_mutable_context()
        plant.get_desired_state_input_port(joint.model_instance()).FixValue(context, [1.0, 0.0])
        plant.get_actuation_input_port().FixValue(context, [0.0])
        simulator.AdvanceTo(0.05)
        actuator.set_controller_gains(PdControllerGains(p=kp_late, d=0.1))
        simulator.AdvanceTo(0.1)
        return plant.GetPositions(context)[0]

    assert q_after(1.0) < 0.6 < 0.95 < q_after(100.0)  # stiff after the change: at the target


def test_goals_start_outside_the_curriculum_minimum_angle():
    config = InHandEnvConfig(num_copies=4, seed=0)
    config.curriculum.min_angle = config.success_angle
    env = InHandEnv(config)
    distances = []
    for seed in range(3):
        env.reset(seed)
        distances.append(env.step(np.zeros((4, 12))).info["info/goal_distance"])
    # One 50 ms step of holding still turns the object by far less than 0.05 rad.
    assert np.min(distances) > config.success_angle - 0.05
    assert np.max(distances) <= config.curriculum.start_angle + 0.05


def test_uniform_fraction_mixes_the_evaluation_goals_into_the_curriculum():
    """With `uniform_fraction` 1 every goal comes from the band up to pi (97 % of them lie
    beyond 0.85 rad); at 0 none lies beyond the curriculum's 0.8 rad."""
    config = InHandEnvConfig(num_copies=4, seed=0)
    config.curriculum.min_angle = config.success_angle
    env = InHandEnv(config)
    beyond = {}
    for fraction in (0.0, 1.0):
        env.config.curriculum.uniform_fraction = fraction
        distances = []
        for seed in range(4):
            env.reset(seed)
            distances.append(env.step(np.zeros((4, 12))).info["info/goal_distance"])
        beyond[fraction] = np.mean(np.concatenate(distances) > config.curriculum.start_angle + 0.05)
    assert beyond[0.0] == 0.0 and beyond[1.0] > 0.75
    bad = InHandEnvConfig()
    bad.curriculum.uniform_fraction = 1.5
    with pytest.raises(ValueError, match="uniform_fraction=1.5"):
        InHandEnv(bad)


def test_success_modulo_symmetry_counts_a_half_turn_of_the_cuboid_as_reached():
    """The cuboid's turn by pi about its long axis maps it onto itself: with
    `success_modulo_symmetry` a goal there is reached at once; with the paper's plain
    distance it is pi away."""
    R_OS = np.diag([-1.0, -1.0, 1.0])  # pi about z (the cuboid's 20 cm axis)
    outcomes = {}
    for modulo in (False, True):
        env = InHandEnv(InHandEnvConfig(num_copies=1, seed=0, success_modulo_symmetry=modulo))
        R_HO = env._copies[0].X_HO[0, :3, :3]
        env.set_trials([(0, R_HO @ R_OS)])
        env.reset(0)
        assert env._prev_angle[0] == pytest.approx(0.0 if modulo else np.pi, abs=1e-6)
        batch = env.step(np.zeros((1, 12)))
        outcomes[modulo] = batch.info["info/goal_distance"][0], batch.info["success"][0]
    assert outcomes[True][0] < 0.05 and outcomes[True][1] == 1.0
    assert outcomes[False][0] > np.pi - 0.05 and outcomes[False][1] == 0.0


def test_success_at_timeout_judges_a_goal_once_after_its_time():
    """A goal on the object's own orientation is reached at the first step; under the paper's
    protocol (`success_at_timeout`) it is judged only when `goal_timeout` has passed."""
    steps_to_success = {}
    for at_timeout in (False, True):
        config = InHandEnvConfig(num_copies=1, seed=0, goal_timeout=0.25)
        config.success_at_timeout = at_timeout
        env = InHandEnv(config)
        env.set_trials([(0, env._copies[0].X_HO[0, :3, :3])])
        env.reset(0)
        for step in range(1, 7):
            batch = env.step(np.zeros((1, 12)))
            if batch.info["success_evaluated"][0]:
                assert batch.info["success"][0] == 1.0 and batch.reward_sparse[0] > 0
                # Either way the goal was first reached at the first step (0.05 s).
                assert batch.info["info/first_entry_time"][0] == pytest.approx(0.05)
                steps_to_success[at_timeout] = step
                break
            assert batch.reward_sparse[0] == 0.0
    assert steps_to_success == {False: 1, True: 5}  # 0.25 s at 20 Hz


def test_bad_config_and_actions_are_named():
    with pytest.raises(ValueError, match="'cubiod' not found"):
        InHandEnv(InHandEnvConfig(object="cubiod"))
    bad = InHandEnvConfig()
    bad.curriculum.min_angle = 1.0
    with pytest.raises(ValueError, match="curriculum.min_angle=1.0"):
        InHandEnv(bad)
    bad.curriculum.start_angle = 3.2
    with pytest.raises(ValueError, match="curriculum.start_angle=3.2 must be at most pi"):
        InHandEnv(bad)
    with pytest.raises(FileNotFoundError, match="nope.npz"):
        InHandEnv(InHandEnvConfig(grasps=str(models_dir() / "grasps" / "nope.npz")))


def test_the_lagged_approximation_holds_the_grasp_where_sap_holds_it(env):
    from pydrake.multibody.plant import DiscreteContactApproximation

    lagged = InHandEnv(InHandEnvConfig(num_copies=2, seed=0, contact_approximation="lagged"))
    assert lagged.plant.get_discrete_contact_approximation() == DiscreteContactApproximation.kLagged
    positions = []
    for each in (env, lagged):
        each.reset(0)
        for _ in range(40):  # 2 s of held targets
            batch = each.step(np.zeros((2, 12)))
        assert batch.info["drop"].sum() == 0
        positions.append(each._read()[1][:, :3, 3])
    # Friction bounded by the last step's normal impulse settles the object within ~1.5 mm
    # of where SAP settles it (measured 1.0 and 1.5 mm).
    assert np.linalg.norm(positions[1] - positions[0], axis=1).max() < 3e-3
    with pytest.raises(ValueError, match="'tamsi' unknown; use sap, lagged, similar"):
        InHandEnv(InHandEnvConfig(contact_approximation="tamsi"))


def test_trials_run_under_the_contact_approximation_they_name():
    from drake_dex.learning.agent import InHandAgent
    from drake_dex.learning.evaluation import TrialEnvOverrides, evaluation_env_config

    agent = InHandAgent.load("cuboid_dagger_tau_uniform")
    assert agent.config.env.contact_approximation == "sap"
    assert evaluation_env_config(agent, 2, 0).contact_approximation == "sap"
    named = evaluation_env_config(
        agent, 2, 0, env_overrides=TrialEnvOverrides(contact_approximation="lagged")
    )
    assert named.contact_approximation == "lagged"
    with pytest.raises(ValueError, match="'tamsi' unknown"):
        TrialEnvOverrides(contact_approximation="tamsi")


def test_bad_actions_are_named(env):
    env.reset(0)
    with pytest.raises(ValueError, match="actions must be finite"):
        env.step(np.full((2, 12), np.nan))


def test_curriculum_state_round_trips_and_a_bad_angle_is_named(env):
    saved = env.curriculum_state()
    try:
        env.set_curriculum_state({"max_goal_angle": 1.3, "recent_success": [1.0, 0.0]})
        assert env.curriculum_angle() == 1.3
        assert env.curriculum_state()["recent_success"] == [1.0, 0.0]
        with pytest.raises(ValueError, match="max_goal_angle=4.0"):
            env.set_curriculum_state({"max_goal_angle": 4.0, "recent_success": []})
        # A run configured with start_angle 3.1416 (pi rounded up) stores that angle, and
        # resumes from it.
        env.set_curriculum_state({"max_goal_angle": 3.1416, "recent_success": []})
        assert env.curriculum_angle() == 3.1416
    finally:
        env.set_curriculum_state(saved)
    assert env.curriculum_state() == saved


def test_gymnasium_env_checker_passes():
    from gymnasium.utils.env_checker import check_env

    from drake_dex.learning.gym_env import InHandGymEnv

    env = InHandGymEnv(InHandEnvConfig(seed=0))
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=7)
    again, _ = env.reset(seed=7)
    np.testing.assert_array_equal(obs, again)  # deterministic under a seed
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert np.all(np.isfinite(obs)) and np.isfinite(reward)


def test_dropping_never_pays_more_than_holding_with_default_weights():
    # With gamma 0.99 the per-step penalties sum to at most ~100 steps' worth; a drop must
    # cost more than a worst-case hold (offset 2 cm, joint error 0.3 rad each, full actions).
    w = InHandEnvConfig().reward
    worst_step = w.position * 0.02 + w.joint * 12 * 0.3**2 + w.action * 12
    assert w.drop > worst_step / (1 - 0.99)


def test_shape_pool_env_gives_each_copy_its_own_object(tmp_path):
    from dataclasses import replace

    from drake_dex.objects import get_object
    from drake_dex.planning.candidates import shape_pool_object
    from drake_dex.planning.grasp import load_grasps, save_grasp_object

    assert shape_pool_object(0, 3) == shape_pool_object(0, 3) != shape_pool_object(1, 3)
    # A two-object pool from committed sets (planning one takes a minute): renamed, so
    # the env must build them from the specs stored in the files.
    for index, name in enumerate(["cube", "sphere"]):
        spec = replace(get_object(name), name=f"shape_{index:03d}")
        grasps = [
            replace(g, object_name=spec.name)
            for g in load_grasps(models_dir() / "grasps" / f"{name}.npz")
        ]
        save_grasp_object(tmp_path / f"{spec.name}.npz", grasps, spec)
    env = InHandEnv(InHandEnvConfig(object="shapes", grasps=str(tmp_path), num_copies=3, seed=0))
    assert [c.spec.name for c in env._copies] == ["shape_000", "shape_001", "shape_000"]
    batch = env.reset(0)
    batch = env.step(np.zeros((3, 12)))
    assert np.all(np.isfinite(batch.policy_obs)) and not batch.terminated.any()
    # The shape encodings differ between the cube and the sphere copies.
    shape = batch.info["estimator/shape"]
    assert np.abs(shape[0] - shape[1]).max() > 1e-3
    with pytest.raises(ValueError, match="one object"):
        env.set_trials([(0, np.eye(3))])
    with pytest.raises(ValueError, match="grasps pool"):
        InHandEnv(InHandEnvConfig(object="shapes", grasps=str(tmp_path / "none")))


def test_a_sustained_finger_synergy_turns_the_grasped_object_and_holding_still_does_not():
    """The task is feasible in this simulation: moving the joint targets in a coordinated
    pattern for 1.5 s turns the grasped cuboid by more than 0.5 rad without dropping it (for
    some of six synergies; which ones depends on the grasp), while holding still turns it
    less than 0.1 rad. Every copy starts from the same grasp; copy k runs synergy k."""
    from drake_dex.geometry import rotation_distance

    f = np.array
    synergies = np.stack(
        [
            np.tile([1.0, 0, 0], 4),  # abduct every finger
            f([0, 1.0, 1.0] * 3 + [0, -1.0, -1.0]),  # flex the fingers, extend the thumb
            f([0, -1.0, -1.0] * 3 + [0, 1.0, 1.0]),  # the reverse
            f([0, 1.0, 1.0, 0, 0, 0, 0, -1.0, -1.0, 0, 0, 0]),  # f1 flexes, f3 extends
            f([0, 1.0, 0, 0, 1.0, 0, 0, -1.0, 0, 0, 0, 0]),  # knuckles f1, f2 against f3
            f([1.0, 0, 0] * 3 + [-1.0, 0, 0]),  # abduct the fingers against the thumb
            np.zeros(12),  # hold still
        ]
    )
    n = len(synergies)
    env = InHandEnv(InHandEnvConfig(num_copies=n, seed=0, goal_timeout=100.0, drop_distance=0.08))
    for grasp in (0, 5):
        env.set_trials([(grasp, np.eye(3))] * n)
        env.reset(0)
        _, X_start, _ = env._read()
        dropped = np.zeros(n, bool)
        for _ in range(30):  # 1.5 s at 0.015 rad per step
            dropped |= env.step(0.3 * synergies).terminated
        _, X_end, _ = env._read()
        turned = rotation_distance(X_start[:, :3, :3], X_end[:, :3, :3])
        assert np.any((turned[:-1] > 0.5) & ~dropped[:-1]), (grasp, turned, dropped)
        assert turned[-1] < 0.1 and not dropped[-1], (grasp, turned[-1])


def test_goal_distance_modulo_symmetry_over_a_mixed_pool_matches_each_copy_alone():
    from drake_dex.geometry import uniform_rotations
    from drake_dex.perception.symmetry import rotation_error_modulo_symmetry

    config = InHandEnvConfig(object="shapes", num_copies=4, seed=0, success_modulo_symmetry=True)
    env = InHandEnv(config)
    rng = np.random.default_rng(0)
    env._R_HG[:] = uniform_rotations(rng, 4)
    R_HO = uniform_rotations(rng, 3)
    k = np.array([3, 0, 2])
    expected = [
        rotation_error_modulo_symmetry(R_HO[j], env._R_HG[i], env._groups[i])
        for j, i in enumerate(k)
    ]
    np.testing.assert_allclose(env._goal_distance(R_HO, k), expected, atol=1e-9)


def two_layouts(goal_timeout: float) -> tuple[InHandEnv, InHandEnv]:
    """A one-copy and a two-copy env, reset, with the same two scripted trials: trial 1 runs
    on copy 0 of the first after trial 0, on copy 1 of the second from the reset."""
    envs = []
    for n in (1, 2):
        env = InHandEnv(
            InHandEnvConfig(num_copies=n, seed=0, max_goals=1, goal_timeout=goal_timeout)
        )
        env.set_trials([(0, np.eye(3)), (3, np.eye(3))])
        env.reset(5)
        envs.append(env)
    return envs[0], envs[1]


def test_a_scripted_trial_draws_the_same_physics_whichever_copy_takes_it():
    """Trial 1 starts on copy 1 at the reset of a two-copy env and on copy 0, after trial 0
    ends, in a one-copy env: its mass, friction, stiffness, gains and vision error match."""
    one, two = two_layouts(goal_timeout=0.1)
    for _ in range(2):  # trial 0's 0.1 s; the copy then starts trial 1
        one.step(np.zeros((1, 12)))
    assert one._trial_of_copy[0] == 1 and two._trial_of_copy[1] == 1
    a, b = one.copy_state(0), two.copy_state(1)
    assert (a.mass, a.friction, a.contact_stiffness) == (b.mass, b.friction, b.contact_stiffness)
    np.testing.assert_array_equal(np.asarray(a.gains), np.asarray(b.gains))
    np.testing.assert_array_equal(one._p_HO_hat_start[0], two._p_HO_hat_start[1])


def test_a_scripted_trial_measures_the_same_joint_noise_whichever_copy_takes_it():
    """As above, trial 1 on copy 0 of a one-copy env after trial 0 and on copy 1 of a
    two-copy env from the reset: its steps' joint measurements carry the same noise (the
    measured angles less the true ones at the step's last sample)."""
    one, two = two_layouts(goal_timeout=0.2)
    while one._trial_of_copy[0] != 1:  # trial 0 on the one copy
        one.step(np.zeros((1, 12)))
    noise = {"one": [], "two": []}
    for name, env, copy in (("one", one, 0), ("two", two, 1)):
        while True:
            env.step(np.zeros((env.num_envs, 12)))
            if env._trial_of_copy[copy] != 1:  # it ended and the copy was reset
                break
            noise[name].append(env._z[copy, -1, :12] - env._read_q()[copy])
    assert len(noise["one"]) == len(noise["two"]) >= 2
    assert np.abs(noise["one"]).max() > 1e-3  # there is noise to compare
    np.testing.assert_allclose(noise["one"], noise["two"], atol=1e-12)
