"""A scripted in-grasp rotation baseline that sees the true object pose (privileged), or,
with `pose_source: estimate`, only the tactile estimate the policy sees.

It tells whether a grasp set leaves room to turn the object without finger gaiting. Each
fingertip is moved as if it were fixed to the object while the object turns toward the goal
and is pulled back to where it started in the hand:

    v_i = omega x (p_i - p_O) - k_p (p_O - p_O(0)),    omega = min(w_max, k_r angle) axis

in the hand frame H, with (axis, angle) of R_HG R_HO^T. The finger's joint velocities are the
damped least-squares solution of J_i qdot = v_i (the distal joint follows the middle one) and
are added to the joint targets. Left alone, the targets wind up: a fingertip that the object
blocks leaves its target running ahead, and the squeeze of the grasp (targets beyond
contact) grows while a finger that lost contact is not closed again. With `squeeze_gain`,
each joint's measured squeeze s = q_d - q is also driven back to the grasp's s(0):

    qdot_d += -k_s (s - s(0))

which keeps the joint torques of the grasp (the impedance gives tau = K_p s) and closes a
finger that lost its contact.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable
from scipy.spatial.transform import Rotation

from drake_dex.learning.inhand_env import InHandEnv
from drake_dex.modelgen.hand import FINGER_NAMES, HandGeometry

p_DT = np.array([0.0, HandGeometry().distal_length, 0.0])  # fingertip sphere centre in D


IN_GRASP_POLICIES = {"in-grasp": "true", "in-grasp-estimate": "estimate"}
"""Names of the scripted rotation as a trial policy or a teacher, and their `pose_source`."""


@dataclass(frozen=True)
class InGraspConfig:
    """Gains of the scripted in-grasp rotation."""

    max_angular_speed: float = 0.5  # [rad/s]
    angle_gain: float = 2.0  # [1/s] angular speed per rad of distance to the goal
    position_gain: float = 2.0  # [1/s] pull of the object back to its start in the hand
    damping: float = 1e-4  # [m^2] of the damped least squares
    squeeze_gain: float = 0.0
    """[1/s] Rate at which each joint's squeeze q_d - q returns to the grasp's (0: off, the
    rotation of the committed baselines)."""
    hold_angle: float = 0.0
    """[rad] Within this distance of the goal (by the pose it uses) the rotation stops and
    holds its targets: pushing on near the goal loosens the grasp over the goal's 10 s."""
    pose_source: str = "true"
    """"true": the true object pose and start position (privileged); "estimate": the
    tactile estimate and the vision estimate's start position, which the policy sees too."""

    def __post_init__(self) -> None:
        if self.pose_source not in IN_GRASP_POLICIES.values():
            raise ValueError(f"pose_source={self.pose_source!r} must be 'true' or 'estimate'")
        if not (np.isfinite(self.squeeze_gain) and self.squeeze_gain >= 0):
            raise ValueError(f"squeeze_gain={self.squeeze_gain} must be >= 0")
        if not 0.0 <= self.hold_angle < np.pi:
            raise ValueError(f"hold_angle={self.hold_angle} must lie in [0, pi)")


DEFAULT_IN_GRASP = InGraspConfig()


class InGraspRotation:
    """`policy(policy_obs) -> actions` for `env`; it reads the env's state (the true pose or
    the estimate, see `InGraspConfig.pose_source`), the plant's fingertips and, with a squeeze
    gain, the env's last joint sample (`InHandEnv.squeeze_state`), not the obs."""

    def __init__(self, env: InHandEnv, config: InGraspConfig = DEFAULT_IN_GRASP):
        self._env, self._config = env, config
        self._X_WH = env.X_WH  # the hands are welded: read once
        plant = env.plant
        self._fingers = []  # per copy: (distal frame, [proximal, knuckle, middle] v, distal v)
        for hand in env.hand_instances:
            fingers = []
            for f in FINGER_NAMES:
                v_driven = [
                    plant.GetJointByName(f"{f}_{j}", hand).velocity_start()
                    for j in ("proximal", "knuckle", "middle")
                ]
                v_distal = plant.GetJointByName(f"{f}_distal", hand).velocity_start()
                fingers.append((plant.GetFrameByName(f"{f}_distal", hand), v_driven, v_distal))
            self._fingers.append(fingers)

    def __call__(
        self, policy_obs: np.ndarray, student_actions: np.ndarray | None = None
    ) -> np.ndarray:
        """The actions for the env's state (a teacher's `student_actions` are not used)."""
        env, c = self._env, self._config
        plant, context, world = env.plant, env.plant_context, env.plant.world_frame()
        if c.pose_source == "true":
            X_HO, R_HG, p_HO_start = env.privileged_state()
        else:
            X_HO, R_HG, p_HO_start = env.estimated_state()
        X_WH = self._X_WH
        squeeze, grasp_squeeze = env.squeeze_state()
        qdot_d = -c.squeeze_gain * (squeeze - grasp_squeeze)
        for k, fingers in enumerate(self._fingers):
            rotvec = Rotation.from_matrix(R_HG[k] @ X_HO[k, :3, :3].T).as_rotvec()
            angle = np.linalg.norm(rotvec)
            if angle < c.hold_angle:
                continue  # at the goal: hold the targets (only the squeeze is regulated)
            omega = rotvec / max(angle, 1e-9) * min(c.max_angular_speed, c.angle_gain * angle)
            p_HO = X_HO[k, :3, 3]
            v_back = -c.position_gain * (p_HO - p_HO_start[k])
            R_HW = X_WH[k, :3, :3].T
            for i, (frame, v_driven, v_distal) in enumerate(fingers):
                p_WT = plant.CalcRelativeTransform(context, world, frame) @ p_DT
                p_HT = R_HW @ (p_WT - X_WH[k, :3, 3])
                v_HT = np.cross(omega, p_HT - p_HO) + v_back
                J_WT = plant.CalcJacobianTranslationalVelocity(
                    context, JacobianWrtVariable.kV, frame, p_DT, world, world
                )
                J_HT = R_HW @ J_WT
                J = J_HT[:, v_driven]
                J[:, 2] += J_HT[:, v_distal]
                qdot = J.T @ np.linalg.solve(J @ J.T + c.damping * np.eye(3), v_HT)
                qdot_d[k, 3 * i : 3 * i + 3] += qdot
        actions = qdot_d * env.config.policy_period / env.config.action_scale
        return np.clip(actions, -1.0, 1.0)
