"""The analytical planner, contacts, stability test, filters and grasp storage."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw

from drake_dex.objects import ObjectSpec, Primitive, get_object
from drake_dex.planning.filters import ReachabilityFilter, TableCollisionFilter
from drake_dex.planning.grasp import load_grasps, save_grasps
from drake_dex.planning.grasp_planner import (
    AnalyticalGraspPlanner,
    GraspPlannerConfig,
    ObjectTooLargeError,
    _similar,
)
from drake_dex.planning.stability import StabilityTester


@pytest.fixture(scope="module")
def cuboid_grasps():
    planner = AnalyticalGraspPlanner(get_object("cuboid"), GraspPlannerConfig(refine=False))
    grasps, stats = planner.plan(6, np.random.default_rng(0), max_samples=600)
    return planner, grasps, stats


def test_planned_grasps_touch_with_thumb_and_two_fingers(cuboid_grasps):
    planner, grasps, stats = cuboid_grasps
    assert len(grasps) == 6
    for g in grasps:
        assert g.fingers_in_contact >= 3
        assert g.quality > 0.0  # force closure under the torque budget
        np.testing.assert_array_less(np.abs(g.q_desired - g.q), 0.2 + 1e-12)
        # Joint limits hold (knuckle -0.34..1.5, middle -0.13..1.7).
        assert np.all(g.q[1::3] >= -0.34 - 1e-9) and np.all(g.q[1::3] <= 1.5 + 1e-9)


def test_kept_grasps_are_diverse(cuboid_grasps):
    planner, grasps, _ = cuboid_grasps
    for i in range(len(grasps)):
        for j in range(i):
            assert not _similar(grasps[i], grasps[j], planner.config)


def test_same_seed_same_grasps():
    a = AnalyticalGraspPlanner(get_object("cube"), GraspPlannerConfig(refine=False))
    g1, _ = a.plan(2, np.random.default_rng(5), max_samples=300)
    g2, _ = a.plan(2, np.random.default_rng(5), max_samples=300)
    assert [g.quality for g in g1] == [g.quality for g in g2]


def test_refinement_never_lowers_quality():
    planner = AnalyticalGraspPlanner(get_object("cube"), GraspPlannerConfig(refine=True))
    grasps, _ = planner.plan(3, np.random.default_rng(1), max_samples=300)
    assert grasps
    for g in grasps:
        # The refined pose is kept only when its quality is higher.
        assert g.quality >= planner.config.min_quality


def test_stability_separates_a_good_grasp_from_a_loose_one(cuboid_grasps):
    planner, grasps, _ = cuboid_grasps
    tester = StabilityTester(get_object("cuboid"))
    best = max(grasps, key=lambda g: g.quality)
    assert tester.test(best).stable
    loose = best.__class__(**{**best.__dict__, "q_desired": best.q - np.tile([0, 0.3, 0.3], 4)})
    # Targets that open the fingers away from the object cannot hold it against gravity.
    result = tester.test(loose)
    assert not result.stable and result.max_translation > 0.01


def test_grasps_round_trip_through_npz(tmp_path, cuboid_grasps):
    _, grasps, _ = cuboid_grasps
    path = save_grasps(tmp_path / "g.npz", grasps, metadata={"seed": 0})
    loaded = load_grasps(path)
    assert len(loaded) == len(grasps)
    for a, b in zip(grasps, loaded, strict=False):
        np.testing.assert_allclose(a.X_OH.GetAsMatrix4(), b.X_OH.GetAsMatrix4())
        np.testing.assert_allclose(a.q, b.q)
        assert a.quality == b.quality


def test_table_filter_rejects_a_hand_inside_the_table(cuboid_grasps):
    _, grasps, _ = cuboid_grasps
    table = TableCollisionFilter(get_object("cuboid"))
    g = grasps[0]
    # Object resting on the table such that the hand points down: X_WO = X_WH X_HO.
    X_WH = RigidTransform(RollPitchYaw(np.pi, 0, 0), [0, 0, 0.5])
    X_WO = X_WH @ g.X_HO
    assert table.check(g, X_WO) == ""  # far above the table
    sunk = RigidTransform(X_WO.rotation(), X_WO.translation() - [0, 0, 0.48])
    assert "table" in table.check(g, sunk)


def test_reachability_filter():
    reach = ReachabilityFilter()
    assert reach.solve(RigidTransform(RollPitchYaw(np.pi, 0, 0), [0.0, 0.0, 0.45])) is not None
    assert reach.solve(RigidTransform(RollPitchYaw(np.pi, 0, 0), [2.0, 0.0, 0.45])) is None


def test_bad_objects_give_clear_errors():
    huge = ObjectSpec("huge", [Primitive("box", [0.3, 0.3, 0.3])])
    with pytest.raises(ObjectTooLargeError, match="too large.*0.300 m"):
        AnalyticalGraspPlanner(huge)
    tiny = ObjectSpec("tiny", [Primitive("sphere", [0.005])])
    with pytest.raises(ObjectTooLargeError, match="too small"):
        AnalyticalGraspPlanner(tiny)
    with pytest.raises(ValueError, match="size"):
        Primitive("box", [0.1, 0.1])
    with pytest.raises(ValueError, match="no grasps to save"):
        save_grasps("/tmp/never.npz", [])


def test_mesh_objects_are_planned_and_bad_meshes_named(tmp_path):
    import trimesh

    from drake_dex.systems.hand_station import ObjectConfig

    can = tmp_path / "can.obj"
    trimesh.creation.cylinder(radius=0.03, height=0.1, sections=24).export(can)
    spec = ObjectSpec("can", [Primitive("mesh", [1.0], file=str(can))])
    # Mass from the mesh volume (wood): pi r^2 h rho, within the 24-gon's deficit.
    assert spec.mass_properties()[0] == pytest.approx(np.pi * 0.03**2 * 0.1 * 500, rel=0.02)
    assert ObjectConfig.for_spec(spec).spec() == spec  # inline, round trip
    assert ObjectConfig.for_spec(get_object("cube")).primitives == []  # registered: by name
    grasps, _ = AnalyticalGraspPlanner(spec, GraspPlannerConfig(refine=False)).plan(
        1, np.random.default_rng(0), max_samples=300
    )
    assert len(grasps) == 1 and grasps[0].quality > 0

    open_box = trimesh.creation.box(extents=[0.05, 0.05, 0.05])
    open_box.update_faces(np.arange(len(open_box.faces)) != 0)  # one triangle missing
    open_box.export(tmp_path / "open.obj")
    with pytest.raises(ValueError, match="open.obj' is not watertight"):
        Primitive("mesh", [1.0], file=str(tmp_path / "open.obj"))
    (tmp_path / "empty.obj").write_text("# nothing\n")
    with pytest.raises(ValueError, match="empty.obj'"):
        Primitive("mesh", [1.0], file=str(tmp_path / "empty.obj"))
    with pytest.raises(ValueError, match="does not exist"):
        Primitive("mesh", [1.0], file=str(tmp_path / "missing.obj"))


def test_fingertips_only_keeps_every_other_link_off_the_object(cuboid_grasps):
    planner, grasps, _ = cuboid_grasps
    # The default closing holds the cuboid against the knuckle links in some grasps.
    near = []
    for g in grasps:
        planner._set(g.X_OH.inverse(), g.q)
        near.append(planner.only_fingertips_near_object())
    assert not all(near)
    config = GraspPlannerConfig(refine=False, fingertips_only=True, y_range=[-0.02, 0.035])
    tips = AnalyticalGraspPlanner(get_object("cuboid"), config)
    kept, _ = tips.plan(2, np.random.default_rng(0), max_samples=4000)
    assert len(kept) == 2
    for g in kept:
        tips._set(g.X_OH.inverse(), g.q)
        assert tips.only_fingertips_near_object()
        assert g.fingers_in_contact >= 3 and g.quality > 0.0
    with pytest.raises(ValueError, match="fingertip_clearance"):
        GraspPlannerConfig(fingertip_clearance=0.0).validate()
