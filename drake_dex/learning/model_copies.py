"""The copies of a model env (a sampling planner's rollouts, a tracker's particles) in
plants of a few copies each.

SAP solves one plant's contact problem as a whole: its Newton iterations go on until the
slowest copy has converged, and each iteration works on every copy. 64 copies of the hand
and the cuboid in one plant step about 1.7x slower than the same 64 in 16 plants of 4
(`drake-dex bench model`); below 4 a plant, the per-plant overhead wins again.
`ModelCopies` gives the physics interface a model env's users need (`simulate`,
`set_copy_state`, `copy_state`, `plant_state`, `joint_targets`) over such plants: copy j is
copy j mod c of plant j // c. The copies' motions agree with one plant's to the solver's
tolerance (about 1e-5 m or rad over a step), not bit for bit.
"""

from dataclasses import replace

import numpy as np

from drake_dex.learning.inhand_env import CopyState, InHandEnv, InHandEnvConfig
from drake_dex.observation import NUM_JOINTS

__all__ = ["COPIES_PER_PLANT", "ModelCopies"]

COPIES_PER_PLANT = 4
"""Copies a plant that step fastest (`drake-dex bench model`: 4 and 8 alike, 2 and 64 slower)."""


class ModelCopies:
    """`config.num_copies` copies of an env's physics in plants of `copies_per_plant` (the
    last plant takes what is left)."""

    def __init__(self, config: InHandEnvConfig, copies_per_plant: int = COPIES_PER_PLANT):
        if copies_per_plant < 1:
            raise ValueError(f"copies_per_plant={copies_per_plant} must be >= 1")
        n = config.num_copies
        self.config = config
        self.num_envs = n
        self._copies_per_plant = copies_per_plant
        starts = range(0, n, copies_per_plant)
        self._slices = [slice(a, min(a + copies_per_plant, n)) for a in starts]
        self._plants = [
            InHandEnv(replace(config, num_copies=s.stop - s.start)) for s in self._slices
        ]
        self._blown = np.zeros(n, bool)  # copies whose plant refused to step, until set again

    @property
    def num_plants(self) -> int:
        """How many plants the copies live in."""
        return len(self._plants)

    def reset(self, seed: int) -> None:
        """Resets every plant's copies (each draws its own grasps and physics with `seed`)."""
        for plant in self._plants:
            plant.reset(seed=seed)
        self._blown[:] = False

    def copy_state(self, j: int) -> CopyState:
        """Copy j's physical state (`InHandEnv.copy_state`)."""
        plant, i = self._locate(j)
        return plant.copy_state(i)

    def set_copy_state(self, j: int, state: CopyState) -> None:
        """Puts copy j in `state` (`InHandEnv.set_copy_state`)."""
        plant, i = self._locate(j)
        plant.set_copy_state(i, state)
        self._blown[j] = False

    def simulate(
        self, q_desired: np.ndarray, duration: float, copies: int | None = None
    ) -> np.ndarray:
        """The first `copies` copies' targets (default: all) set to `q_desired` (copies, 12)
        and the plants that hold them advanced by `duration` [s] (the others are not stepped:
        plants are independent); returns their X_HO (copies, 4, 4). A plant whose state
        became non-finite gives NaN for its copies (`InHandEnv.simulate`), here and in
        `plant_state`, until each is set again; the other plants' copies go on."""
        n = self.num_envs if copies is None else copies
        if not 1 <= n <= self.num_envs:
            raise ValueError(f"copies={copies} must be in 1..{self.num_envs} (the model copies)")
        q_desired = np.asarray(q_desired, float)
        if q_desired.shape != (n, NUM_JOINTS):
            raise ValueError(f"q_desired must have shape {(n, NUM_JOINTS)}; got {q_desired.shape}")
        X_HO = np.empty((n, 4, 4))
        for plant, held in zip(self._plants, self._slices, strict=True):
            if held.start >= n:
                break
            mine = slice(held.start, min(held.stop, n))
            targets = plant.joint_targets()  # the plant's copies beyond n keep their targets
            targets[: mine.stop - mine.start] = q_desired[mine]
            X_HO_plant = plant.simulate(targets, duration)
            if np.isnan(X_HO_plant).all():
                self._blown[held] = True
            X_HO[mine] = X_HO_plant[: mine.stop - mine.start]
        X_HO[self._blown[:n]] = np.nan
        return X_HO

    def plant_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every copy's joint angles q (N, 12), object pose X_HO (N, 4, 4) and velocity
        V_HO (N, 6) in H (`InHandEnv.plant_state`)."""
        states = [plant.plant_state() for plant in self._plants]
        q, X_HO, V_HO = (np.concatenate(parts) for parts in zip(*states, strict=True))
        q[self._blown], X_HO[self._blown], V_HO[self._blown] = np.nan, np.nan, np.nan
        return q, X_HO, V_HO

    def joint_targets(self) -> np.ndarray:
        """(N, 12) the joint targets, as clipped to the joint limits."""
        return np.concatenate([plant.joint_targets() for plant in self._plants])

    def _locate(self, j: int) -> tuple[InHandEnv, int]:
        if not 0 <= j < self.num_envs:
            raise IndexError(f"copy {j} is not one of the {self.num_envs} model copies")
        return self._plants[j // self._copies_per_plant], j % self._copies_per_plant
