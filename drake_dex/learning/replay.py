"""Meshcat HTML replays of in-hand trials (`drake-dex inhand trace --replay`).

`TrialReplay.record(env, running)`, called after the env's reset and after every policy
step, keeps every copy's hand and object positions, its goal and its tactile estimate; a
copy whose trial has ended (the env has already reset it into a new episode) stays as it
was at its last recorded step. `html()` plays them back in a plant built like the env's
(`add_hand_object_copies`, so the position vectors match) through a MeshcatVisualizer into
one standalone HTML file: the copies side by side along x in trial order, each object with
a long thin triad at its goal orientation and a short one at the estimated pose.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import (
    Cylinder,
    Meshcat,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    Rgba,
    Role,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import DiagramBuilder

from drake_dex.learning.inhand_env import InHandEnv, add_hand_object_copies

GOAL_TRIAD = {"length": 0.12, "radius": 0.002, "opacity": 0.6}
ESTIMATE_TRIAD = {"length": 0.06, "radius": 0.004, "opacity": 1.0}


def set_triad(meshcat: Meshcat, path: str, length: float, radius: float, opacity: float):
    """Three cylinders at `path` along its x (red), y (green) and z (blue) axes."""
    axes = {
        "x": (RollPitchYaw(0, np.pi / 2, 0), [length / 2, 0, 0], Rgba(1, 0, 0, opacity)),
        "y": (RollPitchYaw(np.pi / 2, 0, 0), [0, length / 2, 0], Rgba(0, 1, 0, opacity)),
        "z": (RollPitchYaw(0, 0, 0), [0, 0, length / 2], Rgba(0, 0, 1, opacity)),
    }
    for name, (rpy, p, color) in axes.items():
        meshcat.SetObject(f"{path}/{name}", Cylinder(radius, length), color)
        meshcat.SetTransform(f"{path}/{name}", RigidTransform(rpy, p))


@dataclass(frozen=True)
class ReplayFrame:
    """The copies at one policy step."""

    time: float  # [s] since the reset
    positions: list[np.ndarray]  # each copy's hand positions, then its object's
    X_WG: np.ndarray  # (N, 4, 4) goal orientations at the objects' positions
    X_WE: np.ndarray  # (N, 4, 4) the tactile estimates


class TrialReplay:
    """Records an env's copies step by step and writes them as a Meshcat replay."""

    def __init__(self) -> None:
        self._env: InHandEnv | None = None
        self.frames: list[ReplayFrame] = []

    def record(self, env: InHandEnv, running: np.ndarray) -> None:
        """Keeps the copies' state now; copies not `running` repeat their last frame."""
        if self._env is None:
            self._env = env
        elif env is not self._env:
            raise ValueError("a TrialReplay records one env")
        plant, context = env.plant, env.plant_context
        positions = [
            np.concatenate([plant.GetPositions(context, hand), plant.GetPositions(context, obj)])
            for hand, obj in zip(env.hand_instances, env.object_instances, strict=True)
        ]
        X_HO, R_HG, _ = env.privileged_state()
        X_HO_hat = env.estimated_state()[0]
        X_HG = X_HO.copy()
        X_HG[:, :3, :3] = R_HG  # the goal orientation, at the object's position
        X_WG, X_WE = env.X_WH @ X_HG, env.X_WH @ X_HO_hat
        if self.frames:
            last = self.frames[-1]
            for k in np.flatnonzero(~np.asarray(running, bool)):
                positions[k] = last.positions[k]
                X_WG[k], X_WE[k] = last.X_WG[k], last.X_WE[k]
        time = len(self.frames) * env.config.policy_period
        self.frames.append(ReplayFrame(time, positions, X_WG, X_WE))

    def html(self, meshcat: Meshcat | None = None) -> str:
        """The recorded frames as a standalone Meshcat HTML page."""
        if self._env is None:
            raise ValueError("nothing recorded: call record(env, running) first")
        env = self._env
        meshcat = meshcat or Meshcat()
        builder = DiagramBuilder()
        plant, scene_graph, hands, objects = add_hand_object_copies(
            builder, env.config, env.object_specs
        )
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat, MeshcatVisualizerParams(role=Role.kIllustration)
        )
        diagram = builder.Build()
        root = diagram.CreateDefaultContext()
        plant_context = plant.GetMyMutableContextFromRoot(root)
        visualizer_context = visualizer.GetMyContextFromRoot(root)
        for k in range(len(hands)):
            set_triad(meshcat, f"goals/{k}", **GOAL_TRIAD)
            set_triad(meshcat, f"estimates/{k}", **ESTIMATE_TRIAD)
        meshcat.StartRecording(
            frames_per_second=1.0 / env.config.policy_period,
            set_visualizations_while_recording=False,
        )
        for frame in self.frames:
            root.SetTime(frame.time)
            for k, (hand, obj) in enumerate(zip(hands, objects, strict=True)):
                num_hand = plant.num_positions(hand)
                plant.SetPositions(plant_context, hand, frame.positions[k][:num_hand])
                plant.SetPositions(plant_context, obj, frame.positions[k][num_hand:])
                meshcat.SetTransform(f"goals/{k}", RigidTransform(frame.X_WG[k]), frame.time)
                meshcat.SetTransform(f"estimates/{k}", RigidTransform(frame.X_WE[k]), frame.time)
            visualizer.ForcedPublish(visualizer_context)
        meshcat.StopRecording()
        meshcat.PublishRecording()
        return meshcat.StaticHtml()
