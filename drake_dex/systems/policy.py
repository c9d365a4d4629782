"""The deployed agent as Drake systems: the tactile pose estimator and the policy, both at
the policy rate (20 Hz), building their inputs with THE observation builder.

Wiring (see docs/architecture.md):
    HandStation.hand_history --> TactilePoseEstimator --X_HO_estimate, sigma--> PolicySystem
    PolicySystem.q_desired --> HandStation.hand_q_desired
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from drake_dex.learning.agent import InHandAgent, StopAtGoal
from drake_dex.observation import (
    HISTORY_LENGTH,
    NUM_JOINTS,
    ShapeEncoder,
    policy_observation,
    pose_features,
    pose_matrices,
)

POLICY_PERIOD = 0.05  # [s], 20 Hz
# The joint sensor samples at multiples of 1/60 s; the estimator updates just after (so it
# sees the newest sample) and the policy just after the estimator, as in the training env.
ESTIMATOR_OFFSET = 1e-4
POLICY_OFFSET = 2e-4


class TactilePoseEstimator(LeafSystem):
    """Recurrent tactile estimate of the object pose in the hand frame (ECRL estimator).

    Input ports:
        hand_history: z(t), 6 x 24 samples of [q, q_d] (the station's `hand_history`).
    Output ports:
        X_HO_estimate: RigidTransform, the current estimate.
        sigma: (2,) position [m] and rotation [rad] uncertainty.
    State: latent, pose (9) and sigma, updated every `period`. `initialize(context, X_HO)`
    sets the known initial pose from vision.
    """

    def __init__(self, agent: InHandAgent, encoder: ShapeEncoder, period: float = POLICY_PERIOD):
        super().__init__()
        self._estimator = agent.estimator
        self._encoder = encoder
        self._latent_dim = agent.config.env.estimator.latent_dim
        self.hand_history_input = self.DeclareVectorInputPort(
            "hand_history", HISTORY_LENGTH * 2 * NUM_JOINTS
        )
        self._state = self.DeclareDiscreteState(self._latent_dim + 9 + 2)
        self.DeclarePeriodicDiscreteUpdateEvent(period, period + ESTIMATOR_OFFSET, self._update)
        ticket = {self.discrete_state_ticket(self._state)}
        self.X_HO_estimate_output = self.DeclareAbstractOutputPort(
            "X_HO_estimate",
            lambda: AbstractValue.Make(RigidTransform()),
            lambda c, o: o.set_value(RigidTransform(pose_matrices(self._split(c)[1][None])[0])),
            prerequisites_of_calc=ticket,
        )
        self.sigma_output = self.DeclareVectorOutputPort(
            "sigma",
            2,
            lambda c, o: o.SetFromVector(self._split(c)[2]),
            prerequisites_of_calc=ticket,
        )

    def _split(self, context: Context) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x = context.get_discrete_state(self._state).get_value()
        return x[: self._latent_dim], x[self._latent_dim : self._latent_dim + 9], x[-2:]

    def initialize(self, context: Context, X_HO: RigidTransform) -> None:
        """Starts the recurrence from a known pose (zero latent and uncertainty)."""
        pose = pose_features(X_HO.GetAsMatrix4()[None])[0]
        context.SetDiscreteState(
            self._state, np.concatenate([np.zeros(self._latent_dim), pose, np.zeros(2)])
        )

    def _update(self, context: Context, state: DiscreteValues) -> None:
        latent, pose, _ = self._split(context)
        z = self.hand_history_input.Eval(context)[None].astype(np.float32)
        shape = self._encoder.encode(pose_matrices(pose[None])).astype(np.float32)
        new_latent, new_pose, sigma = self._estimator.step_numpy(latent[None], z, shape, pose[None])
        state.set_value(
            self._state, np.concatenate([new_latent[0], new_pose[0], sigma[0]]).astype(float)
        )


class PolicySystem(LeafSystem):
    """The trained policy at 20 Hz: joint-target deltas applied to its held targets.

    Input ports:
        hand_history: z(t) (6 x 24).
        X_HO_estimate: RigidTransform from the TactilePoseEstimator.
        sigma: (2,) estimator uncertainty.
        R_HG: RotationMatrix, the goal in the hand frame.
    Output ports:
        q_desired: (12,) held joint targets (for `hand_q_desired`).
        goal_distance_estimate: (1,) estimated angle to the goal [rad].

    With `stop_angle` [rad] > 0 the policy stops (holds its targets) while the estimate is
    within that angle of the goal, as `drake-dex inhand eval --stop-angle` runs it.
    """

    def __init__(
        self,
        agent: InHandAgent,
        encoder: ShapeEncoder,
        period: float = POLICY_PERIOD,
        q_lower: np.ndarray | None = None,
        q_upper: np.ndarray | None = None,
        stop_angle: float = 0.0,
    ):
        super().__init__()
        self._agent = agent
        self._act = StopAtGoal(agent.act, stop_angle) if stop_angle else agent.act
        self._encoder = encoder
        self._action_scale = agent.config.env.action_scale
        self._q_lower = np.full(NUM_JOINTS, -np.inf) if q_lower is None else q_lower
        self._q_upper = np.full(NUM_JOINTS, np.inf) if q_upper is None else q_upper
        self.hand_history_input = self.DeclareVectorInputPort(
            "hand_history", HISTORY_LENGTH * 2 * NUM_JOINTS
        )
        self.X_HO_estimate_input = self.DeclareAbstractInputPort(
            "X_HO_estimate", AbstractValue.Make(RigidTransform())
        )
        self.sigma_input = self.DeclareVectorInputPort("sigma", 2)
        self.R_HG_input = self.DeclareAbstractInputPort(
            "R_HG", AbstractValue.Make(RotationMatrix())
        )
        self._q_desired = self.DeclareDiscreteState(NUM_JOINTS)
        self.DeclarePeriodicDiscreteUpdateEvent(period, period + POLICY_OFFSET, self._update)
        self.q_desired_output = self.DeclareStateOutputPort("q_desired", self._q_desired)
        self.goal_distance_output = self.DeclareVectorOutputPort(
            "goal_distance_estimate", 1, self._calc_goal_distance
        )

    def initialize(self, context: Context, q_desired: np.ndarray) -> None:
        """Holds the grasp's targets until the first policy step."""
        context.SetDiscreteState(self._q_desired, np.asarray(q_desired, float))

    def observation(self, context: Context) -> np.ndarray:
        """The (1, 353) policy input from the current port values."""
        X_HO = self.X_HO_estimate_input.Eval(context).GetAsMatrix4()[None]
        z = self.hand_history_input.Eval(context).reshape(1, HISTORY_LENGTH, 2 * NUM_JOINTS)
        R_HG = self.R_HG_input.Eval(context).matrix()[None]
        return policy_observation(
            z, X_HO, R_HG, self.sigma_input.Eval(context)[None], self._encoder.encode(X_HO)
        )

    def _update(self, context: Context, state: DiscreteValues) -> None:
        action = np.clip(self._act(self.observation(context))[0], -1.0, 1.0)
        q_d = context.get_discrete_state(self._q_desired).get_value() + self._action_scale * action
        state.set_value(self._q_desired, np.clip(q_d, self._q_lower, self._q_upper))

    def _calc_goal_distance(self, context: Context, output: BasicVector) -> None:
        R_HO = self.X_HO_estimate_input.Eval(context).rotation()
        R_OG = R_HO.inverse() @ self.R_HG_input.Eval(context)
        output.SetFromVector([R_OG.ToAngleAxis().angle()])
