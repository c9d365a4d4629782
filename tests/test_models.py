"""The shipped models: they parse strictly, match their generators, and have real inertia."""

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from drake_dex.assets import ARM_URL, HAND_URL, TABLE_URL, ConfigureParser, models_dir, object_url
from drake_dex.modelgen.hand import actuated_joint_names
from drake_dex.modelgen.write_all import generated_files
from drake_dex.objects import OBJECTS, evaluation_object_names, get_object, random_primitive_object


def _strict_parser(plant: MultibodyPlant) -> Parser:
    parser = Parser(plant)
    parser.SetStrictParsing()  # warnings become errors
    ConfigureParser(parser)
    return parser


@pytest.mark.parametrize("url", [HAND_URL, ARM_URL, TABLE_URL] + [object_url(n) for n in OBJECTS])
def test_models_parse_without_warnings(url):
    plant = MultibodyPlant(0.01)
    _strict_parser(plant).AddModels(url=url)
    plant.Finalize()


def test_shipped_files_match_generators():
    # A hand edit of a generated file would silently diverge from the code that documents it.
    for relative, text in generated_files().items():
        assert (models_dir() / relative).read_text() == text, relative


def test_hand_has_12_actuated_joints_4_couplers_and_nonzero_inertias():
    plant = MultibodyPlant(0.01)
    (hand,) = _strict_parser(plant).AddModels(url=HAND_URL)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("hand_base"))
    plant.Finalize()
    assert plant.num_actuated_dofs() == 12
    assert plant.num_constraints() == 4  # the distal-middle couplers
    names = [
        plant.get_joint_actuator(i).joint().name() for i in plant.GetJointActuatorIndices(hand)
    ]
    assert names == actuated_joint_names()
    context = plant.CreateDefaultContext()
    # The listed masses: palm 1.0 kg, 4 x (0.1 + 0.1 + 0.075 + 0.025) kg.
    assert plant.CalcTotalMass(context) == pytest.approx(2.2)
    for body_index in plant.GetBodyIndices(hand):
        body = plant.get_body(body_index)
        I = body.CalcSpatialInertiaInBodyFrame(context).CalcRotationalInertia().CopyToFullMatrix3()
        assert np.all(np.linalg.eigvalsh(I) > 1e-8), body.name()


def test_arm_has_iiwa14_joint_limits():
    plant = MultibodyPlant(0.01)
    _strict_parser(plant).AddModels(url=ARM_URL)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("iiwa_link_0"))
    plant.Finalize()
    assert plant.num_actuated_dofs() == 7
    upper = plant.GetPositionUpperLimits()
    np.testing.assert_allclose(np.degrees(upper), [170, 120, 170, 120, 170, 120, 175], atol=0.05)


def test_cuboid_is_4x8x20_cm_of_wood():
    spec = get_object("cuboid")
    mass, p_OScm, _ = spec.mass_properties()
    # 0.04 * 0.08 * 0.20 m^3 at 500 kg/m^3.
    assert mass == pytest.approx(0.32, rel=1e-6)
    np.testing.assert_allclose(spec.mesh().extents, [0.04, 0.08, 0.20], atol=1e-9)
    np.testing.assert_allclose(p_OScm, 0, atol=1e-9)


def test_evaluation_set_has_13_watertight_objects():
    names = evaluation_object_names()
    assert len(names) == 13
    for name in names:
        mesh = get_object(name).mesh()
        assert mesh.is_watertight, name
        assert 0.03 < max(mesh.extents) < 0.2, name


def test_unknown_object_error_lists_known_objects():
    with pytest.raises(ValueError, match="'cubiod' not found; known objects: cuboid"):
        get_object("cubiod")


def test_random_primitives_are_seeded_and_valid():
    a = random_primitive_object(np.random.default_rng(3))
    b = random_primitive_object(np.random.default_rng(3))
    assert a == b
    plant = MultibodyPlant(0.01)
    Parser(plant).AddModelsFromString(a.sdf(), "sdf")
    plant.Finalize()
    assert plant.num_bodies() == 2


def test_missing_model_file_is_named(tmp_path):
    plant = MultibodyPlant(0.01)
    parser = _strict_parser(plant)
    with pytest.raises(Exception, match="missing_hand.urdf"):
        parser.AddModels(url="package://drake_dex/hand/missing_hand.urdf")
    with pytest.raises(ValueError, match="'nope' not found"):
        object_url("nope")
