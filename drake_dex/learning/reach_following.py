"""A scripted, privileged policy that turns the object by following the in-grasp reach in
simulation: contacts may roll and slide (`InGraspReach` with `contacts: slide`).

Each policy step, for each copy, it reads the true hand joints and object pose, turns the
object's orientation by `step` along the geodesic toward the goal and solves the reach's
inverse kinematics for hand joints that hold the object there with the contacts it has
now, rolling them where it can and sliding them as little as it must (`InGraspReach.turn`
with a cost on each contact point's move over the object: without it, the solver's joints
slide the fingers over the object and the object stays). The joint targets move as those
joints move from the measured ones, so the squeeze that holds the object (`q_desired - q`,
the impedance's torques) stays. Where no waypoint is found, the targets are held. Closed
loop on the true state, each step starts afresh from wherever the object slipped to. With
`squeeze_gain`, each joint's measured squeeze s = q_d - q is also driven back to the grasp's
s(0), as `InGraspConfig.squeeze_gain` does for the scripted rotation: the walk keeps the
contacts on the surface, not the force that carries the weight, and the squeeze falls
before a drop without it.

It answers what `drake-dex inhand reach` leaves out: whether the sliding walk, which exists
kinematically for most goals, also holds the object under gravity and the contact forces.
"""

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from drake_dex.learning.in_grasp_reach import InGraspReach, ReachConfig
from drake_dex.learning.inhand_env import InHandEnv


@dataclass(frozen=True)
class ReachFollowingConfig:
    """How far ahead the follower aims."""

    step: float = 0.05  # [rad] the waypoint's turn from the current orientation
    hold_angle: float = 0.1  # [rad] within this of the goal the targets are held
    max_joint_step: float = 0.1  # [rad] a joint's change in one waypoint
    max_position_step: float = 0.003  # [m] the object's move in one waypoint
    contact_slide_cost: float = 1e4
    """[1/m^2] On each contact's slide over the object: the walk rolls its contacts where it
    can and slides them only as far as it must (0: whatever joints the solver finds, which
    slide the fingers over the object without turning it)."""
    squeeze_gain: float = 0.0
    """[1/s] Rate at which each joint's squeeze q_d - q returns to the grasp's, at the goal
    too (0: off, the waypoints' joint changes only)."""

    def __post_init__(self) -> None:
        if not (np.isfinite(self.squeeze_gain) and self.squeeze_gain >= 0):
            raise ValueError(f"ReachFollowingConfig.squeeze_gain={self.squeeze_gain} must be >= 0")
        if not self.contact_slide_cost >= 0:
            raise ValueError(
                f"ReachFollowingConfig.contact_slide_cost={self.contact_slide_cost} must be >= 0"
            )
        if not 0 < self.step <= 0.5:
            raise ValueError(f"ReachFollowingConfig.step={self.step} must lie in (0, 0.5] rad")
        if not 0 <= self.hold_angle < np.pi:
            raise ValueError(
                f"ReachFollowingConfig.hold_angle={self.hold_angle} must lie in [0, pi)"
            )


REACH_FOLLOWING = "reach-following"  # its name as a trial policy
DEFAULT_REACH_FOLLOWING = ReachFollowingConfig()


class ReachFollowing:
    """`policy(policy_obs) -> actions` for `env` (one object); it reads the env's true state
    and joint targets, not the obs."""

    def __init__(self, env: InHandEnv, config: ReachFollowingConfig = DEFAULT_REACH_FOLLOWING):
        specs = env.object_specs
        if any(spec.name != specs[0].name for spec in specs):
            raise ValueError("the reach follower needs an env with one object, not the shape pool")
        self._env, self._config = env, config
        self._reach = InGraspReach(
            specs[0],
            ReachConfig(
                contacts="slide",
                max_joint_step=config.max_joint_step,
                max_position_step=config.max_position_step,
            ),
        )
        self.solves = 0  # waypoints asked for

    def __call__(self, policy_obs: np.ndarray) -> np.ndarray:
        env, c = self._env, self._config
        X_HO, R_HG, _ = env.privileged_state()
        q_desired = env.joint_targets()
        squeeze, grasp_squeeze = env.squeeze_state()
        targets = q_desired - c.squeeze_gain * env.config.policy_period * (squeeze - grasp_squeeze)
        for k, hand in enumerate(env.hand_instances):
            rotvec = Rotation.from_matrix(R_HG[k] @ X_HO[k, :3, :3].T).as_rotvec()
            angle = float(np.linalg.norm(rotvec))
            if angle < c.hold_angle:
                continue
            turn = Rotation.from_rotvec(rotvec * min(c.step, angle) / angle).as_matrix()
            hand_q = env.plant.GetPositions(env.plant_context, hand)
            self.solves += 1
            solution = self._reach.turn(
                hand_q, X_HO[k], turn @ X_HO[k, :3, :3], c.contact_slide_cost
            )
            if solution is None:
                continue
            # The targets move as the waypoint's joints do: the squeeze that holds stays.
            targets[k] += (solution - hand_q).reshape(4, 4)[:, :3].ravel()
        actions = (targets - q_desired) / env.config.action_scale
        return np.clip(actions, -1.0, 1.0)
