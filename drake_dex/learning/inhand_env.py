"""The purely tactile in-hand reorientation environment (batched, Drake).

Several copies of the hand-and-object system live in one MultibodyPlant, far apart (so
their geometries never meet), stepped by one Simulator: this amortises the per-step
overhead. Each copy starts from a stable candidate grasp of the object, hand pointing
down, no supporting surface, and gets goals drawn from SO(3) (uniformly once the goal-angle
curriculum has grown to pi). The policy runs at 20 Hz and outputs 12 joint-target deltas;
joints are sampled at 60 Hz into z(t) (6 samples, 0.1 s).

Each copy carries the ECRL pose estimator: the policy sees the estimate (or, with the
coupling probability rho, the true pose for the whole episode), never the true pose
otherwise; the critic also sees privileged values (see `drake_dex.observation`).

Episode: success when the TRUE orientation is within 0.4 rad of the goal, then a new goal
is drawn and the episode continues; 10 s per goal (timeout: truncated); a drop (object more
than `drop_distance` from where it started in the hand) ends the episode (terminated).
With `success_at_timeout` (the paper's protocol), each goal is judged once, after its 10 s.
"""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import PdControllerGains
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_dex.assets import HAND_URL, ConfigureParser, add_object, models_dir
from drake_dex.geometry import (
    from_6d,
    rotation_distance,
    rotations_within,
)
from drake_dex.learning.batched_env import StepBatch
from drake_dex.learning.estimator import EstimatorConfig, PoseEstimator
from drake_dex.learning.log_range import log_uniform
from drake_dex.learning.model_tracking import (
    ModelTracker,
    ModelTrackingConfig,
    model_env_config,
)
from drake_dex.modelgen.hand import FINGER_NAMES
from drake_dex.objects import ObjectSpec, get_object
from drake_dex.observation import (
    CRITIC_OBS_DIM,
    HISTORY_LENGTH,
    NUM_JOINTS,
    POLICY_OBS_DIM,
    ShapeEncoder,
    critic_observation,
    policy_observation,
    pose_features,
    pose_matrices,
)
from drake_dex.planning.grasp import load_grasp_object, load_grasps
from drake_dex.systems.hand_station import (
    add_hand_impedance,
    check_contact_approximation,
    palm_down_X_WH,
    set_contact_properties,
)
from drake_dex.systems.impedance import (
    ImpedanceConfig,
    add_gravity_compensation,
    configure_pd_actuators,
)

torch.set_num_threads(1)  # the small networks run ~15x slower with 2 threads here

COPY_SPACING = 1.0  # [m] between copies along world x
SHAPES = "shapes"  # the `object` of the shape-conditioned agent: the random-primitive pool
MAX_GOAL_ANGLE = np.pi + 1e-4  # [rad] pi, allowing for configs that write it 3.1416
_TIME_TIE = 1e-6
"""Times within this fraction of the plant's step of one of its update times are taken as
that update time (`InHandEnv._advance_to`)."""
_SCRIPTED_TRIALS = 2**32 - 1
"""The seed word that marks a scripted trial's generator (copy indices never reach it)."""
_JOINT_NOISE, _TRACKER_DRAWS, PLANNER_DRAWS = 1, 2, 3
"""Last seed words of an episode's joint-noise, tracker and (after `InHandEnv.episode_key`)
planner generators; its physics generator has none."""


@dataclass
class RewardConfig:
    """Dense reward terms (scaled, logged separately) and the sparse success reward."""

    # Rotation must outweigh the penalties: at rotation 1 / joint 0.02 two runs logged
    # -0.001 rotation against -0.05 joint and -0.02 position per step and never learned to
    # turn the object (success flat at the hold-still level).
    rotation: float = 10.0  # per rad of progress toward the goal
    closeness: float = 0.0
    """Per step: closeness / (distance to the goal + closeness_eps), IsaacGymEnvs' rotation
    reward. Positive at every step, so it also pays for keeping the object; it is largest at
    the goal and, unlike the progress term, does not cancel out over a goal. Keep it small
    against the success reward: its value just outside the success region, over the rest of
    the goal's time, must stay below what reaching the goal is worth, or hovering there
    pays."""
    closeness_eps: float = 0.1  # [rad]
    position: float = 1.0  # per m of object offset from its start in the hand
    joint: float = 0.002  # per rad^2 of joint deviation from the grasp's angles
    action: float = 0.001  # per squared action
    # Must exceed the discounted sum of the per-step penalties, or dropping pays.
    drop: float = 20.0  # penalty when the object drops
    success: float = 1.0  # sparse: reward at each reached goal


@dataclass
class RandomizationConfig:
    """Domain randomisation, drawn per copy at every episode start."""

    mass_scale: list[float] = field(default_factory=lambda: [0.8, 1.2])
    friction: list[float] = field(default_factory=lambda: [0.7, 1.1])
    """Range of the hand-object Coulomb friction (the combined coefficient SAP uses)."""
    gain_scale: list[float] = field(default_factory=lambda: [0.8, 1.25])
    """Range of the factor on the hand's impedance gains Kp and Kd (log-uniform, one factor
    per copy and episode: a stiffer or softer hand)."""
    contact_stiffness_scale: list[float] = field(default_factory=lambda: [0.5, 2.0])
    """Range of the factor on the object's point-contact stiffness (log-uniform)."""
    q_noise_std: float = 0.004  # [rad] joint angle measurement noise
    initial_pose_noise: list[float] = field(
        default_factory=lambda: [0.003, 0.03]
    )  # vision error [m], [rad]


@dataclass
class CurriculumConfig:
    """Goal-angle curriculum: goals within `max_angle` of the current orientation."""

    start_angle: float = 0.8  # [rad] at most pi (3.1416, pi rounded up, passes)
    min_angle: float = 0.0
    """[rad] Goals lie at least this far from the current orientation. At 0, about 13 % of
    the goals within 0.8 rad start inside the 0.4 rad success region and succeed at once,
    whatever the policy does; `success_angle` removes them."""
    step: float = 0.1  # growth when the recent success rate exceeds `threshold`
    threshold: float = 0.5
    window: int = 50  # goal attempts averaged (per worker; about 5 are judged per iteration)
    uniform_fraction: float = 0.0
    """Fraction of the goals drawn from the whole band up to pi (the evaluation's uniform
    goals, less `min_angle`); the rest lie within the curriculum's angle."""


@dataclass
class InHandEnvConfig:
    """The in-hand task."""

    object: str = "cuboid"  # a registered object, or "shapes": the random-primitive pool
    grasps: str = (
        ""  # .npz of candidate grasps (shapes: their folder); "" = models/grasps/<object>[.npz]
    )
    copy_offset: int = 0  # shapes: copy k holds pool object (copy_offset + k) mod pool size
    num_copies: int = 4
    seed: int = 0
    time_step: float = 0.01
    contact_approximation: str = "sap"
    """The plant's discrete contact approximation: sap | lagged | similar (Drake's implicit,
    convex ones). Every committed agent was trained and evaluated with "sap"; trials run
    under another with `--contact-approximation` (how much a policy leans on the contact
    model: "lagged" bounds friction by the previous step's normal impulse)."""
    policy_period: float = 0.05  # 20 Hz
    sensor_period: float = 1.0 / 60.0
    action_scale: float = 0.05  # [rad] target change per policy step at |action| = 1
    success_angle: float = 0.4  # [rad]
    goal_timeout: float = 10.0  # [s]
    max_goals: int = 5  # goals per episode
    success_at_timeout: bool = False
    """The paper's protocol: a goal is judged once, when `goal_timeout` has passed, and is
    reached if the orientation is within `success_angle` then. Off (the default, as
    trained): the first entry into the success region counts."""
    drop_distance: float = 0.05  # [m]
    privileged_policy: bool = False  # baseline: the policy sees the true pose
    success_modulo_symmetry: bool = False
    """Measure the distance to the goal (success, rotation reward) to the nearest orientation
    equivalent under the object's rotational symmetry group: a cylinder's twist about its
    axis can neither be felt nor seen. Off: the paper's plain geodesic distance."""
    hand_friction: float = 0.9  # Coulomb coefficient of the hand links
    contact_stiffness: float = 2e4  # [N/m] point-contact stiffness of hand and object
    impedance: ImpedanceConfig = field(default_factory=ImpedanceConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    model_tracking: bool = False
    """The tactile estimate is the simulator-model particle filter's (`ModelTracker`, with
    `tracking`) instead of the learned estimator's; the learned one still gives the
    uncertainty the policy sees, from the tracker's poses."""
    tracking: ModelTrackingConfig = field(default_factory=ModelTrackingConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)

    def validate(self) -> None:
        if self.object != SHAPES:
            get_object(self.object)
        check_contact_approximation(self.contact_approximation)
        if self.copy_offset < 0:
            raise ValueError(f"copy_offset={self.copy_offset} must be >= 0")
        if self.num_copies < 1:
            raise ValueError(f"num_copies={self.num_copies} must be >= 1")
        if self.reward.closeness < 0 or self.reward.closeness_eps <= 0:
            raise ValueError(
                f"reward.closeness={self.reward.closeness} must be >= 0 and "
                f"reward.closeness_eps={self.reward.closeness_eps} > 0"
            )
        low, high = self.randomization.friction
        if not 0 < low <= high < 2 * self.hand_friction:
            raise ValueError(
                f"randomization.friction={self.randomization.friction} must satisfy "
                f"0 < low <= high < 2 x hand_friction = {2 * self.hand_friction} (the combined "
                "coefficient 2 mu_h mu_o / (mu_h + mu_o) cannot reach that)"
            )
        for name in ("mass_scale", "gain_scale", "contact_stiffness_scale"):
            low, high = getattr(self.randomization, name)
            if not 0 < low <= high:
                raise ValueError(
                    f"randomization.{name}={getattr(self.randomization, name)} "
                    "must be 0 < low <= high"
                )
        cc = self.curriculum
        if not cc.start_angle <= MAX_GOAL_ANGLE:
            raise ValueError(f"curriculum.start_angle={cc.start_angle} must be at most pi")
        if not 0.0 <= cc.min_angle < cc.start_angle:
            raise ValueError(
                f"curriculum.min_angle={cc.min_angle} must satisfy "
                f"0 <= min_angle < curriculum.start_angle={cc.start_angle}"
            )
        if not 0.0 <= cc.uniform_fraction <= 1.0:
            raise ValueError(
                f"curriculum.uniform_fraction={cc.uniform_fraction} must lie in [0, 1]"
            )
        steps = self.policy_period / self.sensor_period
        if abs(steps - round(steps)) > 1e-9:
            raise ValueError(
                f"policy_period={self.policy_period} must be a multiple of sensor_period"
            )

    def grasp_path(self) -> Path:
        """`grasps`; a relative `models/...` path that is not below the working directory is
        read from the installed models (so committed agents load from anywhere)."""
        if self.grasps:
            path = Path(self.grasps)
            if not path.is_absolute() and not path.exists() and path.parts[0] == "models":
                return models_dir().joinpath(*path.parts[1:])
            return path
        if self.object == SHAPES:
            return models_dir() / "grasps" / SHAPES
        return models_dir() / "grasps" / f"{self.object}.npz"


@dataclass
class _CopyObject:
    """One copy's object: its model, stable candidate grasps and shape encoder."""

    spec: ObjectSpec
    X_HO: np.ndarray  # (G, 4, 4)
    q: np.ndarray  # (G, 12)
    q_desired: np.ndarray  # (G, 12)
    encoder: ShapeEncoder

    @classmethod
    def load(cls, spec: ObjectSpec, grasp_path: Path) -> "_CopyObject":
        grasps = load_grasps(grasp_path, stable_only=True)
        if not grasps:
            raise ValueError(f"no stable grasps in {grasp_path}")
        return cls(
            spec,
            np.stack([g.X_HO.GetAsMatrix4() for g in grasps]),
            np.stack([g.q for g in grasps]),
            np.stack([g.q_desired for g in grasps]),
            ShapeEncoder(spec),
        )


def _copy_objects(config: InHandEnvConfig) -> list[_CopyObject]:
    """The object of every copy: all the same, or (shapes) drawn in turn from the pool."""
    path = config.grasp_path()
    if config.object != SHAPES:
        single = _CopyObject.load(get_object(config.object), path)
        return [single] * config.num_copies
    files = sorted(path.glob("*.npz")) if path.is_dir() else []
    if not files:
        raise ValueError(
            f"no shape-pool grasp sets in {path}; make them with "
            f"`drake-dex grasps pool --num-shapes 16 --num 20 --out {path}`"
        )
    chosen = [files[(config.copy_offset + k) % len(files)] for k in range(config.num_copies)]
    loaded = {f: _CopyObject.load(load_grasp_object(f), f) for f in sorted(set(chosen))}
    return [loaded[f] for f in chosen]


def copy_X_WH(k: int) -> RigidTransform:
    """The (welded) hand pose of copy k: palm down, COPY_SPACING apart along x."""
    return RigidTransform([k * COPY_SPACING, 0, 0]) @ palm_down_X_WH()


def add_hand_object_copies(
    builder: DiagramBuilder, config: InHandEnvConfig, objects: list[ObjectSpec]
) -> tuple:
    """Adds a finalized MultibodyPlant (`config.contact_approximation` at `config.time_step`)
    with one hand, welded at `copy_X_WH(k)`, and one free object a copy; returns (plant,
    scene_graph, hand model instances, object model instances). The env and its Meshcat
    replay build the same plant, so their position vectors match."""
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(
            time_step=config.time_step,
            discrete_contact_approximation=check_contact_approximation(
                config.contact_approximation
            ),
            sap_near_rigid_threshold=0.01,
        ),
        builder,
    )
    parser = Parser(plant)
    ConfigureParser(parser)
    parser.SetAutoRenaming(True)
    hands, object_instances = [], []
    for k, spec in enumerate(objects):
        (hand,) = parser.AddModels(url=HAND_URL)
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("hand_base", hand), copy_X_WH(k))
        configure_pd_actuators(plant, hand, config.impedance)
        obj = add_object(parser, spec, f"object_{k}")
        for instance in (hand, obj):
            set_contact_properties(
                plant, scene_graph, instance, config.hand_friction, config.contact_stiffness
            )
        hands.append(hand)
        object_instances.append(obj)
    plant.Finalize()
    return plant, scene_graph, hands, object_instances


@dataclass
class CopyState:
    """One copy's physical state, enough to go on simulating it in another copy or env (the
    model of a sampling-based planner, `drake_dex.learning.predictive_sampling`)."""

    hand_q: np.ndarray  # (16,) the hand instance's joint angles [rad]
    hand_v: np.ndarray  # (16,) and rates [rad/s]
    X_HO: np.ndarray  # (4, 4) the object's pose in the hand frame
    V_HO: np.ndarray  # (6,) its spatial velocity in the world, expressed in H (w, v)
    q_desired: np.ndarray  # (12,) the joint targets
    mass: float  # [kg] the object's (randomised) mass
    gains: tuple[float, float]  # the impedance's (randomised) Kp, Kd
    friction: float  # the (randomised) combined hand-object Coulomb coefficient
    contact_stiffness: float  # [N/m] the object's (randomised) point-contact stiffness


class InHandEnv:
    """`BatchedEnv` over `num_copies` hand-object copies in one plant."""

    action_dim = NUM_JOINTS
    policy_obs_dim = POLICY_OBS_DIM
    critic_obs_dim = CRITIC_OBS_DIM

    def __init__(self, config: InHandEnvConfig):
        config.validate()
        self.config = config
        n = config.num_copies
        self.num_envs = n
        self._copies = _copy_objects(config)
        self._single_object = all(c is self._copies[0] for c in self._copies)
        self._groups = None
        if config.success_modulo_symmetry:
            from drake_dex.perception.symmetry import object_symmetry_group

            groups = {id(c): object_symmetry_group(c.spec) for c in self._copies}
            self._groups = [groups[id(c)] for c in self._copies]

        builder = DiagramBuilder()
        plant, scene_graph, self._hands, self._objects = add_hand_object_copies(
            builder, config, self.object_specs
        )
        self._X_WH = [copy_X_WH(k).GetAsMatrix4() for k in range(n)]
        self._plant = plant
        self._scene_graph = scene_graph
        self._desired_ports = []
        gravity_forces = add_gravity_compensation(builder, plant)
        for k, hand in enumerate(self._hands):
            impedance = add_hand_impedance(
                builder, plant, hand, config.impedance, gravity_forces, f"hand_impedance_{k}"
            )
            self._desired_ports.append(
                builder.ExportInput(impedance.q_desired_input, f"q_desired_{k}")
            )
        self._diagram = builder.Build()
        self._desired_ports = [self._diagram.get_input_port(i) for i in self._desired_ports]
        self._simulator = Simulator(self._diagram)
        self._root = self._simulator.get_mutable_context()
        self._plant_context = plant.GetMyMutableContextFromRoot(self._root)
        self._scene_graph_context = scene_graph.GetMyMutableContextFromRoot(self._root)

        # Index maps into the plant's position and velocity vectors.
        self._q_index = np.array(
            [
                [
                    plant.GetJointByName(f"{f}_{j}", h).position_start()
                    for f in FINGER_NAMES
                    for j in ("proximal", "knuckle", "middle")
                ]
                for h in self._hands
            ]
        )
        self._actuators = [
            [plant.get_mutable_joint_actuator(a) for a in plant.GetJointActuatorIndices(h)]
            for h in self._hands
        ]
        self._object_bodies = [plant.GetBodyByName("object", o) for o in self._objects]
        self._contact = np.column_stack(self.contact_parameters())  # (N, 2) what is set
        self._object_q_start = np.array([b.floating_positions_start() for b in self._object_bodies])
        self._object_v_start = np.array(
            [b.floating_velocities_start_in_v() for b in self._object_bodies]
        )
        self._masses = np.array([b.default_mass() for b in self._object_bodies])
        self._X_WH = np.stack(self._X_WH)
        joints = [
            plant.GetJointByName(f"f1_{j}", self._hands[0])
            for j in ("proximal", "knuckle", "middle")
        ]
        self._q_lower = np.tile([j.position_lower_limits()[0] for j in joints], 4)
        self._q_upper = np.tile([j.position_upper_limits()[0] for j in joints], 4)

        self._estimator = PoseEstimator(
            config.estimator, generator=torch.Generator().manual_seed(config.seed)
        )
        self._estimator.eval()
        self._tracker = None
        if config.model_tracking:
            from drake_dex.learning.model_copies import ModelCopies  # it builds InHandEnvs

            model_config = model_env_config(config, config.tracking.particles, mass_and_gains=True)
            self._tracker = ModelTracker(
                ModelCopies(model_config),
                n,
                config.tracking,
                friction_range=config.randomization.friction,
            )
        self._reset_seed = 0
        self._trials: list[tuple[int, np.ndarray]] = []
        self._next_trial = 0
        self._rho = 1.0
        self._max_goal_angle = config.curriculum.start_angle
        self._recent_success: list[float] = []
        self._allocate()

    # --- state ----------------------------------------------------------------------
    def _allocate(self) -> None:
        n = self.num_envs
        self._z = np.zeros((n, HISTORY_LENGTH, 2 * NUM_JOINTS))
        self._q_d = np.zeros((n, NUM_JOINTS))
        self._q_default = np.zeros((n, NUM_JOINTS))
        self._grasp_squeeze = np.zeros((n, NUM_JOINTS))
        self._R_HG = np.tile(np.eye(3), (n, 1, 1))
        self._p_HO_start = np.zeros((n, 3))
        self._p_HO_hat_start = np.zeros((n, 3))
        self._goal_time = np.zeros(n)
        self._first_entry_time = np.full(n, np.nan)  # [s] into the goal; nan: not yet
        self._goals_done = np.zeros(n, int)
        self._prev_angle = np.zeros(n)
        self._pose_hat = np.zeros((n, 9))
        self._sigma = np.zeros((n, 2))
        self._latent = np.zeros((n, self.config.estimator.latent_dim), np.float32)
        self._use_true_pose = np.zeros(n, bool)
        self._episodes = np.zeros(n, int)
        self._trial_of_copy = np.full(n, -1)
        # Each copy's episode draws its new goals and its joint noise from its own generators.
        self._episode_rngs = [np.random.default_rng([self.config.seed, i]) for i in range(n)]
        self._noise_rngs = [
            np.random.default_rng([self.config.seed, i, _JOINT_NOISE]) for i in range(n)
        ]
        self._episode_words = [(self.config.seed, i) for i in range(n)]

    def episode_key(self, k: int) -> tuple[int, ...]:
        """Copy k's current episode and goal as seed words, for what draws along with it (a
        planner's samples): (seed, reset seed, trial) for a scripted trial, whichever copy
        runs it, else (seed, reset seed, copy, episode); then the goals reached so far."""
        return (*self._episode_words[k], int(self._goals_done[k]))

    def set_estimator_state(self, state_dict: dict) -> None:
        """Loads new estimator weights (the trainer sends them after each fit)."""
        self._estimator.load_state_dict(state_dict)

    def set_coupling(self, rho: float) -> None:
        """Probability that a new episode's policy sees the true pose (ECRL)."""
        self._rho = float(rho)

    def curriculum_angle(self) -> float:
        return self._max_goal_angle

    def curriculum_state(self) -> dict[str, float | list[float]]:
        """The curriculum's progress (its angle and the outcomes not yet judged), which a
        training checkpoint stores so that a resumed run does not restart it."""
        return {
            "max_goal_angle": self._max_goal_angle,
            "recent_success": list(self._recent_success),
        }

    def set_curriculum_state(self, state: dict[str, float | list[float]]) -> None:
        """Restores what `curriculum_state` returned."""
        self.set_goal_max_angle(float(state["max_goal_angle"]))
        self._recent_success = [float(x) for x in state["recent_success"]]

    def set_trials(self, trials: list[tuple[int, np.ndarray]]) -> None:
        """Queues scripted trials (grasp index, R_HG): the next episode starts take them in
        order (across copies), instead of a random grasp and goal; `info["info/trial"]`
        reports the trial index of an ended episode (-1 for unscripted episodes)."""
        for g, R_HG in trials:
            if not self._single_object:
                raise ValueError("scripted trials need an env with one object, not the shape pool")
            if not 0 <= g < self.num_grasps():
                raise ValueError(f"trial grasp index {g} out of range 0..{self.num_grasps() - 1}")
            if np.asarray(R_HG).shape != (3, 3):
                raise ValueError(f"trial goal must be a 3x3 rotation; got shape {np.shape(R_HG)}")
        self._trials = list(trials)
        self._next_trial = 0

    def num_grasps(self) -> int:
        """Stable candidate grasps of copy 0's object (of every copy's, with one object)."""
        return len(self._copies[0].q)

    # --- privileged access (scripted baselines, diagnostics) ---------------------------
    @property
    def plant(self):
        """The MultibodyPlant of all copies."""
        return self._plant

    @property
    def plant_context(self):
        return self._plant_context

    @property
    def hand_instances(self) -> list:
        """Each copy's hand ModelInstanceIndex."""
        return list(self._hands)

    @property
    def object_instances(self) -> list:
        """Each copy's object ModelInstanceIndex."""
        return list(self._objects)

    @property
    def object_specs(self) -> list[ObjectSpec]:
        """Each copy's object."""
        return [c.spec for c in self._copies]

    @property
    def object_bodies(self) -> list:
        """Each copy's object RigidBody (its mass in the Context is the episode's draw)."""
        return list(self._object_bodies)

    @property
    def X_WH(self) -> np.ndarray:
        """(N, 4, 4) each copy's (welded) hand pose in the world."""
        return self._X_WH.copy()

    def privileged_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The true X_HO (N, 4, 4), the goals R_HG (N, 3, 3) and the object positions at
        the episodes' starts p_HO(0) (N, 3): what the policy never sees."""
        _, X_HO, _ = self._read()
        return X_HO, self._R_HG.copy(), self._p_HO_start.copy()

    def estimated_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`privileged_state`'s quantities as the policy can know them: the tactile estimate
        of X_HO (N, 4, 4), the goals R_HG (N, 3, 3) and the vision estimate's position at the
        episode's start (N, 3)."""
        return pose_matrices(self._pose_hat), self._R_HG.copy(), self._p_HO_hat_start.copy()

    def squeeze_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(N, 12) each joint's target minus its measured angle at the last 60 Hz sample (what
        the policy sees of the joint torques), and the same at the grasp (targets beyond
        contact, `q_desired - q`)."""
        last = self._z[:, -1]
        return last[:, NUM_JOINTS:] - last[:, :NUM_JOINTS], self._grasp_squeeze.copy()

    def copy_state(self, k: int) -> CopyState:
        """Copy k's physical state, its episode's friction and contact stiffness included."""
        plant, context, hand = self._plant, self._plant_context, self._hands[k]
        _, X_HO, V_HO = self._read()
        gains = self._actuators[k][0].get_controller_gains()
        return CopyState(
            hand_q=plant.GetPositions(context, hand).copy(),
            hand_v=plant.GetVelocities(context, hand).copy(),
            X_HO=X_HO[k],
            V_HO=V_HO[k],
            q_desired=self._q_d[k].copy(),
            mass=self._object_bodies[k].get_mass(context),
            gains=(gains.p, gains.d),
            friction=float(self._contact[k, 0]),
            contact_stiffness=float(self._contact[k, 1]),
        )

    def set_copy_state(self, k: int, state: CopyState) -> None:
        """Puts copy k in `state` (its joints, object pose and velocity, targets, object mass,
        impedance gains, friction and contact stiffness); the episode's bookkeeping stays."""
        plant, context, hand = self._plant, self._plant_context, self._hands[k]
        plant.SetPositions(context, hand, state.hand_q)
        plant.SetVelocities(context, hand, state.hand_v)
        body, R_WH = self._object_bodies[k], self._X_WH[k, :3, :3]
        plant.SetFreeBodyPose(context, body, RigidTransform(self._X_WH[k] @ state.X_HO))
        plant.SetFreeBodySpatialVelocity(
            context, body, SpatialVelocity(R_WH @ state.V_HO[:3], R_WH @ state.V_HO[3:])
        )
        body.SetMass(context, state.mass)
        current = self._actuators[k][0].get_controller_gains()
        if (current.p, current.d) != tuple(state.gains):
            self._set_gains(k, PdControllerGains(p=state.gains[0], d=state.gains[1]))
        if tuple(self._contact[k]) != (state.friction, state.contact_stiffness):
            self._set_contact(k, state.friction, state.contact_stiffness)
        self._q_d[k] = state.q_desired

    def simulate(self, q_desired: np.ndarray, duration: float) -> np.ndarray:
        """Only the physics: every copy's targets set to `q_desired` (N, 12; clipped to the
        joint limits) and the plant advanced by `duration` [s], with no sample, estimate,
        reward or reset; returns X_HO (N, 4, 4). For policies that use the env as their
        model. Where a copy's state became non-finite (a model's copy put where its contact
        forces explode), the plant refuses to step on: every X_HO is then NaN, and so is
        every copy's state until `set_copy_state` sets it again."""
        self._q_d = np.clip(q_desired, self._q_lower, self._q_upper)
        self._apply_targets()
        try:
            self._advance_to(self._root.get_time() + duration)
        except SystemExit as error:  # how pydrake raises Drake's finite-state assertion
            if "AllFinite" not in str(error):
                raise
            return np.full((self.num_envs, 4, 4), np.nan)
        return self._read()[1]

    def _advance_to(self, t: float) -> None:
        """Advances the simulator to `t` [s]. A `t` that is one of the plant's update times
        up to rounding stops just before that update, as an exact one does: without it,
        t = 0.15000000000000002 takes the update at 0.15 and t = 0.15 does not, and a model
        env on its own clock (a tracker's particles, a planner's rollouts) would step once
        more or once less than the env it models over the same interval."""
        h = self.config.time_step
        tie = _TIME_TIE * h
        update_time = round(t / h) * h
        self._simulator.AdvanceTo(update_time - tie if abs(t - update_time) < tie else t)

    def plant_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every copy's true joint angles q (N, 12), object pose X_HO (N, 4, 4) and velocity
        V_HO (N, 6) in H: for policies and trackers that use the env as their model."""
        return self._read()

    def measured_joint_angles(self) -> np.ndarray:
        """(N, S, 12) the joint angles measured (with noise) at the last policy step's S
        sensor samples: what a tactile policy reads of the joints."""
        steps = int(round(self.config.policy_period / self.config.sensor_period))
        return self._z[:, -steps:, :NUM_JOINTS].copy()

    def tracked_particles(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Copy k's model-tracker particles after the last step: poses X_HO (P, 4, 4) and
        velocities V_HO (P, 6), the heaviest first, the rest drawn by weight; an error
        without `model_tracking`."""
        if self._tracker is None:
            raise ValueError("tracked_particles needs an env with InHandEnvConfig.model_tracking")
        return self._tracker.particles(k)

    def tracked_frictions(self, k: int) -> np.ndarray:
        """Copy k's model-tracker particles' friction coefficients (P,), in the order of
        `tracked_particles` (`ModelTrackingConfig.friction_particles`: each its own; else the
        middle of the env's range); an error without `model_tracking`."""
        if self._tracker is None:
            raise ValueError("tracked_frictions needs an env with InHandEnvConfig.model_tracking")
        return self._tracker.frictions(k)

    def tracked_misfits(self) -> np.ndarray:
        """(N,) each copy's best-fitting model-tracker particle's RMS joint-angle misfit over
        the last step [rad] (`ModelTracker.misfits`); an error without `model_tracking`."""
        if self._tracker is None:
            raise ValueError("tracked_misfits needs an env with InHandEnvConfig.model_tracking")
        return self._tracker.misfits()

    def friction_estimate(self) -> np.ndarray:
        """(N,) the friction the tactile side has for each copy: the model tracker's
        particles' mean (their own with `ModelTrackingConfig.friction_particles`), or without
        a tracker the middle of the env's range, which a tactile planner's model takes."""
        if self._tracker is None:
            return np.full(self.num_envs, np.mean(self.config.randomization.friction))
        return self._tracker.friction_estimates()

    def joint_targets(self) -> np.ndarray:
        """(N, 12) the joint targets q_desired the policy's actions move."""
        return self._q_d.copy()

    def set_goal_max_angle(self, angle: float) -> None:
        """Goals within `angle` of the current orientation (pi: uniform on SO(3))."""
        if not self.config.curriculum.min_angle < angle <= MAX_GOAL_ANGLE:
            raise ValueError(
                f"curriculum max_goal_angle={angle} must lie in "
                f"(curriculum.min_angle={self.config.curriculum.min_angle}, pi]"
            )
        self._max_goal_angle = float(angle)

    # --- simulation helpers ---------------------------------------------------------
    def _read_q(self) -> np.ndarray:
        """(N, 12) actuated joint angles (the 60 Hz samples need nothing else)."""
        return self._plant.GetPositions(self._plant_context)[self._q_index]

    def _read(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q (N,12), X_HO (N,4,4), V_HO (N,6)) from the plant state."""
        x = self._plant.GetPositions(self._plant_context)
        v = self._plant.GetVelocities(self._plant_context)
        q = x[self._q_index]
        qs = x[self._object_q_start[:, None] + np.arange(7)]
        X_WO = np.tile(np.eye(4), (self.num_envs, 1, 1))
        X_WO[:, :3, :3] = _quaternion_to_matrix(qs[:, :4])
        X_WO[:, :3, 3] = qs[:, 4:]
        X_HO = np.linalg.inv(self._X_WH) @ X_WO
        vs = v[self._object_v_start[:, None] + np.arange(6)]
        R_HW = np.swapaxes(self._X_WH[:, :3, :3], 1, 2)
        V_HO = np.concatenate(
            [np.einsum("nij,nj->ni", R_HW, vs[:, :3]), np.einsum("nij,nj->ni", R_HW, vs[:, 3:])],
            axis=1,
        )
        return q, X_HO, V_HO

    def _apply_targets(self) -> None:
        for k, port in enumerate(self._desired_ports):
            port.FixValue(self._root, self._q_d[k])

    def _sample(self, k: np.ndarray, q: np.ndarray) -> None:
        noise = self.config.randomization.q_noise_std * np.stack(
            [self._noise_rngs[i].standard_normal(NUM_JOINTS) for i in k]
        )
        self._z[k] = np.roll(self._z[k], -1, axis=1)
        self._z[k, -1] = np.concatenate([q[k] + noise, self._q_d[k]], axis=1)

    def _reset_copies(self, k: np.ndarray) -> None:
        """New grasp, randomisation, goal and estimator state for copies `k`.

        Copy i's j-th episode draws from generators seeded by (seed, reset seed, i, j), so
        two policies evaluated from the same reset see the same grasps and goals. A scripted
        trial t draws from ones seeded by (seed, reset seed, t) instead: its physics, vision
        error, joint noise and tracker draws are the trial's, whichever copy takes it (which
        the order episodes end in, so the policy, decides). The physics, start and later
        goals come from one generator; the joint noise and the tracker's draws from one each,
        so that one does not shift the other's.
        """
        c, r = self.config, self.config.randomization
        plant, context = self._plant, self._plant_context
        for i in k:
            scripted = self._next_trial < len(self._trials)
            stream = (_SCRIPTED_TRIALS, self._next_trial) if scripted else (i, self._episodes[i])
            words = [c.seed, self._reset_seed, *map(int, stream)]
            rng = np.random.default_rng(words)
            self._episode_words[i] = tuple(words)
            self._episode_rngs[i] = rng
            self._noise_rngs[i] = np.random.default_rng([*words, _JOINT_NOISE])
            self._episodes[i] += 1
            grasps = self._copies[i]
            g = int(rng.integers(len(grasps.q)))
            if scripted:
                g = int(self._trials[self._next_trial][0])
            X_HO = grasps.X_HO[g]
            plant.SetFreeBodyPose(
                context, self._object_bodies[i], RigidTransform(self._X_WH[i] @ X_HO)
            )
            plant.SetFreeBodySpatialVelocity(context, self._object_bodies[i], _zero_velocity())
            q = grasps.q[g]
            hand_q = np.concatenate(
                [[q[3 * f], q[3 * f + 1], q[3 * f + 2], q[3 * f + 2]] for f in range(4)]
            )
            plant.SetPositions(context, self._hands[i], hand_q)
            plant.SetVelocities(context, self._hands[i], np.zeros(16))
            self._object_bodies[i].SetMass(context, self._masses[i] * rng.uniform(*r.mass_scale))
            self._q_d[i] = grasps.q_desired[g]
            self._q_default[i] = q
            self._grasp_squeeze[i] = self._q_d[i] - q
            self._z[i] = np.concatenate([q, self._q_d[i]])[None, :]
            self._p_HO_start[i] = X_HO[:3, 3]
            self._R_HG[i] = self._draw_goals(rng, X_HO[None, :3, :3])[0]
            self._trial_of_copy[i] = -1
            if scripted:
                self._R_HG[i] = self._trials[self._next_trial][1]
                self._trial_of_copy[i] = self._next_trial
                self._next_trial += 1
            self._goal_time[i] = 0.0
            self._first_entry_time[i] = np.nan
            self._prev_angle[i] = self._goal_distance(X_HO[None, :3, :3], np.array([i]))[0]
            self._goals_done[i] = 0
            # The vision estimate that initialises the tactile estimator.
            noisy = X_HO.copy()
            noisy[:3, 3] += rng.normal(0, r.initial_pose_noise[0], 3)
            noisy[:3, :3] = rotations_within(
                rng, X_HO[None, :3, :3], abs(rng.normal(0, r.initial_pose_noise[1]))
            )[0]
            self._pose_hat[i] = pose_features(noisy[None])[0]
            if self._tracker is not None:
                spread = c.tracking.start_spread or r.initial_pose_noise
                self._tracker.reset(
                    i,
                    noisy,
                    spread[0],
                    spread[1] / np.sqrt(3.0),
                    rng=np.random.default_rng([*words, _TRACKER_DRAWS]),
                )
            self._p_HO_hat_start[i] = noisy[:3, 3]
            self._sigma[i] = 0.0
            self._latent[i] = 0.0
            self._use_true_pose[i] = c.privileged_policy or rng.uniform() < self._rho
            self._randomize_contact(i, rng)
            self._randomize_gains(i, rng)

    def _randomize_contact(self, i: int, rng: np.random.Generator) -> None:
        """Copy i's friction and object contact stiffness for an episode."""
        c, r = self.config, self.config.randomization
        mu = rng.uniform(*r.friction)
        stiffness = c.contact_stiffness * log_uniform(rng, r.contact_stiffness_scale)
        self._set_contact(i, mu, stiffness)

    def _set_contact(self, i: int, mu: float, stiffness: float) -> None:
        """Copy i's combined hand-object friction `mu` and object contact stiffness [N/m], in
        the Context.

        Drake combines the hand's and the object's friction as 2 mu_h mu_o / (mu_h + mu_o),
        so the object gets the mu_o that makes the combined coefficient `mu`.
        """
        mu_object = mu * self.config.hand_friction / (2 * self.config.hand_friction - mu)
        set_contact_properties(
            self._plant,
            self._scene_graph,
            self._objects[i],
            mu_object,
            stiffness,
            self._scene_graph_context,
        )
        self._contact[i] = mu, stiffness

    def _randomize_gains(self, i: int, rng: np.random.Generator) -> None:
        """Copy i's impedance gains for an episode.

        pydrake 1.51 binds JointActuator.set_controller_gains only for the model, not its
        per-Context overload; the model's gains are what the plant's discrete update reads,
        so setting them changes the running simulation (tested). Each copy has its own
        actuators, and each env its own plant, so this is per copy.
        """
        gains = self.config.impedance
        scale = log_uniform(rng, self.config.randomization.gain_scale)
        self._set_gains(i, PdControllerGains(p=gains.kp * scale, d=gains.kd * scale))

    def _set_gains(self, i: int, gains: PdControllerGains) -> None:
        """Copy i's hand actuators all get `gains` (see `_randomize_gains`)."""
        for actuator in self._actuators[i]:
            actuator.set_controller_gains(gains)

    def controller_gains(self) -> np.ndarray:
        """(N, 2): every copy's current (Kp, Kd) of its hand's actuators."""
        return np.array(
            [
                [actuators[0].get_controller_gains().p, actuators[0].get_controller_gains().d]
                for actuators in self._actuators
            ]
        )

    def contact_parameters(self) -> tuple[np.ndarray, np.ndarray]:
        """(combined hand-object friction (N,), object point-contact stiffness (N,) [N/m]) of
        the current episodes, read back from the Context's geometry properties."""
        inspector = (
            self._scene_graph.get_query_output_port().Eval(self._scene_graph_context).inspector()
        )
        mu_h = self.config.hand_friction
        friction, stiffness = [], []
        for body in self._object_bodies:
            props = inspector.GetProximityProperties(
                self._plant.GetCollisionGeometriesForBody(body)[0]
            )
            mu_o = props.GetProperty("material", "coulomb_friction").static_friction()
            friction.append(2 * mu_h * mu_o / (mu_h + mu_o))
            stiffness.append(props.GetProperty("material", "point_contact_stiffness"))
        return np.array(friction), np.array(stiffness)

    def _encode(self, X_HO: np.ndarray) -> np.ndarray:
        """Shape encodings (N, 192) of every copy's object at the poses (N, 4, 4)."""
        if self._single_object:
            return self._copies[0].encoder.encode(X_HO)
        return np.concatenate(
            [c.encoder.encode(X_HO[k : k + 1]) for k, c in enumerate(self._copies)]
        )

    def _draw_goals(self, rng: np.random.Generator, R_HO: np.ndarray) -> np.ndarray:
        """Goals (N, 3, 3) in the curriculum's band of angles from the orientations R_HO, a
        `uniform_fraction` of them in the band that reaches pi."""
        cc = self.config.curriculum
        max_angle = np.full(len(R_HO), self._max_goal_angle)
        if cc.uniform_fraction > 0.0:
            max_angle[rng.uniform(size=len(R_HO)) < cc.uniform_fraction] = np.pi
        return rotations_within(rng, R_HO, max_angle, cc.min_angle)

    def _new_goal(self, k: np.ndarray, R_HO: np.ndarray) -> None:
        for row, i in enumerate(k):
            self._R_HG[i] = self._draw_goals(self._episode_rngs[i], R_HO[row : row + 1])[0]
        self._goal_time[k] = 0.0
        self._first_entry_time[k] = np.nan
        self._prev_angle[k] = self._goal_distance(R_HO, k)

    def _goal_distance(self, R_HO: np.ndarray, k: np.ndarray) -> np.ndarray:
        """Angles [rad] from the orientations R_HO (len(k), 3, 3) to the goals of copies k,
        modulo the objects' symmetry with `success_modulo_symmetry`."""
        if self._groups is None:
            return rotation_distance(R_HO, self._R_HG[k])
        from drake_dex.perception.symmetry import rotation_distances_modulo_symmetry

        k = np.asarray(k)
        distances = np.zeros(len(k))
        # One batched call per object among copies k (copies of one object share a group).
        for copy_object in {id(self._copies[i]): self._copies[i] for i in k}.values():
            rows = np.flatnonzero([self._copies[i] is copy_object for i in k])
            distances[rows] = rotation_distances_modulo_symmetry(
                R_HO[rows], self._R_HG[k[rows]], self._groups[k[rows[0]]]
            )
        return distances

    def _observe(self, X_HO: np.ndarray, V_HO: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        X_hat = pose_matrices(self._pose_hat)
        X_seen = np.where(self._use_true_pose[:, None, None], X_HO, X_hat)
        sigma = np.where(self._use_true_pose[:, None], 0.0, self._sigma)
        policy = policy_observation(self._z, X_seen, self._R_HG, sigma, self._encode(X_seen))
        return policy, critic_observation(policy, X_HO, self._R_HG, V_HO)

    # --- BatchedEnv -----------------------------------------------------------------
    def reset(self, seed: int) -> StepBatch:
        self._reset_seed = int(seed)
        self._root.SetTime(0.0)  # the same seed replays exactly: same time grid
        self._allocate()
        self._reset_copies(np.arange(self.num_envs))
        self._apply_targets()
        self._simulator.Initialize()
        q, X_HO, V_HO = self._read()
        policy, critic = self._observe(X_HO, V_HO)
        zeros = np.zeros(self.num_envs)
        return StepBatch(
            policy,
            critic,
            zeros,
            zeros.copy(),
            zeros.astype(bool),
            zeros.astype(bool),
            self._info_template(),
        )

    def _info_template(self) -> dict[str, np.ndarray]:
        n = self.num_envs
        return {
            k: np.zeros(n)
            for k in (
                "success",
                "drop",
                "reward/rotation",
                "reward/closeness",
                "reward/position",
                "reward/joint",
                "reward/action",
                "reward/drop",
                "info/goal_angle",
                "info/goal_time",
                "info/estimator_rotation_error",
                "info/friction_error",
                "info/trial",
                "info/goal_distance",
            )
        } | {
            "success_evaluated": np.zeros(n, bool),
            "final_critic_obs": np.zeros((n, CRITIC_OBS_DIM), np.float32),
            "final_policy_obs": np.zeros((n, POLICY_OBS_DIM), np.float32),
            "estimator/z": np.zeros((n, 6 * 24), np.float32),
            "estimator/shape": np.zeros((n, 192), np.float32),
            "estimator/pose_before": np.zeros((n, 9), np.float32),
            "estimator/pose_after": np.zeros((n, 9), np.float32),
            "estimator/state_before": np.zeros((n, self.config.estimator.latent_dim), np.float32),
            "estimator/true_pose": np.zeros((n, 9), np.float32),
        }

    def step(self, actions: np.ndarray) -> StepBatch:
        c, w = self.config, self.config.reward
        actions = np.asarray(actions, float)
        if actions.shape != (self.num_envs, NUM_JOINTS) or not np.all(np.isfinite(actions)):
            raise ValueError(
                f"actions must be finite with shape {(self.num_envs, NUM_JOINTS)}; "
                f"got {actions.shape}"
            )
        a = np.clip(actions, -1.0, 1.0)
        self._q_d = np.clip(self._q_d + c.action_scale * a, self._q_lower, self._q_upper)
        self._apply_targets()
        all_k = np.arange(self.num_envs)
        starts = [] if self._tracker is None else [self.copy_state(k) for k in all_k]
        t0 = self._root.get_time()
        for s in range(1, int(round(c.policy_period / c.sensor_period)) + 1):
            self._advance_to(t0 + s * c.sensor_period)
            self._sample(all_k, self._read_q())
        q, X_HO, V_HO = self._read()
        info = self._info_template()

        # Estimator update (inputs recorded for its supervised training).
        X_hat = pose_matrices(self._pose_hat)
        z_flat = self._z.reshape(self.num_envs, -1).astype(np.float32)
        shape_hat = self._encode(X_hat).astype(np.float32)
        info["estimator/z"], info["estimator/shape"] = z_flat, shape_hat
        info["estimator/pose_before"] = self._pose_hat.astype(np.float32)
        info["estimator/state_before"] = self._latent.copy()
        info["estimator/true_pose"] = pose_features(X_HO).astype(np.float32)
        with torch.no_grad():
            self._latent, pose, sigma = self._estimator.step_numpy(
                self._latent, z_flat, shape_hat, self._pose_hat
            )
        self._pose_hat, self._sigma = pose.astype(float), sigma.astype(float)
        if self._tracker is not None:
            measured = self.measured_joint_angles()
            tracked = [self._tracker.update(k, starts[k], self._q_d[k], measured[k]) for k in all_k]
            self._pose_hat = pose_features(np.stack(tracked))
        info["estimator/pose_after"] = self._pose_hat.astype(np.float32)

        # Rewards (true state).
        angle = self._goal_distance(X_HO[:, :3, :3], all_k)
        offset = np.linalg.norm(X_HO[:, :3, 3] - self._p_HO_start, axis=1)
        dropped = offset > c.drop_distance
        terms = {
            "reward/rotation": w.rotation * (self._prev_angle - angle),
            "reward/closeness": w.closeness / (angle + w.closeness_eps),
            "reward/position": -w.position * offset,
            "reward/joint": -w.joint * np.sum((q - self._q_default) ** 2, axis=1),
            "reward/action": -w.action * np.sum(a**2, axis=1),
            "reward/drop": -w.drop * dropped,
        }
        reward_dense = sum(terms.values())
        self._goal_time += c.policy_period
        at_timeout = self._goal_time >= c.goal_timeout
        inside = (angle < c.success_angle) & ~dropped
        entered = inside & np.isnan(self._first_entry_time)
        self._first_entry_time[entered] = self._goal_time[entered]
        success = inside & at_timeout if c.success_at_timeout else inside
        reward_sparse = w.success * success
        self._prev_angle = angle.copy()  # _new_goal writes into it; info keeps `angle`
        timeout = at_timeout & ~success & ~dropped
        info.update(terms)
        info["success"] = success.astype(float)
        info["success_evaluated"] = success | timeout | dropped
        info["drop"] = dropped.astype(float)
        info["info/goal_angle"] = np.full(self.num_envs, self._max_goal_angle)
        info["info/goal_time"] = self._goal_time.copy()
        info["info/first_entry_time"] = self._first_entry_time.copy()
        info["info/trial"] = self._trial_of_copy.astype(float)
        info["info/goal_distance"] = angle
        info["info/estimator_rotation_error"] = rotation_distance(
            from_6d(self._pose_hat[:, 3:]), X_HO[:, :3, :3]
        )
        info["info/friction_error"] = np.abs(self.friction_estimate() - self._contact[:, 0])
        self._update_curriculum(success[info["success_evaluated"]])

        # New goals after success; episode ends on a drop, a timeout or the last goal.
        self._goals_done += success
        finished = success & (self._goals_done >= c.max_goals)
        terminated = dropped
        truncated = (timeout | finished) & ~terminated
        continuing = np.flatnonzero(success & ~finished)
        if len(continuing):
            self._new_goal(continuing, X_HO[continuing, :3, :3])
        policy, critic = self._observe(X_HO, V_HO)
        info["final_critic_obs"] = critic.copy()
        info["final_policy_obs"] = policy.copy()
        done = np.flatnonzero(terminated | truncated)
        if len(done):
            self._reset_copies(done)
            self._apply_targets()
            q, X_HO, V_HO = self._read()
            policy, critic = self._observe(X_HO, V_HO)
        return StepBatch(
            policy, critic, reward_dense, reward_sparse.astype(float), terminated, truncated, info
        )

    def _update_curriculum(self, outcomes: np.ndarray) -> None:
        cc = self.config.curriculum
        self._recent_success.extend(outcomes.astype(float).tolist())
        if len(self._recent_success) >= cc.window:
            if np.mean(self._recent_success[-cc.window :]) > cc.threshold:
                self._max_goal_angle = min(np.pi, self._max_goal_angle + cc.step)
            self._recent_success = []

    def close(self) -> None:
        pass


def _zero_velocity():
    from pydrake.multibody.math import SpatialVelocity

    return SpatialVelocity(np.zeros(3), np.zeros(3))


def _quaternion_to_matrix(wxyz: np.ndarray) -> np.ndarray:
    w, x, y, z = (wxyz / np.linalg.norm(wxyz, axis=1, keepdims=True)).T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )
