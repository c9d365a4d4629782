"""A tactile pose tracker that uses the simulator as its model: a particle filter over the
object's pose and velocity in the hand.

Each policy step, for one copy of an env, every particle (a model copy) starts from the
joints' state and targets the copy had at the step's start, with the object at the
particle's pose and velocity, and is simulated through the step with the step's targets, at
the middle of the env's ranges of mass, gains, friction and contact stiffness. A particle's
weight is the likelihood of the joint angles the env measured at 60 Hz during the step given
the particle's simulated ones (Gaussian, `joint_sigma`): the fingers stop where the object
is; a particle whose simulation blew up (placed deep in a finger), that moved further than
the env's drop distance in the step, or that left the hand (further than the drop distance
from where the trial started: while the trial goes on, the hand holds the object, as its
fingers feel) weighs nothing, so the particles cannot fall out of the hand together; if
none is left, they start again about the last estimate. The estimate is the weighted mean
of the particles after the step (or, with `estimate: heaviest`, the heaviest); they are then
resampled by weight (systematic resampling) and jittered by `rotation_noise` and
`position_noise`, except the heaviest, which is kept as it is.

With `friction_particles` each particle also carries a friction coefficient, spread evenly
over the env's range at a trial's start (in random order) and simulated with it; resampling
carries it with the pose, jittered by `friction_noise` within the range, so the filter is
over pose and friction together, and the particles left are those whose friction made the
fingers stop where they were measured. Their mean is the tracker's friction estimate
(`friction_estimates`); a planner that rolls out from the particles can take each one's own.

A trial's particles start about the vision estimate of its start, spread as the vision
error is (`RandomizationConfig.initial_pose_noise`), or by `start_spread`: with no vision
error they would otherwise all start at one pose, diversified by the jitter alone.

It reads what a tactile policy knows: the joints' state, the targets, the measured joint
angles and the vision estimate of the start. The simulator is its model. With
`trial_physics` (privileged, a diagnostic) the model takes the named parameters of the
episode (of `PHYSICS`: mass, gains, friction, contact stiffness) instead of the middle of
their ranges, which tells what of the tracker's error each parameter's mismatch makes.
"""

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial.transform import Rotation

from drake_dex.learning.log_range import log_middle
from drake_dex.observation import NUM_JOINTS

if TYPE_CHECKING:  # inhand_env builds the tracker
    from drake_dex.learning.inhand_env import CopyState, InHandEnv, InHandEnvConfig
    from drake_dex.learning.model_copies import ModelCopies

__all__ = ["ModelTracker", "ModelTrackingConfig", "model_env_config"]

PHYSICS = ("mass", "gains", "friction", "contact_stiffness")
"""The episode's physical parameters a tracker's model may take (`CopyState`'s names):
`trial_physics` names those it takes from the episode instead of the middle of the ranges."""

ESTIMATES = ("mean", "heaviest")
"""What the tracker gives as its estimate: the particles' weighted mean pose, or the pose of
the heaviest particle (one the model's contact put where it is, not an average of such)."""


@dataclass
class ModelTrackingConfig:
    """The particle filter's settings."""

    particles: int = 16  # model copies, one a particle
    joint_sigma: float = 0.01  # [rad] the joint angles' likelihood width (noise and model error)
    rotation_noise: float = 0.02  # [rad] a particle's jitter a step, each axis
    position_noise: float = 0.001  # [m] and per coordinate
    estimate: str = "mean"  # one of ESTIMATES: the particles' weighted mean, or the heaviest
    friction_particles: bool = False  # each particle carries a friction over the env's range
    friction_noise: float = 0.01  # a particle's friction jitter a step (friction_particles)
    trial_physics: list[str] = field(default_factory=list)  # of PHYSICS, the episode's: privileged
    start_spread: list[float] = field(default_factory=list)  # [m, rad] at a start ([]: vision's)
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.particles >= 2:
            raise ValueError(f"ModelTrackingConfig.particles={self.particles} must be >= 2")
        for name in ("joint_sigma", "rotation_noise", "position_noise", "friction_noise"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"ModelTrackingConfig.{name}={value} must be >= 0")
        if self.joint_sigma == 0:
            raise ValueError("ModelTrackingConfig.joint_sigma must be positive")
        spread = self.start_spread
        if spread and not (len(spread) == 2 and all(np.isfinite(v) and v >= 0 for v in spread)):
            raise ValueError(
                f"ModelTrackingConfig.start_spread={self.start_spread} must be [] (the vision "
                "noise) or [position m, rotation rad], both >= 0"
            )
        unknown = [name for name in self.trial_physics if name not in PHYSICS]
        if unknown:
            raise ValueError(
                f"ModelTrackingConfig.trial_physics={self.trial_physics}: {unknown} not of "
                f"{PHYSICS}"
            )
        if self.friction_particles and "friction" in self.trial_physics:
            raise ValueError(
                "ModelTrackingConfig.friction_particles=True and trial_physics with 'friction': "
                "the particles' frictions are tracked or the episode's, one of them"
            )
        if self.estimate not in ESTIMATES:
            raise ValueError(
                f"ModelTrackingConfig.estimate={self.estimate!r} must be one of {ESTIMATES}"
            )


def model_env_config(
    config: "InHandEnvConfig", num_copies: int, mass_and_gains: bool
) -> "InHandEnvConfig":
    """The config of a model env of `config`'s task (the copies of a planner's or a
    tracker's rollouts): `num_copies` copies, one goal each, no tracker of its own, and the
    friction and contact stiffness ranges (with `mass_and_gains`, the mass and gain ranges
    too) collapsed to their middles: what a model that does not know the episode's physics
    simulates."""
    r = config.randomization
    middle = replace(
        r,
        friction=[float(np.mean(r.friction))] * 2,
        contact_stiffness_scale=[log_middle(r.contact_stiffness_scale)] * 2,
    )
    if mass_and_gains:
        middle = replace(
            middle,
            mass_scale=[float(np.mean(r.mass_scale))] * 2,
            gain_scale=[log_middle(r.gain_scale)] * 2,
        )
    return replace(
        config, num_copies=num_copies, max_goals=1, model_tracking=False, randomization=middle
    )


class ModelTracker:
    """Tracks the object of each of `num_envs` copies of an env with the particles of
    `model`, an env of the same task (or `ModelCopies` of one) whose copies are the
    particles and whose physics is the middle of the env's ranges (`model_env_config`);
    `InHandEnv` builds it."""

    def __init__(
        self,
        model: "InHandEnv | ModelCopies",
        num_envs: int,
        config: ModelTrackingConfig,
        friction_range: Sequence[float] | None = None,
    ):
        """`friction_range` [low, high]: the env's range of friction, which
        `friction_particles` spreads the particles' frictions over (needed only then)."""
        if model.num_envs != config.particles:
            raise ValueError(
                f"the model has {model.num_envs} copies; ModelTrackingConfig.particles is "
                f"{config.particles}"
            )
        if config.friction_particles and (
            friction_range is None or not 0 < friction_range[0] <= friction_range[1]
        ):
            raise ValueError(
                "ModelTrackingConfig.friction_particles=True needs the env's friction range "
                f"[low, high] with 0 < low <= high; got friction_range={friction_range}"
            )
        self.config = config
        self._model = model
        self._model.reset(seed=config.seed)
        drawn = self._model.copy_state(0)
        self._physics = {  # what the model simulates, as the model drew it
            "mass": drawn.mass,
            "gains": drawn.gains,
            "friction": drawn.friction,
            "contact_stiffness": drawn.contact_stiffness,
        }
        model_config = model.config
        self._steps = int(round(model_config.policy_period / model_config.sensor_period))
        self._sensor_period = model_config.sensor_period
        # Each copy's draws (start, resampling, jitter) from its own generator.
        self._rngs = [np.random.default_rng([config.seed, k]) for k in range(num_envs)]
        n = config.particles
        self._X_HO = np.tile(np.eye(4), (num_envs, n, 1, 1))  # each copy's particles
        self._V_HO = np.zeros((num_envs, n, 6))
        self._estimate = np.tile(np.eye(4), (num_envs, 1, 1))  # each copy's last estimate
        self._p_HO_start = np.zeros((num_envs, 3))  # where each copy's trial started
        self._friction_range = None if friction_range is None else tuple(friction_range)
        self._friction = np.full((num_envs, n), self._physics["friction"])  # each particle's
        self._misfit = np.zeros(num_envs)  # each copy's best particle's joint misfit, last step

    def particles(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Copy k's particles: poses X_HO (P, 4, 4) and velocities V_HO (P, 6)."""
        return self._X_HO[k].copy(), self._V_HO[k].copy()

    def frictions(self, k: int) -> np.ndarray:
        """Copy k's particles' friction coefficients (P,), in the order of `particles`: each
        its own with `friction_particles`, else all the model's middle."""
        return self._friction[k].copy()

    def friction_estimates(self) -> np.ndarray:
        """(num_envs,) each copy's friction as its particles have it (their mean, after
        resampling)."""
        return self._friction.mean(axis=1)

    def misfits(self) -> np.ndarray:
        """(num_envs,) each copy's best-fitting particle's RMS joint-angle misfit over the last
        step's samples [rad]: near the measurement noise while the model moves the object as
        the env does, larger when the object went where no particle went (a slip)."""
        return self._misfit.copy()

    def reset(
        self,
        k: int,
        X_HO: np.ndarray,
        position_std: float,
        rotation_std: float,
        rng: np.random.Generator | None = None,
    ) -> None:
        """Starts copy k's particles about the estimate `X_HO` (4, 4) (the vision estimate of
        a new trial's start), at rest, spread by `position_std` [m] and `rotation_std` [rad]
        per axis; the first particle is `X_HO` itself. The object is held within the env's
        drop distance of this position until the trial ends. With `rng`, copy k draws from it
        from now on (the env gives each trial its own), else from the one it has."""
        if rng is not None:
            self._rngs[k] = rng
        self._p_HO_start[k] = X_HO[:3, 3]
        self._scatter(k, X_HO, position_std, rotation_std)
        if self.config.friction_particles:
            spread = np.linspace(*self._friction_range, self.config.particles)
            self._friction[k] = self._rngs[k].permutation(spread)

    def _scatter(self, k: int, X_HO: np.ndarray, position_std: float, rotation_std: float) -> None:
        self._X_HO[k] = _jittered(
            self._rngs[k], X_HO, self.config.particles, position_std, rotation_std
        )
        self._X_HO[k, 0] = X_HO
        self._V_HO[k] = 0.0
        self._estimate[k] = X_HO
        self._misfit[k] = 0.0

    def update(
        self, k: int, start: "CopyState", q_desired: np.ndarray, q_measured: np.ndarray
    ) -> np.ndarray:
        """Advances copy k's particles through one policy step.

        Args:
            k: The env copy.
            start: The copy's state at the step's start (its joints and targets are used; its
                object and physics are not).
            q_desired: (12,) the step's joint targets.
            q_measured: (S, 12) the joint angles measured at the step's S sensor samples.

        Returns:
            The estimate of X_HO (4, 4) after the step.
        """
        q_measured = np.asarray(q_measured, float)
        if q_measured.shape != (self._steps, NUM_JOINTS):
            raise ValueError(
                f"q_measured must have shape {(self._steps, NUM_JOINTS)} (a step's samples); "
                f"got {q_measured.shape}"
            )
        model, n = self._model, self.config.particles
        trial = {name: getattr(start, name) for name in self.config.trial_physics}
        for j in range(n):
            physics = self._physics | {"friction": float(self._friction[k, j])} | trial
            model.set_copy_state(
                j, replace(start, X_HO=self._X_HO[k, j], V_HO=self._V_HO[k, j], **physics)
            )
        targets = np.tile(q_desired, (n, 1))
        squared_error = np.zeros(n)
        for s in range(self._steps):
            if np.isnan(model.simulate(targets, self._sensor_period)).all():
                return self._restart(k)  # it blew up; which particle is not known
            q, X_HO, V_HO = model.plant_state()  # the last sample's poses are the step's
            squared_error += np.sum((q - q_measured[s]) ** 2, axis=1)
        moved = np.linalg.norm(X_HO[:, :3, 3] - self._X_HO[k, :, :3, 3], axis=1)
        offset = np.linalg.norm(X_HO[:, :3, 3] - self._p_HO_start[k], axis=1)
        valid = (  # a particle placed deep in a finger can blow its simulation up
            np.isfinite(squared_error)
            & np.isfinite(X_HO).all(axis=(1, 2))
            & np.isfinite(V_HO).all(axis=1)
            & (moved < model.config.drop_distance)  # (nan compares False)
            & (offset < model.config.drop_distance)  # the trial goes on: it is held
        )
        if not valid.any():
            return self._restart(k)
        self._misfit[k] = np.sqrt(squared_error[valid].min() / (self._steps * NUM_JOINTS))
        log_weight = np.where(valid, -squared_error / (2.0 * self.config.joint_sigma**2), -np.inf)
        weights = np.exp(log_weight - log_weight[valid].max())
        weights /= weights.sum()
        if self.config.estimate == "heaviest":
            estimate = X_HO[np.argmax(weights)].copy()
        else:
            estimate = np.eye(4)
            rotations = Rotation.from_matrix(X_HO[valid, :3, :3])
            estimate[:3, :3] = rotations.mean(weights[valid]).as_matrix()
            estimate[:3, 3] = weights[valid] @ X_HO[valid, :3, 3]
        self._estimate[k] = estimate
        self._resample(k, X_HO, V_HO, weights)
        return estimate.copy()

    def _restart(self, k: int) -> np.ndarray:
        """Copy k's particles started again about its last estimate, which it returns."""
        c = self.config
        self._scatter(k, self._estimate[k], c.position_noise, c.rotation_noise)
        return self._estimate[k].copy()

    def _resample(self, k: int, X_HO: np.ndarray, V_HO: np.ndarray, weights: np.ndarray) -> None:
        """Systematic resampling by `weights` (a particle of weight 0 is never drawn), then
        jitter; the heaviest particle is kept unjittered as the first."""
        c, n = self.config, self.config.particles
        rng = self._rngs[k]
        positions = (rng.uniform() + np.arange(n)) / n  # in [0, 1)
        cumulative = np.cumsum(weights)
        cumulative /= cumulative[-1]  # exactly 1 at the end: every position finds a particle
        chosen = np.searchsorted(cumulative, positions, side="right")  # weight > 0 each
        chosen[0] = np.argmax(weights)
        jittered = np.stack(
            [_jittered(rng, X_HO[i], 1, c.position_noise, c.rotation_noise)[0] for i in chosen]
        )
        jittered[0] = X_HO[chosen[0]]
        self._X_HO[k], self._V_HO[k] = jittered, V_HO[chosen]
        if c.friction_particles:
            friction = self._friction[k, chosen]
            friction[1:] += rng.normal(0.0, c.friction_noise, n - 1)
            self._friction[k] = np.clip(friction, *self._friction_range)


def _jittered(
    rng: np.random.Generator, X_HO: np.ndarray, n: int, position_std: float, rotation_std: float
) -> np.ndarray:
    """n poses (n, 4, 4) about `X_HO`: Gaussian position offsets and rotation vectors."""
    poses = np.tile(X_HO, (n, 1, 1))
    poses[:, :3, 3] += rng.normal(0.0, position_std, (n, 3))
    turn = Rotation.from_rotvec(rng.normal(0.0, rotation_std, (n, 3))).as_matrix()
    poses[:, :3, :3] = X_HO[:3, :3] @ turn
    return poses
