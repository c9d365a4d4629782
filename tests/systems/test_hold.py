"""The scripted palm-down hold of the cuboid: it holds, and the forces balance the weight."""

import numpy as np
import pytest

from drake_dex.demo import force_balance
from drake_dex.hold import HoldScenario, run_hold


@pytest.fixture(scope="module")
def hold():
    return run_hold(HoldScenario(duration=5.0))


def test_closing_grasp_holds_the_cuboid_for_5_s(hold):
    assert hold.fingers_in_contact == 4
    assert hold.simulated_s == pytest.approx(5.0)
    # Gravity acts on the object (m = 0.32 kg): only the grasp keeps it from falling.
    assert hold.object_mass == pytest.approx(0.32)
    assert hold.drift_m < 0.01


def test_static_hold_forces_balance_weight_inside_friction_cones(hold):
    balance = force_balance(hold, settle_s=1.0)
    # A static object needs the contact forces to cancel m g exactly (no other force).
    assert balance["vertical_balance_rel_err"] < 0.05
    np.testing.assert_allclose(
        balance["net_contact_force_N"][:2], 0.0, atol=0.05 * balance["weight_N"]
    )
    # Coulomb friction: no contact force leaves its cone.
    assert balance["max_cone_use"] <= 1.0 + 1e-6
    assert len({c.link for c in hold.contacts}) >= 4


def test_contact_points_lie_on_the_cuboid_surface(hold):
    half = np.array([0.02, 0.04, 0.10])
    for c in hold.contacts[-50:]:
        p = np.abs(np.asarray(c.p_OC))
        # Inside (or within the penetration depth of) the box, and on one of its faces.
        assert np.all(p <= half + 2e-3)
        assert np.min(half - p) < 2e-3
