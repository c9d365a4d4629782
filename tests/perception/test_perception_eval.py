"""Smoke run of the perception evaluation command and its scenario file."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from drake_dex.perception.evaluation import (
    PerceptionEvalConfig,
    load_perception_eval_config,
    perception_eval_command,
    sample_resting_pose,
)

SCENARIO = Path(__file__).parents[2] / "sims" / "perception_eval.yaml"


def test_scenario_file_spells_out_the_defaults():
    assert load_perception_eval_config(SCENARIO) == PerceptionEvalConfig()


def test_resting_pose_is_on_the_table_and_seeded():
    # A stable pose of the 6 cm cube rests on a face: its centre is 3 cm above the table.
    X_WO = sample_resting_pose("cube", np.random.default_rng(1))
    assert X_WO.translation()[2] == pytest.approx(0.03, abs=1e-6)
    again = sample_resting_pose("cube", np.random.default_rng(1))
    np.testing.assert_array_equal(X_WO.GetAsMatrix4(), again.GetAsMatrix4())


def test_perception_eval_command_writes_json_csv_png(tmp_path):
    json_path = tmp_path / "summary.json"
    summary = perception_eval_command(["cube"], 2, 0, json_path, tmp_path, progress=False)
    assert json.loads(json_path.read_text())["trials"] == 2 == summary["trials"]
    assert summary["within_0_3_rad"] == 1.0
    assert summary["median_translation_err_m"] < 0.005
    rows = list(csv.DictReader((tmp_path / "perception_eval_trials.csv").open()))
    assert [row["object"] for row in rows] == ["cube", "cube"]
    assert (tmp_path / "perception_eval.png").read_bytes().startswith(b"\x89PNG")
    with pytest.raises(ValueError, match="known objects"):
        perception_eval_command(["cubiod"], 1, 0, None, tmp_path, progress=False)
