"""The reach follower: one waypoint of the walk lands where it was asked, the follower holds
still at the goal and turns the object to a near goal in simulation, and bad settings are
clear errors."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from drake_dex.geometry import rotation_distance
from drake_dex.learning.in_grasp_reach import InGraspReach
from drake_dex.learning.inhand_env import InHandEnv, InHandEnvConfig
from drake_dex.learning.reach_following import ReachFollowing, ReachFollowingConfig
from drake_dex.objects import get_object
from drake_dex.planning.grasp import load_grasps

GRASPS = "models/grasps/cuboid_fingertips.npz"


def test_a_turn_puts_the_object_at_the_asked_orientation():
    grasp = load_grasps(GRASPS, stable_only=True)[0]
    reach = InGraspReach(get_object("cuboid"))
    driven = grasp.q.reshape(4, 3)
    hand_q = np.concatenate([driven, driven[:, 2:]], axis=1).ravel()
    X_HO = grasp.X_HO.GetAsMatrix4()
    R_HO_next = X_HO[:3, :3] @ Rotation.from_rotvec([0.05, 0.0, 0.0]).as_matrix()
    solution = reach.turn(hand_q, X_HO, R_HO_next)
    assert solution is not None and solution.shape == (16,)
    # The distal joints follow the middle ones, and the plant holds the solution's pose.
    assert np.allclose(solution.reshape(4, 4)[:, 3], solution.reshape(4, 4)[:, 2], atol=1e-6)
    assert rotation_distance(reach.object_pose()[:3, :3], R_HO_next) < 2e-3
    # Set again from the solution, the same state comes back.
    reach.set_state(solution, reach.object_pose())
    assert np.allclose(reach.object_pose()[:3, :3], R_HO_next, atol=2e-3)


def make_env(rotvec_O) -> InHandEnv:
    """One copy at stable grasp 3 with the goal its object orientation turned by `rotvec_O`
    (in O)."""
    config = InHandEnvConfig(object="cuboid", grasps=GRASPS, num_copies=1, max_goals=1)
    env = InHandEnv(config)
    grasp = load_grasps(GRASPS, stable_only=True)[3]
    R_HG = grasp.X_HO.rotation().matrix() @ Rotation.from_rotvec(rotvec_O).as_matrix()
    env.set_trials([(3, R_HG)])
    env.reset(seed=0)
    return env


def succeeds_within_a_second(env: InHandEnv, policy) -> bool:
    """Whether `policy(obs) -> actions` (None: holding still) gets the env's one copy to its
    goal within 20 policy steps."""
    for _ in range(20):
        batch = env.step(policy(None) if policy else np.zeros((1, 12)))
        if batch.terminated.any() or batch.truncated.any():
            break
    return bool(batch.info["success"].any())


def test_the_follower_holds_still_at_the_goal():
    env = make_env([0.0, 0.0, 0.0])
    follower = ReachFollowing(env, ReachFollowingConfig(hold_angle=0.3))
    assert np.array_equal(follower(None), np.zeros((1, 12)))
    assert follower.solves == 0


@pytest.mark.parametrize("policy", ["reach-following", "hold-still"])
def test_the_follower_turns_the_object_to_a_near_goal_that_holding_still_misses(policy):
    # A 0.6 rad turn about the cuboid's long axis: the follower gets there in well under a
    # second; holding still settles 0.45 rad away (frames or joint order wired wrongly would
    # turn it elsewhere).
    env = make_env([0.0, 0.0, -0.6])
    follower = ReachFollowing(env) if policy == "reach-following" else None
    assert succeeds_within_a_second(env, follower) == (policy == "reach-following")


def test_the_squeeze_gain_brings_the_squeeze_back_to_the_grasps():
    # Loosened by one step, then held (the goal is within the hold angle): without the gain
    # the squeeze drifts further from the grasp's as the object settles; with it, the
    # targets drive it back (a sign error would drive it away).
    departures = []
    for gain in (0.0, 5.0):
        env = make_env([0.0, 0.0, -0.6])
        follower = ReachFollowing(env, ReachFollowingConfig(hold_angle=0.7, squeeze_gain=gain))
        env.step(np.full((1, 12), -0.5))
        for _ in range(20):  # 1 s
            env.step(follower(None))
        squeeze, grasp_squeeze = env.squeeze_state()
        departures.append(np.linalg.norm(squeeze - grasp_squeeze))
    assert departures[1] < 0.5 * departures[0]


def test_bad_follower_settings_are_named():
    with pytest.raises(ValueError, match=r"ReachFollowingConfig.step=0.0"):
        ReachFollowingConfig(step=0.0)
    with pytest.raises(ValueError, match=r"ReachFollowingConfig.hold_angle=-0.1"):
        ReachFollowingConfig(hold_angle=-0.1)
    with pytest.raises(ValueError, match=r"ReachFollowingConfig.contact_slide_cost=-1.0"):
        ReachFollowingConfig(contact_slide_cost=-1.0)
    with pytest.raises(ValueError, match=r"ReachFollowingConfig.squeeze_gain=nan"):
        ReachFollowingConfig(squeeze_gain=float("nan"))
