"""The hand's joint sensing: q, q_d and joint torque sampled at 60 Hz, and the history z(t)."""

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem


@dataclass
class SensorConfig:
    """Joint sensing of the hand (REFERENCE section 3: 60 Hz, 0.1 s window)."""

    rate_hz: float = 60.0  # sampling rate of q, q_d and tau
    history_length: int = 6  # samples stacked into z(t): 0.1 s at 60 Hz
    q_noise_std: float = 0.0  # [rad] Gaussian noise on measured joint angles
    tau_noise_std: float = 0.0  # [Nm] Gaussian noise on measured joint torques
    seed: int = 0  # noise seed; the noise is a deterministic function of (seed, sample index)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"sensor rate_hz={self.rate_hz} must be positive")
        if self.history_length < 1:
            raise ValueError(f"sensor history_length={self.history_length} must be >= 1")
        for name in ("q_noise_std", "tau_noise_std"):
            if not (np.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ValueError(f"sensor {name}={getattr(self, name)} must be >= 0")


class JointSensor(LeafSystem):
    """Samples joint angles, targets and torques periodically, with Gaussian noise.

    The discrete state holds the last `history_length` samples of (q, q_d) and the latest
    torque. Noise comes from a generator seeded by (seed, sample index), so a simulation
    replays identically and no random state lives outside the Context.

    Input ports:
        q: true joint angles (n).
        q_desired: joint targets (n).
        tau: applied joint torques (n).
    Output ports:
        q_measured, q_desired_measured, tau_measured: the latest sample (n each).
        history: z(t), the last `history_length` samples of [q, q_d], oldest first
            (history_length x 2n, flattened row-major).
    """

    def __init__(self, num_joints: int, config: SensorConfig | None = None):
        super().__init__()
        config = config or SensorConfig()
        self._n = num_joints
        self._config = config
        self._period = 1.0 / config.rate_hz
        h, n = config.history_length, num_joints
        self.q_input = self.DeclareVectorInputPort("q", n)
        self.q_desired_input = self.DeclareVectorInputPort("q_desired", n)
        self.tau_input = self.DeclareVectorInputPort("tau", n)
        # State layout: [history (h x 2n), tau (n)].
        self._state = self.DeclareDiscreteState(h * 2 * n + n)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._sample)
        self.q_measured_output = self.DeclareVectorOutputPort(
            "q_measured",
            n,
            lambda c, o: o.SetFromVector(self._history(c)[-1, :n]),
            prerequisites_of_calc={self.discrete_state_ticket(self._state)},
        )
        self.q_desired_measured_output = self.DeclareVectorOutputPort(
            "q_desired_measured",
            n,
            lambda c, o: o.SetFromVector(self._history(c)[-1, n:]),
            prerequisites_of_calc={self.discrete_state_ticket(self._state)},
        )
        self.tau_measured_output = self.DeclareVectorOutputPort(
            "tau_measured",
            n,
            lambda c, o: o.SetFromVector(self._raw(c)[-n:]),
            prerequisites_of_calc={self.discrete_state_ticket(self._state)},
        )
        self.history_output = self.DeclareVectorOutputPort(
            "history",
            h * 2 * n,
            lambda c, o: o.SetFromVector(self._raw(c)[: h * 2 * n]),
            prerequisites_of_calc={self.discrete_state_ticket(self._state)},
        )

    @property
    def period(self) -> float:
        return self._period

    def _raw(self, context: Context) -> np.ndarray:
        return context.get_discrete_state(self._state).get_value()

    def _history(self, context: Context) -> np.ndarray:
        h, n = self._config.history_length, self._n
        return self._raw(context)[: h * 2 * n].reshape(h, 2 * n)

    def initialize(self, context: Context, q: np.ndarray, q_desired: np.ndarray, tau=None) -> None:
        """Fills the whole history with one sample, as if the hand had rested at q."""
        h = self._config.history_length
        tau = np.zeros(self._n) if tau is None else np.asarray(tau)
        sample = np.concatenate([q, q_desired])
        context.SetDiscreteState(self._state, np.concatenate([np.tile(sample, h), tau]))

    def _sample(self, context: Context, state: DiscreteValues) -> None:
        c, n = self._config, self._n
        index = int(round(context.get_time() / self._period))
        q = self.q_input.Eval(context)
        q_d = self.q_desired_input.Eval(context)
        tau = self.tau_input.Eval(context)
        if c.q_noise_std > 0 or c.tau_noise_std > 0:
            rng = np.random.default_rng([c.seed, index])
            q = q + c.q_noise_std * rng.standard_normal(n)
            tau = tau + c.tau_noise_std * rng.standard_normal(n)
        history = np.roll(self._history(context), -1, axis=0)
        history[-1] = np.concatenate([q, q_d])
        state.set_value(self._state, np.concatenate([history.ravel(), tau]))
