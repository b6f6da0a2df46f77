"""experiments/ and ``maritime-jax reproduce``: a tiny end-to-end run and the output-directory rules."""

import json
import os

import pytest

from experiments import common, reproduce
from maritime_jax import cli
from maritime_jax.sim import KCS
from maritime_jax.tasks.tracking import TABLE3_WIND_CASES

PNG = b"\x89PNG\r\n\x1a\n"
TINY = dict(episodes=20, pd_episodes=10, buffer_size=5000, batch_size=32, chunk_episodes=10, substeps=1)


def one_line_error(rc, err, *fragments):
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    for f in fragments:
        assert f in lines[0], lines[0]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("repro") / "out")
    common.check_out_dir(out, overwrite=False)
    ctx = common.Context(out_dir=out, progress=False, overrides=TINY, ablation_episodes=10,
                         calm_paths=("straight", "ellipse-port"), wind_cases=TABLE3_WIND_CASES[:2],
                         random_goal_episodes=6, rl_jitter_copies=2)
    res = reproduce.run_all(ctx, command="test")
    return out, res


def test_tiny_reproduce_writes_results_json(tiny):
    out, res = tiny
    with open(os.path.join(out, "results.json")) as f:
        r = json.load(f)
    assert set(r) >= {"meta", "mode", "paper", "training", "experiments", "timings"}
    assert set(r["experiments"]) == {"fig2_training", "fig3_4_calm_paths", "table3_wind", "fig6_ablation",
                                     "fig7_rl_vs_pd", "random_goals"}
    assert r["meta"]["cpu_count"] and r["meta"]["date"] and r["timings"]["total_wall_s"] > 0
    # Trainings: the hook's tiny configs, both trained into the out dir.
    te, ta = r["training"]["expert"], r["training"]["ablation"]
    assert (te["config"]["episodes"], te["config"]["pd_episodes"], te["config"]["seed"]) == (20, 10, 65220)
    # The shortened ablation keeps the protocol's config (same compiled program, resumable), stops early.
    assert (ta["config"]["episodes"], ta["config"]["pd_episodes"]) == (20, 0)
    assert 0 < ta["summary"]["episodes"] < 20
    assert te["run_dir"] == os.path.join(out, "train_expert") and ta["run_dir"] == os.path.join(out, "train_ablation")
    for t in (te, ta):
        assert t["summary"]["wall_s"] >= t["summary"]["compile_s"] > 0
    # Calm paths: the chosen ones plus Fig. 7's, RL and PD beside each other.
    calm = r["experiments"]["fig3_4_calm_paths"]
    assert [x["path"] for x in calm["paths"]] == ["straight", "ellipse-port"]
    for x in calm["paths"]:  # (the d_RMSE values themselves: test_tiny_reproduce_numbers_are_the_runs')
        j = x["rl_jitter"]
        assert j["copies"] == 2 and j["d_rmse_min"] <= x["rl"]["d_rmse"] <= j["d_rmse_max"]
    assert calm["paths"][1]["paper_rl"] == 0.3975 and calm["paths"][0]["paper_rl"] is None
    wind = r["experiments"]["table3_wind"]
    assert [(x["case"], x["path"], x["paper_rl"]) for x in wind["cases"]] == [
        (1, "straight", 0.1254), (2, "eight-bottom-first", 0.6196)]
    f7 = r["experiments"]["fig7_rl_vs_pd"]
    assert [x["path"] for x in f7["paths"]] == ["eight-bottom-first", "ellipse-starboard", "cardioid-starboard"]
    assert [(x["paper_rl"], x["paper_pd"]) for x in f7["paths"]] == [(0.3549, 0.4189), (0.3602, 0.3723),
                                                                     (0.4910, 0.4927)]
    for x in f7["paths"]:
        assert x["pd_minus_rl"] == pytest.approx(x["pd"]["d_rmse"] - x["rl"]["d_rmse"])
    ab = r["experiments"]["fig6_ablation"]
    assert ab["ablation_episodes"] == ta["summary"]["episodes"] and ab["shortened"]
    assert set(ab["paper_claim_never_reaches"]) >= {"agrees", "successes"}
    rg = r["experiments"]["random_goals"]
    assert rg["episodes"] == 6  # (the rates: test_tiny_reproduce_random_goals_equal_a_python_loop)
    # Every plot listed exists and is a PNG.
    plots = [p for e in r["experiments"].values() for p in e["plots"]]
    assert len(plots) >= 15
    for p in plots:
        with open(os.path.join(out, p), "rb") as f:
            assert f.read(8) == PNG, p


def _direct_evaluation(r):
    """Every calm, Fig. 7 and wind case of ``r`` re-run here: LOS-PD and the expert run's saved actor,
    each case on its own (padded to one shape: one compilation per controller)."""
    from maritime_jax.control import controllers
    from maritime_jax.tasks import tracking as ev
    from maritime_jax.training import runs

    ex = r["experiments"]
    rows = ([(x["path"], (0.0, 0.0), x) for x in ex["fig3_4_calm_paths"]["paths"] + ex["fig7_rl_vs_pd"]["paths"]]
            + [(x["path"], (x["wind_speed"], x["wind_dir"]), x) for x in ex["table3_wind"]["cases"]])
    pad = ev.make_cases([p for p, _, _ in rows], [w for _, w, _ in rows], product=False)
    actor_apply, params = runs.load_policy(r["training"]["expert"]["run_dir"])
    out = []
    for p, w, x in rows:
        one = ev.make_cases([p], [w], product=False, pad_waypoints=pad.waypoints.shape[1], pad_steps=pad.t_max)
        rl = ev.results_to_records(one, ev.run_cases(controllers.rl_controller(actor_apply, KCS.max_rudder), params,
                                                     one, KCS))[0]
        pd = ev.results_to_records(one, ev.run_cases(*controllers.pd_controller(KCS.max_rudder), one, KCS))[0]
        out.append((p, w, x, rl, pd))
    return out


def test_tiny_reproduce_numbers_are_the_runs(tiny):
    """The reported d_RMSE and waypoint counts are what the saved policy and LOS-PD give when re-run."""
    out, r = tiny
    cases = _direct_evaluation(r)
    assert len(cases) == 2 + 3 + 2
    for p, w, x, rl, pd in cases:
        for who, ref in (("rl", rl), ("pd", pd)):
            assert x[who]["d_rmse"] == pytest.approx(ref["d_rmse"], rel=1e-5, abs=1e-7), (p, w, who)
            for k in ("steps", "waypoints_reached", "waypoints_missed", "completed"):
                assert x[who][k] == ref[k], (p, w, who, k)
    straight = r["experiments"]["fig3_4_calm_paths"]["paths"][0]
    assert straight["path"] == "straight" and straight["pd"]["d_rmse"] < 1e-4  # on the line from the start
    # The tiny policy is not the expert: its numbers are its own.
    assert all(abs(rl["d_rmse"] - pd["d_rmse"]) > 1e-3 for *_, rl, pd in cases)


def test_tiny_reproduce_random_goals_equal_a_python_loop(tiny):
    """Random-destination rates and step counts equal a plain loop over env.step on the same keys."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from maritime_jax.control import guidance
    from maritime_jax.tasks import env
    from maritime_jax.training import runs

    out, r = tiny
    te, rg = r["training"]["expert"], r["experiments"]["random_goals"]
    assert rg["seed"] == common.RANDOM_GOAL_SEED
    actor_apply, params = runs.load_policy(te["run_dir"])
    p = env.EnvParams(max_steps=te["config"]["max_steps"], substeps=te["config"]["substeps"])
    step = jax.jit(lambda s, a: env.step(None, s, a, p))
    policies = {"rl": jax.jit(lambda o: jnp.reshape(actor_apply(params, o), ())),
                "pd": jax.jit(lambda o: guidance.rudder_to_action(
                    guidance.los_pd(o, guidance.LOSParams(), KCS.max_rudder), KCS.max_rudder))}
    for who, policy in policies.items():
        reached, passed, steps = [], [], []
        for key in jax.random.split(jax.random.PRNGKey(rg["seed"]), rg["episodes"]):
            obs, s = env.reset(key, p)
            for t in range(1, p.max_steps + 1):
                obs, s, _, term, trunc, info = step(s, policy(obs))
                if bool(term | trunc):
                    break
            reached.append(bool(info["reached"]))
            passed.append(bool(info["passed"]))
            steps.append(t)
        assert rg[who]["success_rate"] == pytest.approx(np.mean(reached)), who
        assert rg[who]["passed_rate"] == pytest.approx(np.mean(passed)), who
        assert rg[who]["time_limit_rate"] == pytest.approx(1 - np.mean(reached) - np.mean(passed)), who
        assert rg[who]["mean_steps"] == pytest.approx(np.mean(steps)), who
    assert rg["pd"]["success_rate"] == 1.0  # the expert reaches all six destinations


def _table_row(text, header, first_cell):
    """The cells of the row starting with ``first_cell`` in the markdown table under ``header``."""
    lines = text[text.index(header):].splitlines()
    for line in lines[2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        if cells[0] == first_cell:
            return cells
    raise AssertionError(f"no row {first_cell!r} under {header!r}")


def test_tiny_reproduce_writes_report_with_paper_numbers(tiny):
    out, _ = tiny
    text = open(os.path.join(out, "report.md"), encoding="utf-8").read()
    for heading in ("## Headline", "## Machine and timings", "## Training runs", "### Fig. 2", "### Figs. 3-4",
                    "### Table 3", "### Fig. 6", "### Fig. 7", "### Fresh random destinations"):
        assert heading in text, heading
    # Each table row puts the paper's number (transcribed here from the paper) beside ours (results.json).
    ex = json.load(open(os.path.join(out, "results.json")))["experiments"]
    calm_header, f7_header = ("| path | paper RL | our RL | our RL, jittered (min-max) | our PD |",
                              "| path | paper RL | paper PD | our RL | our RL, jittered (min-max) | our PD |")
    for x, paper in zip(ex["fig3_4_calm_paths"]["paths"], ("-", "0.3975")):
        cells = _table_row(text, calm_header, x["path"])
        assert cells[1:5] == [paper, f"{x['rl']['d_rmse']:.4f}", common.jitter_cell(x["rl_jitter"]),
                              f"{x['pd']['d_rmse']:.4f}"], cells
    for x, paper in zip(ex["fig7_rl_vs_pd"]["paths"], (("0.3549", "0.4189"), ("0.3602", "0.3723"),
                                                       ("0.4910", "0.4927"))):
        cells = _table_row(text, f7_header, x["path"])
        assert cells[1:4] == [*paper, f"{x['rl']['d_rmse']:.4f}"] and cells[5] == f"{x['pd']['d_rmse']:.4f}", cells
    for x, paper in zip(ex["table3_wind"]["cases"], ("0.1254 (0.1154 in Fig. 5)", "0.6196 (0.7512 in Fig. 5)")):
        cells = _table_row(text, "| case | path | V_w |", str(x["case"]))
        assert cells[4:6] == [paper, f"{x['rl']['d_rmse']:.4f}"] and cells[7] == f"{x['pd']['d_rmse']:.4f}", cells
    assert "never reaches a destination" in text
    assert "Config overrides (test hook)" in text


def test_cli_refuses_non_empty_out_dir(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    rc = cli.main(["reproduce", "--out", str(out), "--quick"])
    _, err = capsys.readouterr()
    one_line_error(rc, err, "not empty", "--overwrite")
    assert sorted(os.listdir(out)) == ["keep.txt"] and (out / "keep.txt").read_text() == "mine"


def test_cli_rejects_missing_expert_run(tmp_path, capsys):
    rc = cli.main(["reproduce", "--out", str(tmp_path / "o"), "--expert-run", str(tmp_path / "nope")])
    _, err = capsys.readouterr()
    one_line_error(rc, err, "--expert-run", "not a directory")
    assert not (tmp_path / "o").exists()


def test_standalone_module_refuses_non_empty_out_dir(tmp_path, capsys):
    from experiments import fig7_rl_vs_pd

    (tmp_path / "x").write_text("")
    rc = fig7_rl_vs_pd.main(["--out", str(tmp_path)])
    _, err = capsys.readouterr()
    one_line_error(rc, err, "not empty")
    assert os.listdir(tmp_path) == ["x"]


def test_overwrite_clears_only_our_entries_and_keeps_a_given_run(tmp_path):
    out = tmp_path / "out"
    (out / "train_expert").mkdir(parents=True)
    (out / "train_expert" / "config.json").write_text("{}")
    (out / "fig7_rl_vs_pd").mkdir()
    (out / "report.md").write_text("old")
    (out / "notes.txt").write_text("user file")
    common.check_out_dir(str(out), overwrite=True, keep=(str(out / "train_expert"),))
    assert sorted(os.listdir(out)) == ["notes.txt", "train_expert"]


def test_verdict_words():
    assert common.verdict(0.30, 0.35) == "meets/beats paper"
    assert "within 10%" in common.verdict(0.37, 0.35)
    assert "misses" in common.verdict(0.70, 0.35) and "2.00x" in common.verdict(0.70, 0.35)
    assert common.verdict(0.5, None) == "-"
