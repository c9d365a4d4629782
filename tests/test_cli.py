"""Every command gets a tiny smoke run."""

import json

from drake_dex.cli import main


def test_demo_writes_replay_plot_csv_and_summary(tmp_path):
    out = tmp_path / "demo"
    assert (
        main(
            [
                "demo",
                "--out",
                str(out),
                "--overrides",
                "duration: 0.3",
                "--json",
                str(tmp_path / "s.json"),
            ]
        )
        == 0
    )
    for name in ("replay.html", "contact_forces.png", "contact_forces.csv", "summary.json"):
        assert (out / name).stat().st_size > 0, name
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["fingers_in_contact"] == 4


def test_bench_sim_writes_figures(tmp_path):
    path = tmp_path / "bench.json"
    assert main(["bench", "sim", "--duration", "0.2", "--json", str(path)]) == 0
    figures = json.loads(path.read_text())
    assert figures["realtime_factor"] > 0 and figures["time_step"] == 0.01


def test_bad_scenario_is_reported_not_crashed(tmp_path, capsys):
    assert main(["demo", "--scenario", str(tmp_path / "nope.yaml"), "--out", str(tmp_path)]) == 2
    assert "nope.yaml" in capsys.readouterr().err


def test_perception_eval_command(tmp_path):
    path = tmp_path / "p.json"
    assert (
        main(
            [
                "perception",
                "eval",
                "--objects",
                "cuboid",
                "--trials",
                "1",
                "--seed",
                "0",
                "--out",
                str(tmp_path),
                "--json",
                str(path),
            ]
        )
        == 0
    )
    summary = json.loads(path.read_text())
    assert summary["median_translation_err_m"] < 0.01


def test_tracking_settings_without_model_tracking_are_reported(capsys):
    command = ["inhand", "eval", "--agent", "cuboid_dagger_tau_uniform", "--trials", "1"]
    assert main([*command, "--tracking-particles", "8"]) == 2
    assert "--tracking-particles set without --model-tracking" in capsys.readouterr().err
    assert main([*command, "--tracking-position-noise", "0.003"]) == 2
    assert "--tracking-position-noise set without --model-tracking" in capsys.readouterr().err
    jitter = ["--model-tracking", "--tracking-rotation-noise", "-0.1"]
    assert main([*command, *jitter]) == 2
    assert "ModelTrackingConfig.rotation_noise=-0.1 must be >= 0" in capsys.readouterr().err
    spread = ["--model-tracking", "--tracking-start-spread", "-0.001", "0.03"]
    assert main([*command, *spread]) == 2
    assert "ModelTrackingConfig.start_spread=[-0.001, 0.03] must be" in capsys.readouterr().err
    assert main([*command, "--tracking-friction-particles"]) == 2
    assert "--tracking-friction-particles set without --model-tracking" in capsys.readouterr().err
    assert main(["inhand", "train", "--vision-noise", "0", "0"]) == 2
    assert "train does not read --vision-noise:" in capsys.readouterr().err
    assert main([*command, "--contact-approximation", "tamsi"]) == 2
    assert "discrete_contact_approximation 'tamsi' unknown" in capsys.readouterr().err
    assert main(["inhand", "train", "--contact-approximation", "lagged"]) == 2
    assert "train does not read --contact-approximation:" in capsys.readouterr().err
    assert main(["inhand", "train", "--model-tracking", "--trials", "8", "--seed", "1"]) == 2
    assert "train does not read --trials, --seed, --model-tracking:" in capsys.readouterr().err
    planner = ["--policy", "predictive-sampling", "--sample-tactile-estimate"]
    tracked = [*planner, "--sample-tracked-particles", "1"]
    assert main(["inhand", "trace", "--agent", "cuboid_dagger_tau_uniform", *tracked]) == 2
    assert "--sample-tracked-particles set without --model-tracking" in capsys.readouterr().err
