"""A scripted, privileged policy that plans with the simulator itself: predictive sampling
(Howell et al., "Predictive Sampling: Real-time Behaviour Synthesis with MuJoCo", 2022) on
a second `InHandEnv`'s physics whose copies are the samples (`ModelCopies`: in plants of a
few copies each, which step faster than one plant of all).

Each policy step, for each copy of the env it acts in, it copies that copy's physical state
(`InHandEnv.copy_state`: joints, object pose and velocity, targets, object mass, impedance
gains, friction and contact stiffness) into every copy of its model, rolls out `samples`
action sequences of `horizon` policy steps there (the nominal sequence, holding still, and
the nominal plus Gaussian noise), and acts with the first action of the cheapest; the rest
of it, shifted by a step, is the next nominal. With `follow_student`, as a teacher, the
nominal is instead the student's action in this state (`Teacher`'s `student_actions`), held
over the horizon: the planner's action is then the correction to what the student would do
that its samples find, or the student's action, when no sample is cheaper. With `elites` > 1
the cheapest `elites` sequences are averaged instead (as the cross-entropy method does): the
action varies less from one draw of the noise to the next, which makes it a less noisy label
for a student.

Cost of a rollout: the mean distance to the goal over its steps (or, with `terminal_cost`,
the distance at its end), plus `position_cost` times the object's largest offset from where
it started the episode, plus `offset_limit_cost` times that offset's excess over
`offset_limit` (a steep wall a margin inside the drop distance, for a planner that knows the
object's position only to a centimetre or two), plus `drop_cost` if that offset passes the
env's drop distance. With `offset_at_end` the position cost and the wall read the offset at
the rollout's end instead of its largest: a rollout that brings a slid object back toward
its start then costs less than one that holds it where it is (with the largest, both cost
the offset it already has); the drop still reads the largest.

It reads the true state (privileged). Its model's friction and contact stiffness, which the
env draws each episode, are the middle of the env's ranges, or, with `exact_contact`, the
episode's own: then the model's physics is the env's; with `exact_friction`, the episode's
friction and the middle stiffness (which separates the two). With `friction_estimate` the
friction is fitted online instead (the stiffness stays the middle: it hardly changes where a
step leaves the object, so the motion does not tell it): every step the planner replays its
last action from the last state in each model copy, with `samples` friction values spread
over the env's range, and plans with the value whose replays came nearest the object's
observed poses so far (an error sum that forgets at `friction_memory` a step). It still
reads the true state, but no longer the episode's friction.

With `tactile_estimate` it reads only what a tactile policy knows: its rollouts start from
the joints' state and targets with the object at rest at the tactile estimate of its pose
(`InHandEnv.estimated_state`: the learned estimator's, or with the env's `model_tracking`
the model tracker's), with the middle of the env's ranges of mass, gains, friction
and stiffness, and the object's offset is measured from the vision estimate of its start.
The simulator is still its model. With `tracked_particles` P and the env's model tracking,
each sequence is instead rolled out from P of the tracker's particles, with their velocities
(states the model's contact made, not an average of such), and costs its mean over them, or
with `particle_cost: worst` its largest: the heaviest particle alone with P = 1; with more,
a plan that does well wherever the tracker thinks the object may be; with the tracker's
`friction_particles`, each particle's rollouts take its own friction (the filter's, over
pose and friction together) instead of the middle one. `middle_physics` is the
same on the true pose: the object at rest where it is, with the middle mass and gains (what
separates the estimate's error from the rest of what a tactile policy does not know).

With `friction_starts` F (on the true state, `middle_physics` or `tactile_estimate`), each
sequence is rolled out F times, with F frictions spread evenly over the env's range (its
ends included) instead of the middle one, and costs its mean over them or, with
`particle_cost: worst`, its largest: a plan that must work whatever the friction, not an
estimate of it. `stiffness_starts` S does the same over the env's range of contact
stiffness (S values spread log-evenly, its ends included; with `friction_starts` too, every
pair of the two), also with `exact_friction` or `friction_estimate`: the stiffness, which
a step's joint angles hardly show, planned for rather than known.

With `gaits` G, G of the noisy sequences lift one finger and place it again: the finger
(drawn at random) opens its two flexion joints' targets at the full rate (action -1) for the
first half of the horizon and closes them at the full rate for the second, its abduction and
the other fingers following the nominal plus noise, so the other three fingers may turn the
object while it is off and it comes back down elsewhere on the surface (a gait step that fits
in the horizon: at 0.05 rad a step, a settled cuboid grasp's median flexion squeeze, 0.13
rad, is gone in under three steps; `docs/results/in_grasp_reach/grasp_squeeze.py`). On the
cuboid's uniform goals, with the middle of the physics as the model, such random lifts
dropped the object more often and reached no significantly more goals; with the trial's own
contact (`exact_contact`) they reached 0.445 of 128 (`docs/results/in_grasp_reach/README.md`,
session 30). The contact is what they need: with the trial's state, mass and gains but the
middle friction and stiffness they drop as often as with the middle physics (session 31).
`step_counts` reports the steps whose cheapest sequence was a gait.

With `model_time_step` the model steps its SAP solver at that period instead of the env's
(a divisor of the policy step): 25 ms against the training env's 1/60 s solves 2 steps a
policy step instead of 3, and the tactile planner's call ran 1.48x faster; on 64 rollouts of
0.4 s from four settled states the object's rotation differed from the 1/60 s model's by a
median 0.003 rad (90th percentile 0.012), a tenth of what the friction range's ends differ
by (0.011, 0.107), with the sequences' costs ranked alike (Spearman 0.93-0.99;
`docs/results/in_grasp_reach/model_time_step/`). On 64 uniform trials the tactile planner at
25 ms reached 14 goals against 19 at 1/60 s (paired p = 0.18, none of the three beyond
2.4 rad): an option for exploring, not shown to plan as well.

What it answers: whether the hand, with the dynamics of the simulation and no kinematic
plan, can turn the object where the reach follower cannot.
"""

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from drake_dex.geometry import rotation_distance
from drake_dex.learning.inhand_env import NUM_JOINTS, PLANNER_DRAWS, CopyState, InHandEnv
from drake_dex.learning.log_range import log_spaced
from drake_dex.learning.model_copies import ModelCopies
from drake_dex.learning.model_tracking import model_env_config
from drake_dex.modelgen.hand import FINGER_NAMES

PARTICLE_COSTS = ("mean", "worst")
"""A sequence's cost over the start states it is rolled out from (`tracked_particles`,
`friction_starts`): their mean, or the largest."""


@dataclass
class PredictiveSamplingConfig:
    """The sampling planner's settings."""

    samples: int = 16  # action sequences rolled out a step (the model env's copies)
    horizon: int = 4  # policy steps a rollout
    noise: float = 0.3  # standard deviation of the samples about the nominal [action units]
    position_cost: float = 20.0  # [1/m] on the object's largest offset from its start
    drop_cost: float = 10.0  # on a rollout that drops the object
    offset_limit: float = 0.0  # [m] the offset beyond which offset_limit_cost adds (0: none)
    offset_limit_cost: float = 200.0  # [1/m] on the largest offset's excess over offset_limit
    offset_at_end: bool = False  # position cost and wall read the end's offset, not the largest
    terminal_cost: bool = False  # the distance to the goal at the rollout's end, not its mean
    exact_contact: bool = False  # the model takes the episode's friction and contact stiffness
    exact_friction: bool = False  # the model takes the episode's friction (stiffness: the middle)
    friction_estimate: bool = False  # the model's friction fitted online to the motion it sees
    friction_memory: float = 0.9  # a step's factor on the friction fit's past errors
    tactile_estimate: bool = False  # plans from the tactile estimate, not the true state
    middle_physics: bool = False  # the object at rest, middle mass and gains (true pose)
    tracked_particles: int = 0  # tactile: rollouts from this many tracker particles (0: estimate)
    particle_cost: str = "mean"  # one of PARTICLE_COSTS: a sequence's cost over the particles
    friction_starts: int = 0  # rollouts with this many frictions over the env's range (0: one)
    stiffness_starts: int = 0  # rollouts with this many stiffnesses over the env's range (0: one)
    elites: int = 1  # the cheapest sequences averaged into the action and the next nominal
    warm_start: bool = True  # the next step's nominal is this plan shifted (else: holding still)
    knots: int = 0  # the noise's knots over the horizon, linearly interpolated (0: every step)
    follow_student: bool = False  # the nominal is the student's action, held (not the plan)
    gaits: int = 0  # noisy sequences that lift one finger and place it again
    model_time_step: float = 0.0  # [s] the model's SAP step (0: the env's); divides a policy step
    seed: int = 0

    @property
    def start_states(self) -> int:
        """The start states each sequence is rolled out from: a tracker particle (or the one
        known state) for each of the `friction_starts` frictions and `stiffness_starts`
        stiffnesses (or the model's one of each)."""
        starts = (self.tracked_particles, self.friction_starts, self.stiffness_starts)
        return int(np.prod([max(n, 1) for n in starts]))

    def __post_init__(self) -> None:
        if not self.samples >= 3:
            raise ValueError(
                f"PredictiveSamplingConfig.samples={self.samples} must be >= 3 "
                "(the nominal, holding still and at least one noisy sample)"
            )
        if not self.horizon >= 1:
            raise ValueError(f"PredictiveSamplingConfig.horizon={self.horizon} must be >= 1")
        for name in ("offset_limit", "offset_limit_cost"):
            if not getattr(self, name) >= 0:
                raise ValueError(
                    f"PredictiveSamplingConfig.{name}={getattr(self, name)} must be >= 0"
                )
        if not 1 <= self.elites <= self.samples:
            raise ValueError(
                f"PredictiveSamplingConfig.elites={self.elites} must be in "
                f"1..samples={self.samples}"
            )
        noisy = self.samples - (2 if self.warm_start else 1)  # less the nominal, holding still
        if not 0 <= self.gaits <= noisy:
            raise ValueError(
                f"PredictiveSamplingConfig.gaits={self.gaits} must be in 0..{noisy} (the noisy "
                f"sequences of samples={self.samples})"
            )
        if self.gaits and self.horizon < 2:
            raise ValueError(
                f"PredictiveSamplingConfig.gaits={self.gaits} needs horizon >= 2 (a lift and a "
                f"placing); got {self.horizon}"
            )
        if not 0 <= self.knots <= self.horizon:
            raise ValueError(
                f"PredictiveSamplingConfig.knots={self.knots} must be in 0..horizon={self.horizon}"
            )
        if self.follow_student and not self.warm_start:
            raise ValueError(
                "PredictiveSamplingConfig.follow_student=True needs warm_start=True "
                "(without warm start the nominal is holding still)"
            )
        contact = [
            name
            for name in ("friction_estimate", "exact_contact", "exact_friction")
            if getattr(self, name)
        ]
        if len(contact) > 1:
            raise ValueError(
                f"PredictiveSamplingConfig.{contact[0]}=True and {contact[1]}=True: the "
                "model's contact is the episode's, its friction alone or estimated, one of them"
            )
        for name in ("tactile_estimate", "middle_physics"):
            if getattr(self, name) and contact:
                raise ValueError(
                    f"PredictiveSamplingConfig.{name}=True plans with the middle of the "
                    f"physics; {contact[0]} reads the episode's"
                )
        if self.tactile_estimate and self.middle_physics:
            raise ValueError(
                "PredictiveSamplingConfig.tactile_estimate=True and middle_physics=True: the "
                "object's pose is either the estimate or the true one"
            )
        if not self.tracked_particles >= 0:
            raise ValueError(
                f"PredictiveSamplingConfig.tracked_particles={self.tracked_particles} must be >= 0"
            )
        if self.tracked_particles and not self.tactile_estimate:
            raise ValueError(
                f"PredictiveSamplingConfig.tracked_particles={self.tracked_particles} needs "
                "tactile_estimate=True (the particles are the tactile tracker's)"
            )
        if self.particle_cost not in PARTICLE_COSTS:
            raise ValueError(
                f"PredictiveSamplingConfig.particle_cost={self.particle_cost!r} must be one of "
                f"{PARTICLE_COSTS}"
            )
        if self.friction_starts < 0 or self.friction_starts == 1:
            raise ValueError(
                f"PredictiveSamplingConfig.friction_starts={self.friction_starts} must be 0 or "
                ">= 2 (frictions spread over the env's range, its ends included)"
            )
        if self.friction_starts and contact:
            raise ValueError(
                f"PredictiveSamplingConfig.friction_starts={self.friction_starts} rolls out with "
                f"frictions over the env's range; {contact[0]}=True fixes the friction"
            )
        if self.stiffness_starts < 0 or self.stiffness_starts == 1:
            raise ValueError(
                f"PredictiveSamplingConfig.stiffness_starts={self.stiffness_starts} must be 0 or "
                ">= 2 (stiffnesses spread over the env's range, its ends included)"
            )
        if self.stiffness_starts and self.exact_contact:
            raise ValueError(
                f"PredictiveSamplingConfig.stiffness_starts={self.stiffness_starts} rolls out "
                "with stiffnesses over the env's range; exact_contact=True fixes the stiffness"
            )
        if self.particle_cost != "mean" and self.start_states < 2:
            raise ValueError(
                f"PredictiveSamplingConfig.particle_cost={self.particle_cost!r} needs "
                "tracked_particles >= 2, friction_starts >= 2 or stiffness_starts >= 2; got "
                f"{self.tracked_particles}, {self.friction_starts} and {self.stiffness_starts}"
            )
        if not 0.0 <= self.friction_memory < 1.0:
            raise ValueError(
                f"PredictiveSamplingConfig.friction_memory={self.friction_memory} must be in [0, 1)"
            )
        for name in ("noise", "position_cost", "drop_cost", "model_time_step"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"PredictiveSamplingConfig.{name}={value} must be >= 0")


POSE_ERROR_LENGTH = 0.02  # [m] a replay's position error over this counts as 1 rad

PREDICTIVE_SAMPLING = "predictive-sampling"  # its name as a trial policy
DEFAULT_PREDICTIVE_SAMPLING = PredictiveSamplingConfig()


class PredictiveSampling:
    """`policy(policy_obs) -> actions` for `env`; it reads the env's true state (with
    `tactile_estimate`, its estimated state), not the obs. With `copies`, it plans for those
    copies of the env only and gives the others NaN actions: a teacher that labels some of
    the states a student visits, at a fraction of the cost."""

    def __init__(
        self,
        env: InHandEnv,
        config: PredictiveSamplingConfig = DEFAULT_PREDICTIVE_SAMPLING,
        copies: Sequence[int] | None = None,
    ):
        self._copies = list(range(env.num_envs)) if copies is None else list(copies)
        if not all(0 <= k < env.num_envs for k in self._copies):
            raise ValueError(f"copies={copies} must be among the env's {env.num_envs} copies")
        specs = env.object_specs
        if any(spec.name != specs[0].name for spec in specs):
            raise ValueError("predictive sampling needs an env with one object, not the pool")
        if config.tracked_particles:
            if not env.config.model_tracking:
                raise ValueError(
                    f"PredictiveSamplingConfig.tracked_particles={config.tracked_particles} "
                    "needs an env with InHandEnvConfig.model_tracking"
                )
            if config.tracked_particles > env.config.tracking.particles:
                raise ValueError(
                    f"PredictiveSamplingConfig.tracked_particles={config.tracked_particles} is "
                    f"more than the tracker's {env.config.tracking.particles} particles"
                )
            if env.config.tracking.friction_particles and config.friction_starts:
                raise ValueError(
                    f"PredictiveSamplingConfig.friction_starts={config.friction_starts} with "
                    "the tracker's friction_particles: each particle's rollouts take its own "
                    "friction; set one of the two"
                )
        self._tracked_frictions = bool(
            config.tracked_particles and env.config.tracking.friction_particles
        )
        self._env, self._config = env, config
        r = env.config.randomization
        self._at_rest = config.tactile_estimate or config.middle_physics
        # The middle of the env's ranges of friction and stiffness (at rest: and of mass and gains);
        # a copy for each sequence and start state.
        model_config = model_env_config(
            env.config, config.samples * config.start_states, mass_and_gains=self._at_rest
        )
        if config.model_time_step:
            steps = env.config.policy_period / config.model_time_step
            if not np.isclose(steps, round(steps)):
                raise ValueError(
                    f"PredictiveSamplingConfig.model_time_step={config.model_time_step} must "
                    f"divide the env's policy_period={env.config.policy_period} (the rollouts "
                    "step by policy steps)"
                )
            model_config = replace(model_config, time_step=config.model_time_step)
        self._model = ModelCopies(model_config)
        self._model.reset(seed=config.seed)
        middle = self._model.copy_state(0)
        self._middle_physics = {  # what the model plans with, as the model drew it
            "friction": middle.friction,
            "contact_stiffness": middle.contact_stiffness,
        }
        if self._at_rest:
            self._middle_physics |= {"mass": middle.mass, "gains": middle.gains}
        self.frictions = np.linspace(*r.friction, config.samples)  # what friction_estimate weighs
        start_frictions = np.linspace(*r.friction, config.friction_starts)  # (F,)
        start_stiffnesses = env.config.contact_stiffness * log_spaced(  # (S,) [N/m]
            r.contact_stiffness_scale, config.stiffness_starts
        )
        # Every (friction, stiffness) pair each start state is rolled out with (F * S, or
        # F or S where one is not given); [{}] where neither: the model's own physics.
        self._start_physics = [
            friction | stiffness
            for friction, stiffness in itertools.product(
                [{"friction": float(mu)} for mu in start_frictions] or [{}],
                [{"contact_stiffness": float(k)} for k in start_stiffnesses] or [{}],
            )
        ]
        self._friction_error = np.zeros((env.num_envs, config.samples))
        self._friction_fitted = np.zeros(env.num_envs, bool)  # a step of this trial seen
        self._last_step: list = [None] * env.num_envs  # (state, action) of each copy
        # Each copy's episode and goal (env.episode_key), and its samples' generator, that
        # key's own: a scripted trial's plans draw the same whichever copy runs it.
        self._episode_keys: list[tuple[int, ...] | None] = [None] * env.num_envs
        self._rngs: list[np.random.Generator | None] = [None] * env.num_envs
        self._noise_weights = _knot_weights(config.horizon, config.knots)  # (horizon, knots)
        self._gait_profile = _gait_profile(config.horizon)  # (horizon,) a lifted finger's flexion
        self._nominal = np.zeros((env.num_envs, config.horizon, NUM_JOINTS))
        self.rollouts = 0  # rollouts simulated (a sequence from one start state each)
        self._chose_gait = np.zeros(env.num_envs)  # the last step's cheapest sequence a gait

    @property
    def config(self) -> PredictiveSamplingConfig:
        """The planner's settings."""
        return self._config

    def step_counts(self) -> dict[str, np.ndarray]:
        """What the last call chose, per copy of the env: "gait_steps" 1 where its cheapest
        sequence lifted a finger (one of the `gaits`), else 0 (as for copies not planned
        for). `run_scripted` sums it over each trial."""
        return {"gait_steps": self._chose_gait.copy()}

    def model_states(self, k: int) -> list[CopyState]:
        """The states the model's rollouts for copy k start from: the copy's, with the
        friction and contact stiffness the model plans with (the middle of the env's ranges,
        the episode's own with `exact_contact`, its friction with `exact_friction`; with
        `friction_estimate`, the friction fitted so far); with `tactile_estimate`, the object
        at rest at its tactile estimate and the middle mass and gains too, or with
        `tracked_particles`, one a tracker particle; with `middle_physics`, the object at rest
        at its true pose; with `friction_starts` and `stiffness_starts`, each of those with
        each friction and stiffness."""
        X_HO, _, _ = self._known_state()
        return self._start_states(k, self._observed_state(k, X_HO[k]))

    def _known_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """X_HO (N, 4, 4), R_HG (N, 3, 3) and p_HO(0) (N, 3) as the planner knows them: the
        env's privileged state, or with `tactile_estimate` its estimated state."""
        env = self._env
        return env.estimated_state() if self._config.tactile_estimate else env.privileged_state()

    def _observed_state(self, k: int, X_HO: np.ndarray) -> CopyState:
        """Copy k's state with the object at `X_HO` (the true pose or its tactile estimate),
        at rest with `tactile_estimate` or `middle_physics`."""
        state = replace(self._env.copy_state(k), X_HO=X_HO)
        return replace(state, V_HO=np.zeros(6)) if self._at_rest else state

    def _start_states(self, k: int, state: CopyState) -> list[CopyState]:
        """`state` with the model's physics; with `tracked_particles`, one such state a
        particle: the object at the particle's pose and velocity, the heaviest first, the rest
        evenly spaced through the resampled set (a stratified draw by weight), and with the
        tracker's `friction_particles` the particle's own friction; with `friction_starts` F,
        each of those F times, with F frictions spread evenly over the env's range, its ends
        included; with `stiffness_starts`, so for the stiffness."""
        states = [self._with_model_physics(k, state)]
        if self._config.tracked_particles:
            X_HO, V_HO = self._env.tracked_particles(k)
            chosen = np.round(np.linspace(0, len(X_HO) - 1, self._config.tracked_particles))
            chosen = chosen.astype(int)
            states = [replace(states[0], X_HO=X_HO[i], V_HO=V_HO[i]) for i in chosen]
            if self._tracked_frictions:
                frictions = self._env.tracked_frictions(k)[chosen]
                states = [
                    replace(s, friction=float(mu)) for s, mu in zip(states, frictions, strict=True)
                ]
        return [replace(s, **physics) for s in states for physics in self._start_physics]

    def _with_model_physics(self, k: int, state: CopyState) -> CopyState:
        if self._config.exact_contact:
            return state
        if self._config.exact_friction:
            return replace(state, contact_stiffness=self._middle_physics["contact_stiffness"])
        state = replace(state, **self._middle_physics)
        if self._friction_fitted[k]:
            state = replace(
                state, friction=float(self.frictions[np.argmin(self._friction_error[k])])
            )
        return state

    def __call__(
        self, policy_obs: np.ndarray, student_actions: np.ndarray | None = None
    ) -> np.ndarray:
        """The actions for the env's state; with `follow_student`, corrections to
        `student_actions` (N, 12), which it then needs."""
        env = self._env
        X_HO, R_HG, p_HO_start = self._known_state()
        actions = np.full((env.num_envs, NUM_JOINTS), np.nan)
        follow = self._config.follow_student
        if follow:
            shape = (env.num_envs, NUM_JOINTS)
            if student_actions is None or np.shape(student_actions) != shape:
                raise ValueError(
                    f"PredictiveSamplingConfig.follow_student=True needs the student's actions "
                    f"{shape}; got {None if student_actions is None else np.shape(student_actions)}"
                )
            self._nominal[:] = np.asarray(student_actions, float)[:, None]  # held
        self._chose_gait[:] = 0.0
        first_gait = self._config.samples - self._config.gaits  # the gaits are the last
        for k in self._copies:
            key = env.episode_key(k)  # a new episode or goal: plan afresh
            new_trial = key != self._episode_keys[k]
            if new_trial:
                self._episode_keys[k] = key
                self._rngs[k] = np.random.default_rng([*key, PLANNER_DRAWS, self._config.seed])
                if not follow:
                    self._nominal[k] = 0.0
            state = self._observed_state(k, X_HO[k])
            if self._config.friction_estimate:
                self._fit_friction(k, state, new_trial)
            sequences = self._candidates(self._nominal[k], self._rngs[k])
            costs = self._rollout_costs(
                self._start_states(k, state), sequences, R_HG[k], p_HO_start[k]
            )
            order = np.argsort(costs, kind="stable")
            best = sequences[order[: self._config.elites]].mean(axis=0)
            actions[k] = best[0]
            self._chose_gait[k] = float(order[0] >= first_gait)
            if self._config.friction_estimate:
                self._last_step[k] = (state, actions[k].copy())
            if self._config.warm_start and not follow:
                self._nominal[k] = np.concatenate([best[1:], np.zeros((1, NUM_JOINTS))])
        return actions

    def _candidates(self, nominal: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """(samples, horizon, 12): the nominal, holding still, then noisy nominals, the last
        `gaits` of them with one finger lifted and placed again; without warm start the
        nominal is holding still, which is not sampled twice."""
        c = self._config
        still = np.zeros_like(nominal)[None]
        fixed = np.concatenate([nominal[None], still]) if c.warm_start else still
        knot_noise = rng.standard_normal(
            (c.samples - len(fixed), self._noise_weights.shape[1], NUM_JOINTS)
        )
        noise = c.noise * np.einsum("hk,skj->shj", self._noise_weights, knot_noise)
        noisy = np.clip(nominal + noise, -1.0, 1.0)
        if c.gaits:
            lifted = rng.integers(0, len(FINGER_NAMES), c.gaits)
            for sequence, finger in zip(noisy[len(noisy) - c.gaits :], lifted, strict=True):
                flexion = slice(3 * finger + 1, 3 * finger + 3)  # knuckle and middle
                sequence[:, flexion] = self._gait_profile[:, None]
        return np.concatenate([fixed, noisy])

    def _rollout_costs(
        self,
        starts: list[CopyState],
        sequences: np.ndarray,
        R_HG: np.ndarray,
        p_HO_start: np.ndarray,
    ) -> np.ndarray:
        """Each sequence's cost, rolled out in the model from each of `starts` (contact
        included): its mean over them, or with `particle_cost: worst` the largest."""
        model, c = self._model, self._config
        copies = c.samples * len(starts)  # sequence j from start i: copy j * len(starts) + i
        for j in range(copies):
            model.set_copy_state(j, starts[j % len(starts)])
        q_desired = np.tile(starts[0].q_desired, (copies, 1))
        actions = np.repeat(sequences, len(starts), axis=0)
        distance = np.zeros(copies)
        offset = np.zeros(copies)  # the largest over the rollout's steps
        end_offset = offset
        scale, period = model.config.action_scale, model.config.policy_period
        for h in range(c.horizon):
            q_desired = q_desired + scale * actions[:, h]
            X_HO = model.simulate(q_desired, period)
            q_desired = model.joint_targets()  # as clipped to the joint limits
            step_distance = rotation_distance(X_HO[:, :3, :3], R_HG)
            distance = step_distance if c.terminal_cost else distance + step_distance / c.horizon
            end_offset = np.linalg.norm(X_HO[:, :3, 3] - p_HO_start, axis=1)
            offset = np.maximum(offset, end_offset)
        self.rollouts += copies
        dropped = offset > model.config.drop_distance
        costed = end_offset if c.offset_at_end else offset
        costs = distance + c.position_cost * costed + c.drop_cost * dropped
        if c.offset_limit:
            costs += c.offset_limit_cost * np.maximum(costed - c.offset_limit, 0.0)
        costs = costs.reshape(c.samples, len(starts))
        return costs.max(axis=1) if c.particle_cost == "worst" else costs.mean(axis=1)

    def _fit_friction(self, k: int, state: CopyState, new_trial: bool) -> None:
        """Replays copy k's last action from its last state with each of `frictions`, one a
        model copy, and adds each replay's distance from `state`'s object pose to that
        friction's error (the past errors forgotten at `friction_memory`); a new trial (a new
        goal) starts the fit afresh."""
        if new_trial or self._last_step[k] is None:
            self._last_step[k], self._friction_fitted[k] = None, False
            self._friction_error[k] = 0.0
            return
        previous, action = self._last_step[k]
        model, n = self._model, len(self.frictions)
        previous = replace(previous, **self._middle_physics)
        for j, friction in enumerate(self.frictions):
            model.set_copy_state(j, replace(previous, friction=float(friction)))
        q_desired = previous.q_desired + model.config.action_scale * action
        X_HO = model.simulate(np.tile(q_desired, (n, 1)), model.config.policy_period, copies=n)
        error = rotation_distance(X_HO[:, :3, :3], np.broadcast_to(state.X_HO[:3, :3], (n, 3, 3)))
        error += np.linalg.norm(X_HO[:, :3, 3] - state.X_HO[:3, 3], axis=1) / POSE_ERROR_LENGTH
        self._friction_error[k] = self._config.friction_memory * self._friction_error[k] + error
        self._friction_fitted[k] = True


def _gait_profile(horizon: int) -> np.ndarray:
    """(horizon,) a lifted finger's flexion actions: -1 (opening) over the first half of the
    horizon, +1 (closing) over the second, and 0 on an odd horizon's middle step, so the
    targets end where they started."""
    half = horizon // 2
    return np.concatenate([-np.ones(half), np.zeros(horizon - 2 * half), np.ones(half)])


def _knot_weights(horizon: int, knots: int) -> np.ndarray:
    """(horizon, knots) weights that interpolate knot values linearly to the horizon's steps,
    the knots spread evenly from its first step to its last; one knot holds its value over
    every step, and with none every step is its own knot."""
    if knots == 0:
        return np.eye(horizon)
    steps, at = np.arange(horizon), np.linspace(0, horizon - 1, knots)
    return np.stack([np.interp(steps, at, np.eye(knots)[k]) for k in range(knots)], axis=1)
