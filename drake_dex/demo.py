"""`drake-dex demo`: the palm-down hand grasps and holds the default cuboid.

Writes, under the output folder: `replay.html` (standalone Meshcat replay),
`contact_forces.png` and `contact_forces.csv` (per link normal/tangential force and
friction-cone use), and `summary.json` (drift, force balance, real-time factor).
"""

from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat

from drake_dex.hold import HoldScenario, run_hold
from drake_dex.io import write_json, write_text
from drake_dex.systems.contact_forces import plot_contact_forces, write_csv

GRAVITY = 9.81


def force_balance(result, settle_s: float = 1.0) -> dict:
    """Mean net contact force on the object after settling (at most half the run), against
    its weight m g."""
    settle_s = min(settle_s, 0.5 * result.simulated_s)
    late = [w for t, w in result.net_wrenches if t >= settle_s]
    if not late:
        raise ValueError(f"no contact wrench logged after {settle_s} s")
    f_mean = np.mean([w[3:] for w in late], axis=0)
    weight = result.object_mass * GRAVITY
    return {
        "net_contact_force_N": f_mean.tolist(),
        "weight_N": weight,
        "vertical_balance_rel_err": float(abs(f_mean[2] - weight) / weight),
        "max_cone_use": max(
            (c.cone_use for c in result.contacts if c.time >= settle_s), default=0.0
        ),
    }


def run_demo(out_dir: Path, scenario: HoldScenario, meshcat: Meshcat | None = None) -> dict:
    """Runs the hold with a Meshcat recording and writes the demo's files; returns the summary."""
    out_dir = Path(out_dir)
    meshcat = meshcat or Meshcat()
    result = run_hold(scenario, meshcat=meshcat)
    write_text(out_dir / "replay.html", meshcat.StaticHtml())
    write_csv(result.contacts, out_dir / "contact_forces.csv")
    plot_contact_forces(
        result.contacts,
        result.net_wrenches,
        out_dir / "contact_forces.png",
        weight=result.object_mass * GRAVITY,
    )
    summary = {
        "object": scenario.station.objects[0].name,
        **result.summary(),
        **force_balance(result),
    }
    write_json(out_dir / "summary.json", summary)
    return summary
