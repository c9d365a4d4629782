"""The deployed agent systems run inside a Diagram with the HandStation."""

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_dex.assets import models_dir
from drake_dex.learning.agent import InHandAgent
from drake_dex.objects import get_object
from drake_dex.observation import ShapeEncoder
from drake_dex.planning.closing import set_hand_positions, set_object_pose
from drake_dex.planning.grasp import load_grasps
from drake_dex.systems.hand_station import HandStationConfig, MakeHandStation
from drake_dex.systems.policy import PolicySystem, TactilePoseEstimator


def run_on_station(agent: InHandAgent, stop_angle: float = 0.0, duration: float = 0.3):
    """The estimator and policy wired to the station from the first stable cuboid grasp, the
    goal R_HG a 1 rad turn about x, simulated for `duration` [s]; (policy, its context,
    estimator, the root context, grasp)."""
    encoder = ShapeEncoder(get_object("cuboid"), num_surface_points=2000)
    station, h = MakeHandStation(HandStationConfig())
    builder = DiagramBuilder()
    builder.AddNamedSystem("station", station)
    estimator = builder.AddNamedSystem("tactile_estimator", TactilePoseEstimator(agent, encoder))
    policy = builder.AddNamedSystem("policy", PolicySystem(agent, encoder, stop_angle=stop_angle))
    builder.Connect(station.GetOutputPort("hand_history"), estimator.hand_history_input)
    builder.Connect(station.GetOutputPort("hand_history"), policy.hand_history_input)
    builder.Connect(estimator.X_HO_estimate_output, policy.X_HO_estimate_input)
    builder.Connect(estimator.sigma_output, policy.sigma_input)
    builder.Connect(policy.q_desired_output, station.GetInputPort("hand_q_desired"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    grasp = load_grasps(models_dir() / "grasps" / "cuboid.npz", stable_only=True)[0]
    plant_context = h.plant.GetMyMutableContextFromRoot(context)
    X_WH = h.plant.EvalBodyPoseInWorld(plant_context, h.plant.GetBodyByName("hand_base", h.hand))
    set_object_pose(h.plant, plant_context, h.object_bodies[0], X_WH @ grasp.X_HO)
    set_hand_positions(h.plant, plant_context, h.hand, grasp.q)
    h.sensor.initialize(h.sensor.GetMyMutableContextFromRoot(context), grasp.q, grasp.q_desired)
    estimator.initialize(estimator.GetMyMutableContextFromRoot(context), grasp.X_HO)
    policy_context = policy.GetMyMutableContextFromRoot(context)
    policy.initialize(policy_context, grasp.q_desired)
    policy.R_HG_input.FixValue(policy_context, RotationMatrix.MakeXRotation(1.0))
    simulator.AdvanceTo(duration)
    return policy, policy_context, estimator, context, grasp


def test_estimator_and_policy_close_the_loop_on_the_station(tiny_agent):
    policy, policy_context, estimator, context, grasp = run_on_station(InHandAgent.load(tiny_agent))
    q_d = policy.q_desired_output.Eval(policy_context)
    assert np.all(np.isfinite(q_d)) and not np.allclose(q_d, grasp.q_desired)  # the policy acted
    X_hat = estimator.X_HO_estimate_output.Eval(estimator.GetMyContextFromRoot(context))
    assert np.all(np.isfinite(X_hat.GetAsMatrix4()))
    assert policy.observation(policy_context).shape == (1, 353)
    assert isinstance(X_hat, RigidTransform)


def test_a_policy_stopped_at_the_goal_holds_the_grasps_targets(tiny_agent):
    # Stopped everywhere (every estimate lies within pi of the goal): the targets never move.
    policy, policy_context, *_, grasp = run_on_station(InHandAgent.load(tiny_agent), np.pi - 1e-9)
    np.testing.assert_array_equal(policy.q_desired_output.Eval(policy_context), grasp.q_desired)
