"""Contact-force analysis: per hand link, the forces on the object and their friction-cone use.

`analyze_contacts` turns Drake's ContactResults (point contact) into one `LinkContact` per
contact between a hand link and the object: normal and tangential force, friction-cone use
|f_t| / (mu f_n), and the contact point in the object frame; `net_object_wrench` sums them.
`ContactForceLogger` records these over a simulation; `write_csv` and `plot_contact_forces`
save them.
"""

import csv
from dataclasses import asdict, dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from pydrake.multibody.plant import ContactResults, MultibodyPlant  # noqa: E402
from pydrake.multibody.tree import BodyIndex  # noqa: E402
from pydrake.systems.framework import Context, EventStatus, LeafSystem  # noqa: E402

from drake_dex.io import atomic_write, write_png  # noqa: E402


@dataclass
class LinkContact:
    """One contact of a hand link with the object, forces as applied to the object."""

    time: float  # [s]
    link: str  # hand body name, e.g. "f1_distal" or "hand_base" (palm)
    normal_force: float  # [N] f_n >= 0, pushing into the object
    tangential_force: float  # [N] |f_t|
    cone_use: float  # |f_t| / (mu f_n); <= 1 inside the friction cone
    p_OC: tuple[float, float, float]  # contact point in the object frame [m]
    f_C_W: tuple[float, float, float]  # force on the object, world frame [N]
    p_WC: tuple[float, float, float]  # contact point, world frame [m]


def analyze_contacts(
    plant: MultibodyPlant,
    plant_context: Context,
    contact_results: ContactResults,
    object_body_index: BodyIndex,
    hand_body_indices: set[BodyIndex],
    friction: float,
) -> list[LinkContact]:
    """The hand-object point contacts of `contact_results` as `LinkContact` records.

    Args:
        plant: The plant that produced the results.
        plant_context: Its context at the same time (for the object pose).
        contact_results: From `plant.get_contact_results_output_port()`.
        object_body_index: The object's body.
        hand_body_indices: Bodies counted as the hand (palm and finger links).
        friction: Combined Coulomb coefficient mu of hand-object contacts.
    """
    if not friction > 0:
        raise ValueError(f"friction={friction} must be positive")
    X_WO = plant.EvalBodyPoseInWorld(plant_context, plant.get_body(object_body_index))
    X_OW = X_WO.inverse()
    time = plant_context.get_time()
    records = []
    for i in range(contact_results.num_point_pair_contacts()):
        info = contact_results.point_pair_contact_info(i)
        a, b = info.bodyA_index(), info.bodyB_index()
        # contact_force() is the force on body B; the normal points from A into... B -> A.
        if b == object_body_index and a in hand_body_indices:
            hand_index, f_O_W = a, np.asarray(info.contact_force())
        elif a == object_body_index and b in hand_body_indices:
            hand_index, f_O_W = b, -np.asarray(info.contact_force())
        else:
            continue
        # nhat_BA_W points out of B into A; the force on the object pushes out of the hand.
        n_W = np.asarray(info.point_pair().nhat_BA_W)
        n_into_object = -n_W if b == object_body_index else n_W
        f_n = float(f_O_W @ n_into_object)
        f_t = float(np.linalg.norm(f_O_W - f_n * n_into_object))
        p_WC = np.asarray(info.contact_point())
        records.append(
            LinkContact(
                time=time,
                link=plant.get_body(hand_index).name(),
                normal_force=f_n,
                tangential_force=f_t,
                cone_use=f_t / (friction * f_n) if f_n > 1e-9 else 0.0,
                p_OC=tuple(X_OW @ p_WC),
                f_C_W=tuple(f_O_W),
                p_WC=tuple(p_WC),
            )
        )
    return records


def net_object_wrench(records: list[LinkContact], p_WOcm: np.ndarray) -> np.ndarray:
    """Net contact wrench [torque about the object's COM; force] in world, [Nm; N]."""
    wrench = np.zeros(6)
    for r in records:
        f = np.asarray(r.f_C_W)
        wrench[:3] += np.cross(np.asarray(r.p_WC) - p_WOcm, f)
        wrench[3:] += f
    return wrench


class ContactForceLogger(LeafSystem):
    """Records the hand-object contacts at a fixed rate (Publish events; no state).

    Input ports:
        contact_results: the plant's contact results.
        plant_state: the plant state (object pose).
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        object_body_index: BodyIndex,
        hand_body_indices: set[BodyIndex],
        friction: float,
        period: float = 0.01,
    ):
        super().__init__()
        self._plant = plant
        self._plant_context = plant.CreateDefaultContext()
        self._object = object_body_index
        self._hand = set(hand_body_indices)
        self._friction = friction
        self.records: list[LinkContact] = []
        self.net_wrenches: list[tuple[float, np.ndarray]] = []
        self.contact_results_input = self.DeclareAbstractInputPort(
            "contact_results", plant.get_contact_results_output_port().Allocate()
        )
        self.plant_state_input = self.DeclareVectorInputPort(
            "plant_state", plant.num_multibody_states()
        )
        self.DeclarePeriodicPublishEvent(period, 0.0, self._record)

    def _record(self, context: Context) -> EventStatus:
        self._plant.SetPositionsAndVelocities(
            self._plant_context, self.plant_state_input.Eval(context)
        )
        self._plant_context.SetTime(context.get_time())
        results = self.contact_results_input.Eval(context)
        records = analyze_contacts(
            self._plant, self._plant_context, results, self._object, self._hand, self._friction
        )
        self.records.extend(records)
        body = self._plant.get_body(self._object)
        X_WO = self._plant.EvalBodyPoseInWorld(self._plant_context, body)
        p_WOcm = X_WO @ body.CalcCenterOfMassInBodyFrame(self._plant_context)
        self.net_wrenches.append((context.get_time(), net_object_wrench(records, p_WOcm)))
        return EventStatus.Succeeded()

    def clear(self) -> None:
        self.records.clear()
        self.net_wrenches.clear()


def write_csv(records: list[LinkContact], path: Path) -> None:
    """Writes the contact records to CSV atomically (one row per contact and time)."""
    fields = list(LinkContact.__dataclass_fields__)

    def write(f):
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        for r in records:
            w.writerow(
                {
                    k: (" ".join(f"{x:.6g}" for x in v) if isinstance(v, tuple) else v)
                    for k, v in asdict(r).items()
                }
            )

    atomic_write(path, write)


def plot_contact_forces(
    records: list[LinkContact],
    net_wrenches: list[tuple[float, np.ndarray]],
    path: Path,
    weight: float | None = None,
) -> None:
    """PNG: normal force and cone use per link over time, and the net vertical force."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    links = sorted({r.link for r in records})
    for link in links:
        rs = [r for r in records if r.link == link]
        t = [r.time for r in rs]
        axes[0].plot(t, [r.normal_force for r in rs], ".", ms=2, label=link)
        axes[1].plot(t, [r.cone_use for r in rs], ".", ms=2, label=link)
    axes[0].set_ylabel("normal force [N]")
    axes[0].legend(fontsize=7, ncol=4)
    axes[1].axhline(1.0, color="k", lw=0.8, ls="--")
    axes[1].set_ylabel("friction-cone use |f_t|/(mu f_n)")
    if net_wrenches:
        t = [w[0] for w in net_wrenches]
        axes[2].plot(t, [w[1][5] for w in net_wrenches], label="net contact force z")
        if weight is not None:
            axes[2].axhline(weight, color="k", lw=0.8, ls="--", label="m g")
    axes[2].set_ylabel("force on object [N]")
    axes[2].set_xlabel("time [s]")
    axes[2].legend(fontsize=8)
    fig.tight_layout()
    write_png(path, fig, dpi=110)
