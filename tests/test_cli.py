"""The command line end to end, in subprocesses."""

import json
import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import nanoauv
from nanoauv.storage import StudyStore

try:
    import tomllib
except ImportError:  # Python < 3.11
    import tomli as tomllib

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def cli(*args, cwd=None, timeout=120):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.run([sys.executable, "-m", "nanoauv.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=timeout)


def test_config_dump_parses_back(tmp_path):
    r = cli("config", "--dump")
    assert r.returncode == 0, r.stderr
    doc = tomllib.loads(r.stdout)
    assert doc == nanoauv.Config().to_dict()  # every value, exactly
    assert nanoauv.Config(doc) == nanoauv.Config()
    flat = pd.json_normalize(doc).iloc[0]
    ref = pd.json_normalize(nanoauv.default_config()).iloc[0]
    assert sorted(flat.index) == sorted(ref.index)
    for k in ref.index:  # the core's JSON parser may move a default by one ulp
        if isinstance(ref[k], (bool, str)):
            assert flat[k] == ref[k], k
        else:
            np.testing.assert_allclose(np.asarray(flat[k], float), np.asarray(ref[k], float), rtol=1e-15, err_msg=k)
    # The dump is itself a valid config file.
    f = tmp_path / "all.toml"
    f.write_text(r.stdout)
    r2 = cli("config", "--config", f)
    assert r2.returncode == 0, r2.stderr
    assert "configuration OK" in r2.stdout


def test_config_dump_reflects_overrides(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text("[planner]\ncruise_speed = 0.6\n\n[scenario]\nn_seeds = 3\n")
    r = cli("config", "--dump", "--config", f)
    assert r.returncode == 0, r.stderr
    assert tomllib.loads(r.stdout)["planner"]["cruise_speed"] == 0.6


def test_simulate_prints_summary_and_writes_tables(tmp_path):
    r = cli("simulate", "zigzag", "--seed", "3", "--navigation", "sins", "--out", tmp_path / "run", "--no-progress")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    ref = nanoauv.simulate("zigzag", navigation="sins", seed=3).summary
    assert out["summary"]["goal_reached"] == ref["goal_reached"]
    assert out["summary"]["max_tracking_error_m"] == pytest.approx(ref["max_tracking_error_m"], rel=1e-12)
    assert out["settings"]["navigation"] == "sins"
    truth = pd.read_csv(tmp_path / "run" / "truth.csv")
    assert list(truth.columns[:4]) == ["t [s]", "n [m]", "e [m]", "d [m]"] and len(truth) > 1000
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["settings"]["seed"] == 3


def test_simulate_mains(tmp_path):
    r = cli("simulate", "lawnmower", "--navigation", "mains", "--seed", "2", "--duration", "60",
            "--params", "0.5", "0", "-0.5", "0", "0")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    ref = nanoauv.simulate("lawnmower", navigation="mains", seed=2, duration_s=60.0, params=[0.5, 0, -0.5, 0, 0])
    assert out["settings"]["navigation"] == "mains"
    assert out["summary"]["rms_position_error_m"] == pytest.approx(ref.summary["rms_position_error_m"], rel=1e-12)


def test_simulate_with_config_and_params(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text("[planner]\ncruise_speed = 0.6\n")
    r = cli("simulate", "lawnmower", "--config", f, "--navigation", "sins", "--params", "0.5", "0", "0", "0", "-0.5")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    ref = nanoauv.simulate("lawnmower", navigation="sins", config={"planner": {"cruise_speed": 0.6}},
                           params=[0.5, 0, 0, 0, -0.5]).summary
    assert out["summary"]["sim_time_s"] == pytest.approx(ref["sim_time_s"])
    assert out["settings"]["params"] == [0.5, 0.0, 0.0, 0.0, -0.5]


@pytest.mark.parametrize(
    "content, needles",
    [
        (None, ["not found", "nope.toml"]),
        ("[sim\ndt = 0.01\n", ["malformed TOML"]),
        ("[vehicle]\nno_such_key = 1\n", ["vehicle.no_such_key", "unknown"]),
        ("[sim]\ndt = -0.01\n", ["sim.dt"]),
        ("[sim]\ndt = \"fast\"\n", ["sim.dt", "expected a number in [1e-4, 0.1], got the text \"fast\""]),
        ("[warp_drive]\nfactor = 9\n", ["warp_drive"]),
        ("[scenario]\nn_seeds = 0\n", ["scenario.n_seeds", ">= 1"]),
        ("[scenario]\ntrajectories = [\"circle\"]\n", ["scenario.trajectories[0]", "circle"]),
        ("[tuning]\noptimiser = \"bo\"\n", ["tuning.optimiser", "unknown"]),
        ("[tuning]\nbudget = \"many\"\n", ["tuning.budget", "a whole number"]),
    ],
)
def test_bad_config_file_exits_2_with_one_line(tmp_path, content, needles):
    f = tmp_path / "nope.toml"
    if content is not None:
        f.write_text(content)
    r = cli("simulate", "lawnmower", "--config", f)
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    for n in needles:
        assert n in lines[0], (n, lines[0])
    assert r.stdout == ""


def test_bad_arguments_exit_2(tmp_path):
    assert cli("simulate", "circle").returncode == 2
    assert cli("evaluate", "--filter", "ekf", "--loop", "open").returncode == 2
    r = cli("simulate", "--params", "0", "0", "0", "0", "99")
    assert r.returncode == 2 and "|a| <= 10" in r.stderr
    r = cli("simulate", "static")  # no --duration: the library's ValueError
    assert r.returncode == 2 and "duration_s" in r.stderr
    r = cli("simulate", "--scheduler", "tcp://127.0.0.1:1")  # simulate runs in this process
    assert r.returncode == 2 and "--scheduler does nothing" in r.stderr
    r = cli("evaluate", "--filter", "sins", "--loop", "open", "--scheduler", "tcp://127.0.0.1:1")
    assert r.returncode == 2 and "--executor dask" in r.stderr


@pytest.mark.parametrize("flt", ["sins", "mains"])
def test_evaluate_matches_objective(tmp_path, flt):
    r = cli("evaluate", "--filter", flt, "--loop", "open", "--trajectories", "lawnmower",
            "--params", "0", "0", "0", "0", "0", "--params", "0.5", "0", "0", "0", "0", "--workers", "1",
            "--out", tmp_path / "runs.csv", "--no-progress")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["filter"] == flt
    ref = nanoauv.objective([[0.0] * 5, [0.5, 0, 0, 0, 0]], filter=flt, loop="open",
                            trajectories=("lawnmower",))
    assert [o["J"] for o in out["objective"]] == pytest.approx(ref["J"].tolist(), rel=1e-12, nan_ok=True)
    assert len(pd.read_csv(tmp_path / "runs.csv")) == 2


def test_montecarlo_and_report(tmp_path, study_db):
    db = tmp_path / "study.db"
    rows = [dict(filter="sins", loop=lp, study_name=f"sins-{lp}-{opt}-{i}", optimizer=opt,
                 a1=0.1 * k, a2=0, a3=0, a4=0, a5=0, J=2.0 - 0.1 * k + 0.05 * i, g=1.0, crashed=False)
            for lp in ("open", "closed") for opt in ("bo", "pso") for i in range(2) for k in range(5)]
    study_db(db, rows)
    mc_csv = tmp_path / "mc.csv"
    r = cli("montecarlo", "--db", db, "--n-seeds", "1", "--trajectories", "lawnmower", "--out", mc_csv,
            "--figure", tmp_path / "mcfig", "--formats", "png", "--no-progress")
    assert r.returncode == 0, r.stderr
    mc = pd.read_csv(mc_csv)
    assert len(mc) == 3  # the database's filter (SINS): nominal, OL- and CL-tuned x 1 trajectory x 1 seed
    assert "SINS CL-tuned" in r.stdout and "295/360" in r.stdout
    assert (tmp_path / "mcfig.png").read_bytes()[:8] == PNG_SIGNATURE
    r = cli("report", "--db", db, "--montecarlo", mc_csv, "--out", tmp_path / "rep", "--no-simulate",
            "--formats", "png")
    assert r.returncode == 0, r.stderr
    rep = tmp_path / "rep"
    table = pd.read_csv(rep / "tuning_results.csv")
    assert set(zip(table["filter"], table["loop"])) == {("sins", "open"), ("sins", "closed")}
    assert table["best"].tolist() == pytest.approx([1.6, 1.6])
    assert table["worst"].tolist() == pytest.approx([1.65, 1.65])
    for name in ("tuning_results.png", "convergence_sins_open.png", "convergence_sins_closed.png",
                 "montecarlo_boxplot.png"):
        data = (rep / name).read_bytes()
        assert data[:8] == PNG_SIGNATURE and len(data) > 1024
    assert "SINS nominal" in (rep / "montecarlo_summary.md").read_text()


def test_montecarlo_refuses_a_missing_tuned_case(tmp_path, study_db):
    db = tmp_path / "ol_only.db"
    rows = [dict(filter="sins", loop="open", study_name="sins-open-bo-0", optimizer="bo",
                 a1=0.1 * k, a2=0, a3=0, a4=0, a5=0, J=2.0 - 0.1 * k, g=1.0, crashed=False) for k in range(3)]
    study_db(db, rows)
    args = ("montecarlo", "--db", db, "--n-seeds", "1", "--trajectories", "lawnmower", "--no-progress")
    r = cli(*args, "--out", tmp_path / "a.csv")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "sins closed-loop study" in r.stderr and "SINS CL-tuned" in r.stderr, r.stderr
    r = cli(*args, "--out", tmp_path / "b.csv", "--allow-missing")
    assert r.returncode == 0, r.stderr
    names = set(pd.read_csv(tmp_path / "b.csv")["config"])
    assert names == {"SINS nominal", "SINS OL-tuned", "SINS CL-tuned: nominal (no study)"}


def test_montecarlo_of_mains_configurations(tmp_path):
    r = cli("montecarlo", "--set", "MAINS tuned", "mains", "0.5", "0", "0", "0", "-0.5", "--nominal",
            "--n-seeds", "1", "--trajectories", "lawnmower", "--out", tmp_path / "mc.csv", "--no-progress")
    assert r.returncode == 0, r.stderr
    mc = pd.read_csv(tmp_path / "mc.csv")
    assert mc["config"].tolist() == ["MAINS tuned", "SINS nominal", "HMM nominal", "MAINS nominal"]  # every nominal
    assert mc.set_index("config").loc["MAINS tuned", "filter"] == "mains"
    ref = nanoauv.monte_carlo({"MAINS tuned": {"filter": "mains", "params": [0.5, 0, 0, 0, -0.5]}},
                              trajectories=["lawnmower"], n_seeds=1, progress=False)
    assert mc["max_tracking_error_m"].iloc[0] == pytest.approx(ref["max_tracking_error_m"].iloc[0], rel=1e-12)


def test_tune_mains_runs_and_resumes(tmp_path):
    db = tmp_path / "m.db"
    args = ("tune", "--filter", "mains", "--loop", "closed", "--optimizer", "bo", "--seed", "3", "--db", db,
            "--trajectories", "lawnmower", "--no-progress")
    r = cli(*args, "--budget", "2")
    assert r.returncode == 0, r.stderr
    first = json.loads(r.stdout)
    assert (first["study"], first["filter"], first["evaluations"], first["new_evaluations"]) == \
        ("mains-closed-bo-3", "mains", 2, 2)
    before = nanoauv.Study.load(db, "mains-closed-bo-3").history
    r = cli(*args, "--budget", "3")  # resumes: the two stored evaluations are kept, one more is added
    assert r.returncode == 0, r.stderr
    again = json.loads(r.stdout)
    assert (again["evaluations"], again["new_evaluations"]) == (3, 1)
    after = nanoauv.Study.load(db, "mains-closed-bo-3").history
    pd.testing.assert_frame_equal(after.iloc[:2], before)
    with StudyStore.open(db) as store:
        assert store.study_names() == ["mains-closed-bo-3"] and store.read_settings("mains-closed-bo-3")["filter"] == "mains"
    r = cli(*args, "--budget", "3")  # done: nothing new
    assert r.returncode == 0 and json.loads(r.stdout)["new_evaluations"] == 0, r.stderr
    r = cli(*args[:2], "sins", *args[3:], "--budget", "3", "--study-name", "mains-closed-bo-3")
    assert r.returncode == 2 and "filter='mains', not 'sins'" in r.stderr, r.stderr


def test_compare_with_filters(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text('[scenario]\ntrajectories = ["lawnmower"]\n\n[tuning]\nbudget = 2\nruns = 1\n')
    r = cli("compare", "--config", f, "--scale", "smoke", "--filters", "mains,hmm", "--out", tmp_path / "cmp",
            "--no-simulate", "--no-montecarlo", "--formats", "png", "--no-progress", timeout=300)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["filters"] == ["mains", "hmm"]
    with StudyStore.open(tmp_path / "cmp" / "study.db") as store:
        assert store.study_names() == ["hmm-open-bo-0", "hmm-closed-bo-0", "mains-open-bo-0", "mains-closed-bo-0"]
    t4 = pd.read_csv(tmp_path / "cmp" / "table4.csv")
    assert t4["filter"].tolist() == ["HMM", "HMM", "MAINS", "MAINS"]
    assert "not run" in json.loads((tmp_path / "cmp" / "mann_whitney.json").read_text())["conclusion"]


def test_compare_with_parallel_studies_reports_a_study_error_in_one_line(tmp_path):
    import pandas as pd

    from nanoauv.study import run_study

    def fake(X):
        return pd.DataFrame({"J": [1.0] * len(X), "g": 0.0, "crashed": False, "crash_reason": None})

    db = tmp_path / "cmp" / "study.db"  # the second study of the plan was stored with another seed
    run_study(optimizer="bo", filter="mains", loop="closed", budget=1, seed=5, db=db, study_name="mains-closed-bo-0",
              evaluator=fake, progress=False)
    f = tmp_path / "c.toml"
    f.write_text('[scenario]\ntrajectories = ["lawnmower"]\n\n[tuning]\nbudget = 1\nruns = 1\n')
    r = cli("compare", "--config", f, "--filters", "mains", "--out", tmp_path / "cmp", "--no-simulate",
            "--no-montecarlo", "--parallel-studies", "2", "--no-progress", timeout=300)
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert "study 'mains-closed-bo-0'" in lines[0] and "seed=5, not 0" in lines[0]
    with StudyStore.open(db) as store:
        assert store.study_names() == ["mains-closed-bo-0", "mains-open-bo-0"]
        assert store.count_evaluations("mains-open-bo-0") <= 1  # stopped before its next ask, or done
    assert not (tmp_path / "cmp" / "table4.csv").exists()


def test_ablation_command(tmp_path):
    r = cli("ablation", "--seeds", "1", "--out", tmp_path / "abl", "--no-progress")
    assert r.returncode == 0, r.stderr
    df = pd.read_csv(tmp_path / "abl" / "ablation.csv")
    assert list(df.columns[:8]) == ["switch", "filter", "loop", "median_J_m", "q25_J_m", "q75_J_m",
                                    "goals_reached", "n_runs"]
    switches = list(dict.fromkeys(df["switch"]))
    assert switches[0] == "paper" and switches[-1] == "extended"
    assert "sim.ahrs_motion_compensation" in switches and "alos.sideslip" in switches
    assert not any(s.startswith(("objective.", "tuner.")) for s in switches)
    assert (df["n_runs"] == 3).all() and len(df) == 2 * len(nanoauv.FILTERS) * len(switches)
    assert list(dict.fromkeys(df["filter"])) == list(nanoauv.FILTERS)
    # The paper row is the default configuration: the same J as the plain objective.
    nominal = nanoauv.objective(np.zeros(5), filter="sins", loop="open", seeds=[0])
    row = df[(df["switch"] == "paper") & (df["filter"] == "sins") & (df["loop"] == "open")].iloc[0]
    assert row["median_J_m"] == pytest.approx(float(nominal["J_uncensored"].iloc[0]), rel=1e-12)
    # Flipping a switch alone changes the HMM open-loop J (the AHRS is part of the HMM filter only).
    hmm = df[(df["filter"] == "hmm") & (df["loop"] == "open")].set_index("switch")["median_J_m"]
    assert hmm["sim.ahrs_motion_compensation"] != hmm["paper"]
    assert "| `paper` |" in (tmp_path / "abl" / "ablation.md").read_text()
    r = cli("ablation", "--seeds", "1", "--profile", "extended", "--out", tmp_path / "x")
    assert r.returncode == 2 and "do not apply" in r.stderr


def test_profile_option_and_dump(tmp_path):
    r = cli("config", "--dump", "--profile", "extended")
    assert r.returncode == 0 and 'sideslip = "adaptive"' in r.stdout
    r = cli("config", "--dump")
    assert 'sideslip = "filter"' in r.stdout and "ahrs_motion_compensation = false" in r.stdout
    f = tmp_path / "p.toml"
    f.write_text('profile = "extended"\n[planner]\nturning_radius = 6.0\n')
    r = cli("config", "--dump", "--config", f)
    assert 'sideslip = "adaptive"' in r.stdout and "turning_radius = 6.0" in r.stdout
    r = cli("config", "--dump", "--config", f, "--profile", "paper")  # the flag wins over the file
    assert 'sideslip = "filter"' in r.stdout and "turning_radius = 6.0" in r.stdout
    r = cli("config", "--profile", "papr")
    assert r.returncode == 2 and "invalid choice" in r.stderr


def test_report_missing_inputs(tmp_path):
    r = cli("report", "--db", tmp_path / "none.db", "--no-simulate")
    assert r.returncode == 2 and "not found" in r.stderr


def test_tune_then_report(tmp_path):
    pytest.importorskip("nanoauv.study")
    db = tmp_path / "t.db"
    r = cli("tune", "--filter", "sins", "--loop", "open", "--optimizer", "random", "--budget", "2", "--seed", "1",
            "--db", db, "--trajectories", "lawnmower", "--no-progress")
    assert r.returncode == 0, r.stderr
    with sqlite3.connect(db) as con:
        n = con.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0]
    assert n == 2
    out = json.loads(r.stdout)
    assert out["budget"] == 2 and out["evaluations"] == 2
    r = cli("report", "--db", db, "--out", tmp_path / "rep", "--no-simulate", "--formats", "png")
    assert r.returncode == 0, r.stderr
    table = pd.read_csv(tmp_path / "rep" / "tuning_results.csv")
    assert table[["filter", "loop"]].values.tolist() == [["sins", "open"]]
    if out["best"] is not None:
        assert table["best"].iloc[0] == pytest.approx(out["best"]["J"])
    assert (tmp_path / "rep" / "convergence_sins_open.png").read_bytes()[:8] == PNG_SIGNATURE


def test_compare_smoke(tmp_path):
    pytest.importorskip("nanoauv.study")
    f = tmp_path / "c.toml"
    f.write_text('[scenario]\ntrajectories = ["lawnmower"]\nn_seeds = 1\n\n[tuning]\nbudget = 2\nruns = 1\n')
    r = cli("compare", "--config", f, "--scale", "smoke", "--out", tmp_path / "cmp", "--no-simulate",
            "--formats", "png", "--no-progress", timeout=300)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["scale"] == "smoke" and out["profile"] == "paper"
    assert out["main_budget"] == out["other_budget"] == 2 and out["main_runs"] == out["other_runs"] == 1
    assert out["mc_seeds"] == 1 and out["filters"] == list(nanoauv.FILTERS)
    with StudyStore.open(tmp_path / "cmp" / "study.db") as store:
        names = store.study_names()
        settings = store.read_settings("sins-open-bo-0")
    assert names == ["sins-open-bo-0", "sins-open-pso-0", "sins-closed-bo-0", "hmm-open-bo-0", "hmm-closed-bo-0",
                     "mains-open-bo-0", "mains-closed-bo-0"]
    assert settings["trajectories"] == ["lawnmower"] and settings["outages"] is None  # None: the objective's
    for name in ("table4.csv", "tuned_params.csv", "mann_whitney.json", "findings.csv", "compare.json"):
        assert (tmp_path / "cmp" / name).is_file(), name
    mc = pd.read_csv(tmp_path / "cmp" / "montecarlo.csv")
    assert len(mc) == 9 and mc["config"].nunique() == 9
    for name in ("tuning_results.png", "montecarlo_boxplot.png", "convergence_sins_open.png"):
        assert (tmp_path / "cmp" / name).read_bytes()[:8] == PNG_SIGNATURE


def test_help_lists_every_command():
    r = cli("--help")
    assert r.returncode == 0
    for c in ("simulate", "evaluate", "tune", "compare", "montecarlo", "report", "config"):
        assert c in r.stdout
    assert Path(nanoauv.__file__).exists()


@pytest.mark.parametrize("command, names", [("simulate", nanoauv.NAVIGATIONS), ("evaluate", nanoauv.FILTERS),
                                            ("tune", nanoauv.FILTERS), ("montecarlo", nanoauv.FILTERS),
                                            ("compare", nanoauv.FILTERS)])
def test_help_names_every_filter(command, names):
    from nanoauv.cli import build_parser

    assert "mains" in names
    sub = build_parser()._subparsers._group_actions[0].choices[command]
    text = " ".join(sub.format_help().split())
    choice_lists = [tuple(a.choices) for a in sub._actions if a.dest in ("navigation", "filter") and a.choices]
    assert choice_lists in ([], [tuple(names)])  # the core's names, in its order
    if choice_lists:
        assert "{" + ",".join(names) + "}" in text, text  # the usage line
    assert ", ".join(nanoauv.FILTERS) in text, text  # the help text names every filter
