"""Documentation a user relies on: the commented config dump, plain-word config errors, CLI help,
numpydoc docstrings and the units of every returned table."""

from __future__ import annotations

import argparse
import doctest
import importlib
import inspect
import pydoc
import re

import numpy as np
import pytest

import nanoauv
from nanoauv import (
    _core,
    _objective,
    _pareto_common,
    cli,
    consistency,
    montecarlo,
    pareto_analysis,
    pareto_heuristics,
    pareto_study,
    pipeline,
    plot_style,
    plots,
    plots_identify,
    plots_pareto,
    report,
    rosbag,
    storage,
    study,
    study_pool,
    tuning,
)
from nanoauv.config import Config, key_docs
from nanoauv.settings import _SCENARIO_SCHEMA, _TUNING_SCHEMA, load_settings
from nanoauv.tuning import mobo as tuning_mobo
from nanoauv.tuning import multi as tuning_multi

COMMENT = re.compile(r"^(\S+) — (.+); (.+)$")
KEY_LINE = re.compile(r"^(# )?([A-Za-z_][A-Za-z0-9_]*) = ")


def _dump(capsys) -> str:
    assert cli.main(["config", "--dump"]) == 0
    return capsys.readouterr().out


def _leaf_keys(d, prefix=""):
    for k, v in d.items():
        key = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict):
            yield from _leaf_keys(v, key)
        else:
            yield key


def test_config_dump_documents_every_key_and_round_trips(capsys, tmp_path):
    text = _dump(capsys)
    lines = text.splitlines()
    table, seen, commented = "", [], []
    for i, line in enumerate(lines):
        header = re.match(r"^(# )?\[([a-z_.]+)\]$", line)
        if header:
            table = header.group(2)
            continue
        m = KEY_LINE.match(line)
        if not m:
            continue
        # the comment block right above the key: "# unit — meaning; valid values", maybe wrapped
        j = i - 1
        while lines[j].startswith("#   "):
            j -= 1
        block = " ".join([lines[j][2:]] + [c[4:] for c in lines[j + 1:i]])
        assert COMMENT.match(block), (table, m.group(2), block)
        (commented if m.group(1) else seen).append(f"{table}.{m.group(2)}")
    assert sorted(seen) == sorted(_leaf_keys(Config().to_dict()))  # every config key once, documented
    assert commented == ([f"scenario.{k}" for k in _SCENARIO_SCHEMA] + [f"tuning.{k}" for k in _TUNING_SCHEMA])
    flat = re.sub(r"\n#   ", " ", text)
    assert "# s — Fixed integration and control step, s (RK4 truth, 100 Hz sensors need dt = 0.01 s); a number in " \
           "[1e-4, 0.1]\ndt = 0.01" in flat
    assert "# rad — Quantisation step" in flat  # the gyro's resolution is an angle, not a rate
    # the dump reads back as the defaults: as a settings file and as a Config
    f = tmp_path / "dump.toml"
    f.write_text(text)
    s = load_settings(str(f))
    assert s.config == Config() and s.scenario == {} and s.tuning == {}
    assert Config.from_toml(f) == Config()
    g = tmp_path / "config_only.toml"
    g.write_text(Config.profile("extended").to_toml(comments=True))
    assert Config.from_toml(g, profile="extended") == Config.profile("extended")
    # uncommenting the CLI-level tables gives valid tables with the documented defaults
    u = tmp_path / "uncommented.toml"
    u.write_text("\n".join(re.sub(r"^# (\[(scenario|tuning)\]$|[a-z_]+ = )", r"\1", ln) for ln in lines))
    s = load_settings(str(u))
    assert s.config == Config()
    assert s.scenario["outages"] == [tuple(o) for o in nanoauv.DEFAULT_OUTAGES]
    assert s.tuning["budget"] == 225 and s.scenario["seed_base"] == 1000


def test_key_docs_come_from_the_core():
    docs = key_docs()
    assert docs["sim.dt"] == {"key": "sim.dt", "unit": "s", "allowed": "a number in [1e-4, 0.1]", "table": False,
                              "meaning": docs["sim.dt"]["meaning"]}
    assert "integration" in docs["sim.dt"]["meaning"]
    assert docs["vehicle.thrusters"]["table"] is True
    assert docs["objective.euler_metric"]["allowed"] == "one of 'max_angle', 'norm'"
    schema = nanoauv.config.config_schema()
    assert schema["$defs"]["SimParams"]["properties"]["dt"]["x-unit"] == "s"


def test_choices_are_the_names_the_core_allows():
    """``config.choices`` reads a key's names from the core's schema: they agree with the words of
    its key docs, and the optimisers check their string arguments against them."""
    from nanoauv.config import choices
    from nanoauv.tuning.pso import BOUNDARY_MODES

    docs = key_docs()
    for key in ("objective.euler_metric", "tuner.bo_prior_mean", "tuner.bo_initial_design",
                "tuner.bo_lengthscale_prior", "tuner.pso.boundary"):
        assert docs[key]["allowed"] == "one of " + ", ".join(f"'{n}'" for n in choices(key))
    assert choices("tuner.bo_prior_mean") == ("max", "mean")
    assert BOUNDARY_MODES == choices("tuner.pso.boundary")
    with pytest.raises(KeyError, match="takes no fixed set of names"):
        choices("sim.dt")
    with pytest.raises(KeyError, match="is not a configuration key"):
        choices("tuner.bo_kernel")
    with pytest.raises(ValueError, match=r"prior_mean must be one of \('max', 'mean'\)"):
        nanoauv.tuning.BayesianOptimizer(prior_mean="min")


@pytest.mark.parametrize("overrides, message", [
    ({"sim": {"dt": "fast"}}, "invalid config at `sim.dt`: expected a number in [1e-4, 0.1], got the text \"fast\""),
    ({"current": {"sigma": [0.1, 0.1]}},
     "invalid config at `current.sigma`: expected a list of 3 numbers, each >= 0, got a list of 2"),
    ({"sim": {"depth_crash": "yes"}}, "invalid config at `sim.depth_crash`: expected true or false, got the text \"yes\""),
    ({"objective": {"euler_metric": "mean"}},
     "invalid config at `objective.euler_metric`: expected one of 'max_angle', 'norm', got 'mean'"),
    ({"sim": {"dt": float("nan")}}, "invalid config at `sim.dt`: expected a number in [1e-4, 0.1], got NaN"),
    ({"tuner": {"pso": {"n_particles": 2.5}}},
     "invalid config at `tuner.pso.n_particles`: expected a whole number in [1, 4294967295], got 2.5"),
])
def test_config_errors_name_the_key_and_the_kind_in_plain_words(overrides, message):
    with pytest.raises(nanoauv.ConfigError) as e:
        Config(overrides)
    assert str(e.value) == message
    assert "f64" not in message and "line 1" not in message


def test_cli_config_error_is_one_plain_line(tmp_path, capsys):
    f = tmp_path / "c.toml"
    f.write_text("[usbl]\nahrs_std = [0.1, true, 0.1]\n")
    assert cli.main(["config", "--config", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == ("nanoauv config: error: invalid config at `usbl.ahrs_std[1]`: expected a number >= 0, got true")


def _subparsers(parser: argparse.ArgumentParser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action.choices
    return {}


def test_every_cli_option_has_help_and_shows_its_default():
    parser = cli.build_parser()
    subs = _subparsers(parser)
    assert {"simulate", "evaluate", "tune", "compare", "montecarlo", "ablation", "report", "config"} <= set(subs)
    checked = 0
    for name, sub in subs.items():
        text = sub.format_help()
        for action in sub._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            assert action.help and len(action.help) > 8, (name, action.dest)
            checked += 1
            d = action.default
            if d is not None and d is not False and not action.required:
                shown = " ".join(map(str, d)) if isinstance(d, list) else str(d)
                assert f"default: {shown}" in " ".join(text.split()) or "default" in action.help, (name, action.dest)
            elif action.option_strings and not action.required and action.nargs != 0:
                assert "default" in action.help, (name, action.dest)  # e.g. "(default: [tuning] budget, else 225)"
    assert checked > 80


def _params_of(f):
    return [p for p in inspect.signature(f).parameters if p not in ("self", "cls")]


PUBLIC = [nanoauv.simulate, nanoauv.evaluate, nanoauv.objective, nanoauv.aggregate_objective, nanoauv.dubins_path,
          nanoauv.trajectories, nanoauv.monte_carlo, nanoauv.summarize_monte_carlo, nanoauv.paper_configs,
          nanoauv.run_study, nanoauv.default_config, nanoauv.Config, nanoauv.Config.from_toml, nanoauv.Study.load,
          montecarlo.config_name, montecarlo.normalize_configs, pipeline.cases, pipeline.plan, pipeline.resolve_scale,
          pipeline.run_compare, report.best_per_study, report.table4, report.tuning_table, report.paper_findings,
          report.bo_pso_mann_whitney, report.convergence_histories, report.markdown_table, report.build_report,
          storage.read_evaluations, study.run_study, study_pool.run_studies, study_pool.check_parallel_studies,
          study_pool.study_threads, nanoauv.export_rosbag, nanoauv.read_rosbag, nanoauv.is_rosbag,
          rosbag.check_rosbag_output]
# every public function of the consistency tests (consistency_table, chi2_band, pooled_anis, ...)
PUBLIC += [f for f in (getattr(consistency, n) for n in consistency.__all__) if inspect.isfunction(f)]
# every public function of the figures (plot_*, save_figure, the labels, allan_deviation, best_so_far)
PUBLIC += [f for f in (getattr(plots, n) for n in plots.__all__) if inspect.isfunction(f)]
PUBLIC += [nanoauv.identify, plots_identify.plot_identification, plots_identify.plot_identified]
# the Pareto front, hypervolume and heuristics (pareto_analysis re-exports pareto_heuristics) and their figures
PUBLIC += [f for m in (pareto_analysis, plots_pareto) for f in (getattr(m, n) for n in m.__all__) if inspect.isfunction(f)]
# the multi-objective optimisers (issue 14)
PUBLIC += [tuning.MultiObjectiveBO, tuning.NSGA2, tuning.MultiObjectiveOptimizer, tuning.make_multi_optimizer,
           tuning.MultiObjectiveOptimizer.tell, tuning.NSGA2.tell, tuning.MultiObjectiveOptimizer.hypervolume,
           tuning.MultiObjectiveOptimizer.hypervolume_curve, tuning.MultiObjectiveOptimizer.front_indices,
           tuning.MultiObjectiveBO.weights, tuning_multi.non_dominated, tuning_mobo.simplex_weights,
           tuning_mobo.augmented_chebyshev]
# the Pareto study, its facade and the per-block metrics (issue 14); nanoauv.pareto is the function
pareto_facade = importlib.import_module("nanoauv.pareto")
PUBLIC += [pareto_facade.pareto, pareto_facade.pareto_marks, pareto_facade.single_objective_optima,
           pareto_study.run_pareto_study, pareto_study.both_loops_evaluator, pareto_study.parse_objectives,
           _objective.block_metrics]


@pytest.mark.parametrize("f", PUBLIC, ids=lambda f: f.__qualname__)
def test_public_functions_have_numpydoc(f):
    doc = inspect.getdoc(f) or ""
    params = [p for p in _params_of(f.__init__ if inspect.isclass(f) else f) if p not in ("args", "kwargs")]
    if params:
        assert "Parameters\n----------" in doc, f
        for p in params:
            assert re.search(rf"\b{p}\b", doc), (f, p)
    if not inspect.isclass(f):
        assert "Returns\n-------" in doc, f


def test_the_examples_of_the_figure_functions_run():
    for module in (plots, plot_style, consistency, pareto_analysis, pareto_heuristics, _pareto_common, plots_pareto):
        result = doctest.testmod(module)
        assert result.attempted >= 5 and result.failed == 0, module.__name__


def test_help_of_simulate_documents_every_argument_and_the_tables():
    text = pydoc.render_doc(nanoauv.simulate, renderer=pydoc.plaintext)
    for p in ("noise", "current", "mismatch", "duration_s", "config", "params", "outages", "seed", "loop"):
        assert re.search(rf"^\s*{p} :", text, re.M), p
    assert "Returns" in text and "Raises" in text and "Examples" in text
    run_doc = inspect.getdoc(nanoauv.Run)
    for col in ("truth", "estimate", "covariance", "imu", "current_n", "std_psi", "thrust_port", "(rad/s)", "(Pa"):
        assert col in run_doc, col


def test_every_returned_table_has_units(tmp_path):
    runs = nanoauv.evaluate(np.zeros(5), filter="sins", loop="open", trajectories=["zigzag"])
    obj = nanoauv.aggregate_objective(runs, loop="open")
    mc = nanoauv.monte_carlo({"SINS nominal": {"filter": "sins", "params": None}}, trajectories=["zigzag"],
                             n_seeds=1, progress=False)
    summ = nanoauv.summarize_monte_carlo(mc)
    st = nanoauv.run_study(optimizer="random", filter="sins", loop="open", budget=2, db=tmp_path / "s.db",
                           trajectories=["zigzag"], progress=False)
    ev = storage.read_evaluations(tmp_path / "s.db")
    best = report.best_per_study(ev)
    tables = {"evaluate": runs, "objective": obj, "monte_carlo": mc, "summarize_monte_carlo": summ,
              "history": st.history, "read_evaluations": ev, "best_per_study": best,
              "tuning_table": report.tuning_table(ev), "table4": report.table4(best, dict.fromkeys(report.PAPER_TABLE4,
                                                                                                    1.0)),
              "paper_findings": report.paper_findings(best, mc)}
    for name, df in tables.items():
        units = df.attrs.get("units")
        assert units is not None and set(units) == set(df.columns), name
        assert all(isinstance(u, str) and u for u in units.values()), name
    assert runs.attrs["units"]["rms_euler_error_deg"] == "deg" and runs.attrs["units"]["sim_time_s"] == "s"
    assert obj.attrs["units"]["J"] == "m" and obj.attrs["units"]["zigzag_max_tracking_error_m"] == "m"
    assert summ.attrs["units"]["tracking_median_m"] == "m" and summ.attrs["units"]["goal_rate"] == "1"
    assert st.history.attrs["units"]["best_so_far"] == "m"
    # the summary columns' units are the core's
    assert [c for c, _ in _core.summary_units()] == _core.summary_columns()
