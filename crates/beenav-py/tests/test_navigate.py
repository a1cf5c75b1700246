"""navigate and Scenario: the CLI's run bit for bit, scenarios as objects,
dicts and TOML, errors."""

import csv
import io

import numpy as np
import pytest

import beenav
from conftest import cli_json, run_cli

STEPS = 4


@pytest.fixture(scope="module")
def run():
    return beenav.navigate(iterations=STEPS, seed=7)


def test_equal_to_the_cli_run(run, tmp_path):
    out = tmp_path / "steps.csv"
    cli = cli_json("navigate", "--json", "--iterations", STEPS, "--seed", 7, "--csv", out)
    assert run["final_error_m"].tolist() == cli["final_error_m"]  # bit for bit
    assert run["run_status"] == cli["status"]
    assert (run["n_failed_steps"], run["n_gated_steps"], run["n_reset_steps"]) == (
        cli["n_failed_steps"], cli["n_gated_steps"], cli["n_reset_steps"])
    assert run["iterations_flown"] == cli["iterations"] == STEPS
    rows = list(csv.DictReader(io.StringIO(out.read_text())))
    assert len(rows) == STEPS
    for column in rows[0]:
        ours = run[column]
        theirs = [row[column] for row in rows]
        if column in ("status", "reason"):
            assert ours.tolist() == theirs, column
        elif column == "step":
            assert ours.tolist() == [int(v) for v in theirs]
        else:  # the CSV has six decimals
            theirs = np.array([float(v) if v else np.nan for v in theirs])
            np.testing.assert_allclose(ours, theirs, rtol=0, atol=5.1e-7, err_msg=column)


def test_records_are_numpy_arrays(run):
    for key in ("true_x_m", "measured_z_m", "estimate_yaw_rad", "nis", "rms", "correction_x_m", "motion_error_z_m"):
        assert run[key].shape == (STEPS,) and run[key].dtype == np.float64, key
    assert run["step"].tolist() == list(range(STEPS))
    assert run["covariance"].shape == (STEPS, 3, 3)
    assert run["affine"].shape == (STEPS, 6)
    assert run["n_points"].dtype == np.int64
    assert run["status"].tolist() == ["ok"] * STEPS
    np.testing.assert_allclose(run["sigma_x_m"], np.sqrt(run["covariance"][:, 0, 0]))
    np.testing.assert_array_equal(run["error_x_m"], run["true_x_m"] - run["planned_x_m"])
    assert run["seed"] == 7 and run["name"] == "paper"


def test_scenarios_as_objects_dicts_toml_and_presets(run):
    paper = beenav.Scenario.paper()
    assert (paper.name, paper.seed, paper.iterations) == ("paper", 2015, 75)
    assert beenav.Scenario.real().to_dict()["aligner"]["transform"] == "gradient"
    d = paper.to_dict()
    assert beenav.Scenario.from_dict(d).to_dict() == d
    assert beenav.Scenario.from_toml(paper.to_toml()).to_dict() == d
    d["seed"], d["iterations"] = 7, STEPS
    for scenario in (d, beenav.Scenario.from_dict(d), beenav.Scenario.from_dict(d).to_toml()):
        assert beenav.navigate(scenario)["final_error_m"].tolist() == run["final_error_m"].tolist()
    assert beenav.navigate("paper", seed=7, iterations=STEPS, threads=2)["final_error_m"].tolist() == \
        run["final_error_m"].tolist()
    assert "Scenario(name=\"paper\"" in repr(paper)


def test_the_shipped_toml_is_the_paper_preset():
    from conftest import REPO
    text = (REPO / "crates" / "nav-sim" / "scenarios" / "paper.toml").read_text()
    assert beenav.Scenario.from_toml(text).to_dict() == beenav.Scenario.paper().to_dict()


def test_an_image_map_from_an_array():
    d = beenav.Scenario.paper().to_dict()
    rng = np.random.default_rng(3)
    # a smooth random texture, 1200 px of 1.4 m
    small = rng.random((40, 40)).astype(np.float32)
    ground = np.kron(small, np.ones((30, 30), np.float32))
    d["map"] = {"kind": "image", "path": "unused.png", "metres_per_px": 1.4}
    r = beenav.navigate(d, iterations=2, map=ground)
    assert r["iterations_flown"] + (r["run_status"] == "left_map") >= 1
    with pytest.raises(OSError, match="unused.png"):
        beenav.navigate(d, iterations=2)
    with pytest.raises(ValueError, match="map: value NaN"):
        beenav.navigate(d, iterations=2, map=np.full((64, 64), np.nan))


@pytest.mark.parametrize(
    "call, error, name",
    [
        (lambda: beenav.navigate(iterations=0), ValueError, "iterations"),
        (lambda: beenav.navigate(iterations=-1), ValueError, "iterations"),
        (lambda: beenav.navigate("marsflight"), ValueError, "preset"),
        (lambda: beenav.navigate({"name": "x"}), ValueError, "missing field"),
        (lambda: beenav.navigate({**beenav.Scenario.paper().to_dict(), "speed": 3}), ValueError, "speed"),
        (lambda: beenav.navigate({**beenav.Scenario.paper().to_dict(), "iterations": 0}), ValueError, "iterations"),
        (lambda: beenav.navigate(beenav.Scenario.paper().to_toml().replace("seed = 2015", "seed = -1")), ValueError, "seed"),
        (lambda: beenav.navigate(beenav.Scenario.paper().to_toml() + "\nbogus = 1\n"), ValueError, "bogus"),
        (lambda: beenav.navigate(iterations=1, map=np.ones((8, 8))), ValueError, "map"),
        (lambda: beenav.navigate(3.5), TypeError, "scenario"),
        (lambda: beenav.navigate(threads=-1), ValueError, "threads"),
    ],
)
def test_errors(call, error, name):
    with pytest.raises(error, match=name):
        call()
