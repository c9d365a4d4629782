"""An agent's candidate grasps: its own set for its object, the named set for the others."""

from drake_dex.assets import models_dir
from drake_dex.learning.agent import InHandAgent


def test_an_agent_trained_on_fingertip_grasps_is_evaluated_on_them():
    agent = InHandAgent.load("cuboid")
    grasps = models_dir() / "grasps"
    assert agent.grasp_file("cuboid") == grasps / "cuboid.npz"
    agent.config.env.grasps = str(grasps / "cuboid_fingertips.npz")
    assert agent.grasp_file("cuboid") == grasps / "cuboid_fingertips.npz"
    assert agent.grasp_file("cube") == grasps / "cube.npz"


def test_a_relative_models_path_loads_from_any_working_directory(tmp_path, monkeypatch):
    agent = InHandAgent.load("cuboid")
    agent.config.env.grasps = "models/grasps/cuboid_fingertips.npz"
    monkeypatch.chdir(tmp_path)
    assert agent.grasp_file("cuboid") == models_dir() / "grasps" / "cuboid_fingertips.npz"
