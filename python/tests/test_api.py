"""The package's functions: shapes, dtypes, errors, and agreement with the `biped` CLI."""

import json
import math

import numpy as np
import pytest

import biped_observer as bo

PAPER_Q = [-2.8798, -2.3562, -0.5236]
PAPER_QDOT = [-1.5, 1.5, 0.0]


def tolist(v):
    """numpy arrays back to JSON-like lists, recursively (for comparing with the CLI)."""
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, dict):
        return {k: tolist(x) for k, x in v.items()}
    if isinstance(v, list):
        return [tolist(x) for x in v]
    return v


# --- scenarios -------------------------------------------------------------------------


def test_every_builtin_scenario_loads_and_round_trips_through_toml(tmp_path):
    assert set(bo.builtin_scenarios()) == {"paper-smo", "paper-step-by-step", "compass-gait", "rabbit"}
    for name in bo.builtin_scenarios():
        sc = bo.Scenario.builtin(name)
        assert sc.name == name
        text = sc.to_toml()
        assert bo.Scenario.from_toml(text) == sc
        path = tmp_path / f"{name}.toml"
        path.write_text(text)
        assert bo.Scenario.from_toml(path) == sc
        assert bo.Scenario.from_toml(str(path)) == sc
    assert bo.Scenario.builtin("compass-gait").robot == "compass-gait"
    assert bo.Scenario.builtin("paper-smo").robot == "three-link"
    assert bo.Scenario.builtin("rabbit").robot == "rabbit"


def test_to_toml_is_what_biped_scenario_prints(biped_cli):
    for name in bo.builtin_scenarios():
        assert bo.Scenario.builtin(name).to_toml() == biped_cli("scenario", name)


def test_replace_sets_dotted_keys_and_validates():
    sc = bo.Scenario.builtin("paper-smo")
    heavier = sc.replace(**{"model.m3": 20, "gait.psi_d": -0.5})
    d = heavier.to_dict()
    assert d["model"]["m3"] == 20.0 and d["gait"]["psi_d"] == -0.5
    assert sc.to_dict()["model"]["m3"] != 20.0, "replace must not change the original"
    with pytest.raises(ValueError, match=r"\[model\] invalid parameter `m1` = -1: must be > 0"):
        sc.replace(**{"model.m1": -1.0})
    with pytest.raises(ValueError, match=r"^replace\(model.m9=1.0\): in `model`: unknown field `m9`"):
        sc.replace(**{"model.m9": 1.0})
    with pytest.raises(ValueError, match="no table `nope`"):
        sc.replace(**{"nope.x": 1.0})


def test_bad_scenarios_raise_value_error_with_the_cli_message(tmp_path):
    with pytest.raises(ValueError, match=r"unknown scenario `nope` \(built-in: paper-smo, paper-step-by-step, compass-gait"):
        bo.Scenario.builtin("nope")
    bad = tmp_path / "bad.toml"
    bad.write_text(bo.Scenario.builtin("paper-smo").to_toml().replace("[model]", "[model]\nmass1 = 3.0"))
    with pytest.raises(ValueError, match=r"bad.toml:\d+:\d+: in `model`: unknown field `mass1`"):
        bo.Scenario.from_toml(bad)
    with pytest.raises(ValueError, match="cannot read"):
        bo.Scenario.from_toml(tmp_path / "missing.toml")


# --- simulate ----------------------------------------------------------------------------


def test_a_run_has_float64_arrays_of_the_documented_shapes():
    run = bo.simulate("paper-smo", observer="smo", steps=3, record_every=1)
    n = run.t.shape[0]
    assert n > 100 and run.outcome == "walking" and run.steps_completed == 3
    for name, shape in [("t", (n,)), ("x", (n, 6)), ("x_hat", (n, 6)), ("torque", (n, 2)),
                        ("outputs", (n, 2)), ("foot_height", (n,)), ("det", (n,))]:
        a = getattr(run, name)
        assert a.dtype == np.float64 and a.shape == shape, name
        assert len(run.columns[name]) == (shape[1] if len(shape) == 2 else 1), name
    assert run.step.dtype == np.int64 and run.step[0] == 1 and run.step[-1] == 3
    assert run.columns["x"] == ["ddelta1_rad_per_s", "ddelta2_rad_per_s", "dpsi_rad_per_s",
                                "delta1_rad", "delta2_rad", "psi_rad"]
    assert np.all(np.diff(run.t) > 0)
    # The steps are equal-length columns (pandas.DataFrame(run.steps) works).
    lengths = {k: len(v) for k, v in run.steps.items()}
    assert set(lengths.values()) == {3}, lengths
    assert run.steps["index"].tolist() == [1, 2, 3]
    # Observer 1 has converged before the first impact (section IV.2.1): the estimate's psi
    # meets the true one.
    assert abs(run.steps["psi_error_at_impact"][0]) < 1e-3
    assert abs(run.x[-1, 5] - run.x_hat[-1, 5]) < 1e-3
    # record_every keeps one sample in N.
    coarse = bo.simulate("paper-smo", observer="smo", steps=3, record_every=10)
    assert np.array_equal(coarse.t, run.t[::10])


@pytest.mark.parametrize(
    "scenario,flags,kwargs",
    [
        ("paper-smo", ["--observer", "smo", "--steps", "10"], dict(observer="smo", steps=10)),
        ("paper-smo", ["--feedback", "true-state", "--friction", "2", "--steps", "5"],
         dict(feedback="true-state", friction=2.0, steps=5)),
        ("paper-step-by-step", ["--observer", "step-by-step", "--steps", "4"],
         dict(observer="step-by-step", steps=4)),
        ("paper-smo", ["--observer", "smo", "--velocities", "differentiated", "--encoder-counts", "4096",
                       "--model-error", "0.05", "--friction", "0.5", "--guard", "contact", "--seed", "3",
                       "--steps", "6"],
         dict(observer="smo", velocities="differentiated", encoder_counts=4096, model_error=0.05,
              friction=0.5, guard="contact", seed=3, steps=6)),
        ("paper-smo", ["--observer", "high-gain", "--encoder-counts", "4096",
                       "--model-error", "0.05", "--friction", "0.5", "--guard", "contact", "--seed", "3",
                       "--steps", "6"],
         dict(observer="high-gain", encoder_counts=4096, model_error=0.05,
              friction=0.5, guard="contact", seed=3, steps=6)),
        ("compass-gait", ["--steps", "8"], dict(steps=8)),
        ("rabbit", ["--steps", "3"], dict(steps=3)),
    ],
)
def test_a_run_is_the_cli_run_byte_for_byte(biped_cli, scenario, flags, kwargs):
    cli = biped_cli("simulate", "--scenario", scenario, *flags, "--json").rstrip("\n")
    run = bo.simulate(scenario, **kwargs)
    assert run.to_json() == cli
    doc = json.loads(cli)
    assert run.fingerprint == doc["fingerprint"] and run.fingerprint.startswith("sha256:")
    assert run.outcome == doc["outcome"]
    assert run.report == doc
    # The step columns hold the JSON's numbers exactly.
    for i, rec in enumerate(doc["steps"]):
        for k, v in rec.items():
            if isinstance(v, list):
                assert [run.steps[f"{k}_{j}"][i] for j in range(len(v))] == v
            elif v is None:
                assert math.isnan(run.steps[k][i])
            else:
                assert run.steps[k][i] == v, (k, i)
    assert tolist(run.limit_cycle) == doc["limit_cycle"]


def test_simulate_options_are_checked_with_the_cli_messages():
    sc = bo.Scenario.builtin("paper-smo")
    cases = [
        (dict(friction=-1), "--friction -1: must be a finite number >= 0"),
        (dict(friction="abc"), "invalid value 'abc' for '--friction <NM>'"),
        (dict(bogus=1), "unexpected argument '--bogus'"),
        (dict(observer="nope"), "--observer `nope`: not an estimator of three-link (those are smo, "),
        (dict(feedback="true-state", noise=1e-3), "--noise: no effect with true-state feedback"),
        (dict(ground_tolerance=0.01), "--ground-tolerance 0.01: only the contact guard"),
        (dict(steps=0), "--steps 0: must be >= 1"),
        (dict(steps=-1), "unexpected argument '--steps=-1'|invalid value '-1' for '--steps <STEPS>'"),
        (dict(encoder_counts=0), "--encoder-counts 0: must be >= 1"),
        (dict(differentiator="levant"), "--differentiator: the velocities are measured"),
    ]
    for kwargs, msg in cases:
        with pytest.raises(ValueError) as e:
            bo.simulate(sc, **kwargs)
        assert any(m in str(e.value) for m in msg.split("|")), (kwargs, str(e.value))
    with pytest.raises(ValueError, match="the compass gait is passive"):
        bo.simulate("compass-gait", friction=1.0)
    # RABBIT walks under its feedback controller on the true state or on one of its
    # estimators, by name; one it lacks is refused with the CLI's words.
    with pytest.raises(ValueError, match="not an estimator of rabbit"):
        bo.simulate("rabbit", observer="step-by-step", steps=2)
    rb = bo.simulate("rabbit", steps=2)
    assert rb.outcome == "walking" and rb.x.shape[1] == 10 and rb.torque.shape[1] == 4
    re = bo.simulate("rabbit", observer="ekf", steps=2, sample_rate=1000.0)
    assert re.outcome == "walking" and re.feedback == "ekf"
    # The estimate started 0.105 rad off on the torso and joined the robot.
    assert abs(re.x_hat[-1, 9] - re.x[-1, 9]) < 1e-3


def test_every_registered_observer_runs():
    names = [o["name"] for o in bo.observers()]
    assert {"smo", "step-by-step", "high-gain", "ekf"} <= set(names)
    for name in names:
        sc = "paper-step-by-step" if name == "step-by-step" else "paper-smo"
        run = bo.simulate(sc, observer=name, steps=2)
        assert run.feedback == name and run.outcome == "walking", (name, run.outcome_detail)


# --- analyses ------------------------------------------------------------------------------


def test_inspect_is_biped_inspect(biped_cli):
    rep = bo.inspect(PAPER_Q, PAPER_QDOT)
    doc = json.loads(biped_cli("inspect", "--q=" + ",".join(map(str, PAPER_Q)), "--qdot=" + ",".join(map(str, PAPER_QDOT)), "--json"))
    assert tolist(rep) == doc
    d = rep["D"]
    assert d.shape == (3, 3) and d.dtype == np.float64
    assert np.allclose(d, d.T) and np.all(np.linalg.eigvalsh(d) > 0)
    cg = bo.inspect([0.3, -0.2], [1.5, 1.8], scenario="compass-gait")
    assert cg["D"].shape == (2, 2)
    rb = bo.inspect([2.9416, 3.5916, -0.02, -0.0854, -0.1], [-1.2, 0.8, 0.0, 0.3, 0.0], scenario="rabbit")
    assert rb["D"].shape == (5, 5) and np.all(np.linalg.eigvalsh(rb["D"]) > 0)
    with pytest.raises(ValueError, match="--q"):
        bo.inspect([0.1, 0.2], [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="must be finite|finite"):
        bo.inspect([float("nan"), 0.0, 0.0], [0.0, 0.0, 0.0])


def test_observability_is_biped_observability(biped_cli):
    rep = bo.observability("paper-smo")
    doc = json.loads(biped_cli("observability", "--scenario", "paper-smo", "--json"))
    assert rep["fingerprint"] == doc["fingerprint"]
    assert tolist({k: v for k, v in rep.items() if k != "determinants"}) == doc
    det = rep["determinants"]
    assert det["t_s"].dtype == np.float64 and len({len(v) for v in det.values()}) == 1


def test_poincare_and_return_map_are_the_cli_s(biped_cli):
    rep = bo.poincare("paper-smo", from_=-2.0, to=-1.0, points=5, psi_error=0.0, dpsi_error=0.0)
    doc = json.loads(biped_cli("poincare", "--scenario", "paper-smo", "--from=-2", "--to=-1", "--points=5",
                               "--psi-error=0", "--dpsi-error=0", "--json"))
    assert tolist({k: v for k, v in rep.items() if k != "lambda"}) == doc
    assert rep["lambda"]["thetadot1_initial_rad_per_s"].shape == (5,)
    with pytest.raises(ValueError, match="--from 1 --to 2: the stance leg turns backwards"):
        bo.poincare("paper-smo", from_=1.0, to=2.0)
    rm = bo.return_map("paper-smo", feedback="true-state")
    doc = json.loads(biped_cli("return-map", "--scenario", "paper-smo", "--feedback", "true-state", "--json"))
    assert tolist(rm) == doc
    # The true-state cycle is stable: every eigenvalue inside the unit circle.
    assert rm["spectral_radius"] < 1.0


def test_basin_is_biped_basin_and_reports_progress(biped_cli):
    calls = []
    rep = bo.basin("paper-smo", grid="2x2x3", max_steps=10, progress=lambda done, total: calls.append((done, total)))
    doc = json.loads(biped_cli("basin", "--scenario", "paper-smo", "--grid", "2x2x3", "--max-steps", "10", "--json"))
    assert tolist({k: v for k, v in rep.items() if k != "basin"}) == doc
    pts = rep["basin"]
    assert len(pts["index"]) == 12 and pts["converged"].sum() == doc["converged"]
    assert sorted(calls) == [(i, 12) for i in range(1, 13)]
    with pytest.raises(ValueError, match="--grid `2x2`: expected a 3-axis grid"):
        bo.basin("paper-smo", grid="2x2")
    # RABBIT's basin (torso angle and rate offsets, the stance leg's rate) is its CLI's too.
    calls = []
    rb = bo.basin("rabbit", grid="1x1x2", max_steps=3, progress=lambda done, total: calls.append((done, total)))
    doc = json.loads(biped_cli("basin", "--scenario", "rabbit", "--grid", "1x1x2", "--max-steps", "3", "--json"))
    assert tolist({k: v for k, v in rb.items() if k != "basin"}) == doc
    assert len(rb["basin"]["index"]) == 2 and sorted(calls) == [(1, 2), (2, 2)]
    # The compass gait's basin is 2-D, its default grid its own (20x20), as the CLI's.
    cg = bo.basin("compass-gait", max_steps=3)
    doc = json.loads(biped_cli("basin", "--scenario", "compass-gait", "--max-steps", "3", "--json"))
    assert tolist({k: v for k, v in cg.items() if k != "basin"}) == doc
    assert doc["grid"]["dims"] == [20, 20] and len(cg["basin"]["thetadot_stance_rad_per_s"]) == 400


def test_benchmark_quick_is_biped_benchmark(biped_cli):
    rep = bo.benchmark(quick=True)
    doc = json.loads(biped_cli("benchmark", "--quick", "--json"))
    assert rep["fingerprint"] == doc["fingerprint"]
    assert tolist({k: v for k, v in rep.items() if k not in ("benchmark", "benchmark-runs")}) == doc
    cells = rep["benchmark"]
    assert len({len(v) for v in cells.values()}) == 1 and len(cells["walks"]) == len(doc["cells"])
    assert len(rep["benchmark-runs"]["estimator"]) == doc["total_runs"]
    # RABBIT's benchmark is its CLI's too, through the same code (issue 22).
    rb = bo.benchmark("rabbit", quick=True)
    doc = json.loads(biped_cli("benchmark", "--scenario", "rabbit", "--quick", "--json"))
    assert tolist({k: v for k, v in rb.items() if k != "rabbit-benchmark"}) == doc
    assert len(rb["rabbit-benchmark"]["estimator"]) == len(doc["cells"])


def test_the_package_ships_its_type_stubs():
    from pathlib import Path

    here = Path(bo.__file__).parent
    assert (here / "_core.pyi").is_file() and (here / "py.typed").is_file()


# --- errors ---------------------------------------------------------------------------------


def test_no_panic_crosses_into_python():
    # A scenario whose loop cannot be evaluated still returns a value or raises an Exception
    # subclass, never pyo3's PanicException (a BaseException).
    sc = bo.Scenario.builtin("paper-smo").replace(**{"initial.estimate": [0.0, 0.0, 50.0, 0.0, 0.0, 3.0]})
    try:
        run = bo.simulate(sc, steps=2)
        assert run.outcome != "walking"
    except Exception as e:  # noqa: BLE001
        assert isinstance(e, (ValueError, RuntimeError))


def test_the_gil_is_released_while_rust_runs():
    # A 40-step walk takes a fraction of a second in Rust; the main thread keeps counting
    # meanwhile only if the call released the GIL.
    import threading

    done = threading.Event()
    out = {}

    def walk():
        out["run"] = bo.simulate("paper-smo", observer="smo", steps=40)
        done.set()

    th = threading.Thread(target=walk)
    count = 0
    th.start()
    while not done.is_set():
        count += 1
    th.join()
    assert out["run"].steps_completed == 40
    assert count > 10_000, count
