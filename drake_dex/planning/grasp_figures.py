"""Pictures of grasps: a PNG grid like the paper's Fig. 2 and a Meshcat HTML view."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import trimesh  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402
from pydrake.geometry import Box, Capsule, Meshcat, Sphere  # noqa: E402
from pydrake.systems.framework import DiagramBuilder  # noqa: E402

from drake_dex.io import write_png, write_text  # noqa: E402
from drake_dex.objects import ObjectSpec  # noqa: E402
from drake_dex.planning.closing import set_hand_positions, set_object_pose  # noqa: E402
from drake_dex.planning.grasp import Grasp  # noqa: E402
from drake_dex.systems.hand_station import (  # noqa: E402
    HandStationConfig,
    MakeHandStation,
    ObjectConfig,
)


def _shape_mesh(shape) -> trimesh.Trimesh | None:
    if isinstance(shape, Capsule):
        return trimesh.creation.capsule(radius=shape.radius(), height=shape.length(), count=[8, 8])
    if isinstance(shape, Sphere):
        return trimesh.creation.icosphere(subdivisions=1, radius=shape.radius())
    if isinstance(shape, Box):
        return trimesh.creation.box(extents=[shape.width(), shape.depth(), shape.height()])
    return None


def plot_grasps(spec: ObjectSpec, grasps: list[Grasp], path: Path, columns: int = 4) -> Path:
    """A grid of grasps (hand geometry and object, hand pointing down) titled by quality."""
    if not grasps:
        raise ValueError("no grasps to plot")
    station, h = MakeHandStation(HandStationConfig(objects=[ObjectConfig.for_spec(spec)]))
    context = station.CreateDefaultContext()
    plant_context = h.plant.GetMyMutableContextFromRoot(context)
    X_WH = h.plant.EvalBodyPoseInWorld(plant_context, h.plant.GetBodyByName("hand_base", h.hand))
    object_mesh = spec.mesh()
    rows = int(np.ceil(len(grasps) / columns))
    fig = plt.figure(figsize=(3.2 * columns, 3.4 * rows))
    for i, grasp in enumerate(grasps):
        set_object_pose(h.plant, plant_context, h.object_bodies[0], X_WH @ grasp.X_HO)
        set_hand_positions(h.plant, plant_context, h.hand, grasp.q)
        query = h.scene_graph.get_query_output_port().Eval(
            h.scene_graph.GetMyContextFromRoot(context)
        )
        inspector = query.inspector()
        ax = fig.add_subplot(rows, columns, i + 1, projection="3d")
        for body_index in h.plant.GetBodyIndices(h.hand):
            for gid in h.plant.GetCollisionGeometriesForBody(h.plant.get_body(body_index)):
                mesh = _shape_mesh(inspector.GetShape(gid))
                if mesh is None:
                    continue
                mesh.apply_transform(query.GetPoseInWorld(gid).GetAsMatrix4())
                ax.add_collection3d(
                    Poly3DCollection(mesh.triangles, color=(0.6, 0.6, 0.65, 0.35), lw=0)
                )
        mesh = object_mesh.copy()
        mesh.apply_transform((X_WH @ grasp.X_HO).GetAsMatrix4())
        ax.add_collection3d(Poly3DCollection(mesh.triangles, color=(0.85, 0.65, 0.3, 0.9), lw=0))
        center = mesh.centroid
        ax.set_xlim(center[0] - 0.12, center[0] + 0.12)
        ax.set_ylim(center[1] - 0.12, center[1] + 0.12)
        ax.set_zlim(center[2] - 0.1, center[2] + 0.14)
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=15, azim=-60 + 25 * i)
        ax.set_axis_off()
        stable = "" if grasp.stable is None else (" stable" if grasp.stable else " unstable")
        ax.set_title(f"quality {grasp.quality:.2f} N{stable}", fontsize=9)
    fig.suptitle(f"candidate grasps of {spec.name} (torque-budget epsilon quality)")
    fig.tight_layout()
    return write_png(path, fig)


def grasps_meshcat_html(
    spec: ObjectSpec, grasps: list[Grasp], path: Path, seconds_each: float = 1.0
) -> Path:
    """A standalone Meshcat replay stepping through the grasps, one per `seconds_each`."""
    from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams, Role

    meshcat = Meshcat()
    builder = DiagramBuilder()
    from drake_dex.systems.hand_station import add_hand_station_to_builder

    h = add_hand_station_to_builder(
        builder, HandStationConfig(objects=[ObjectConfig.for_spec(spec)])
    )
    visualizer = MeshcatVisualizer.AddToBuilder(
        builder, h.scene_graph, meshcat, MeshcatVisualizerParams(role=Role.kIllustration)
    )
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = h.plant.GetMyMutableContextFromRoot(context)
    X_WH = h.plant.EvalBodyPoseInWorld(plant_context, h.plant.GetBodyByName("hand_base", h.hand))
    recording = visualizer.StartRecording(False)
    del recording
    for i, grasp in enumerate(grasps):
        context.SetTime(i * seconds_each)
        set_object_pose(h.plant, plant_context, h.object_bodies[0], X_WH @ grasp.X_HO)
        set_hand_positions(h.plant, plant_context, h.hand, grasp.q)
        visualizer.ForcedPublish(visualizer.GetMyContextFromRoot(context))
    visualizer.StopRecording()
    visualizer.PublishRecording()
    return write_text(path, meshcat.StaticHtml())
