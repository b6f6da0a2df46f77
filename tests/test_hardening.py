"""Hostile input to the CLI: output directories, memory, vessel files, divergence, damaged files.

Each test is one defect found by trying bad or extreme input as a new user would; the contract is
the CLI's: one line ``maritime-jax: error: ...``, exit 2, and the data on disk untouched (a run
directory byte-identical, no empty directory left behind). Training runs are tiny and in-process,
sharing one compiled program (conftest's ``cached_compile_run``: the learning rates, ``tau``,
``gamma`` and ``bc_weight`` are traced hyperparameters, so the diverging config compiles as SMALL).
"""

import json
import os

import jax
import numpy as np
import pytest

from conftest import SMALL, assert_one_line_error, run_cli
from maritime_jax import cli
from maritime_jax.sim import KCS
from maritime_jax.sim.vessel_io import save_vessel
from maritime_jax.training import guards, records, runs

FLAGS = ["--episodes", "20", "--pd-episodes", "10", "--buffer-size", "5000", "--batch-size", "32", "--quiet",
         "--no-tensorboard"]
DIVERGING = ["--actor-lr", "1", "--critic-lr", "1", "--tau", "1", "--gamma", "0.999999", "--bc-weight", "1e6"]


def snapshot(d):
    """Every file and directory under ``d``: relative path -> bytes (None for a directory)."""
    out = {}
    for root, dirs, names in os.walk(d):
        for n in dirs:
            out[os.path.relpath(os.path.join(root, n), d)] = None
        for n in names:
            with open(os.path.join(root, n), "rb") as f:
                out[os.path.relpath(os.path.join(root, n), d)] = f.read()
    return out


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished tiny run (trained once for the module)."""
    mp = pytest.MonkeyPatch()
    from conftest import cached_compile_run

    mp.setattr(runs, "compile_run", cached_compile_run)
    d = str(tmp_path_factory.mktemp("hard") / "run")
    assert cli.main(["train", "--out", d, *FLAGS]) == 0
    yield d
    mp.undo()


@pytest.fixture
def run_copy(finished, tmp_path):
    import shutil

    d = str(tmp_path / "run")
    shutil.copytree(finished, d)
    return d


def overflowing_vessel(tmp_path) -> str:
    """KCS with m = 1e300: a finite number that is infinite in float32."""
    path = str(tmp_path / "heavy.json")
    save_vessel(KCS, path)
    with open(path) as f:
        doc = json.load(f)
    doc["fields"]["m"]["value"] = 1e300
    with open(path, "w") as f:
        json.dump(doc, f)
    return path


@pytest.mark.parametrize("command", [["train", *FLAGS[:4]], ["sweep", "--devices", "1", *FLAGS[:4]],
                                     ["reproduce", "--quick"]])
@pytest.mark.parametrize("out", ["", "  ", "FILE/sub", "/proc/maritime-jax-x", "/sys/x", "a\x00b"])
def test_bad_out_is_one_line_before_anything(tmp_path, capsys, monkeypatch, command, out):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "FILE").write_text("a file")
    before = snapshot(str(tmp_path))
    rc, _, err = run_cli(capsys, *command, "--out", out)
    assert_one_line_error(rc, err, "--out")
    assert snapshot(str(tmp_path)) == before


def test_check_out_names_the_problem(tmp_path):
    (tmp_path / "f").write_text("x")
    for out, fragment in (("", "must name a directory"), (str(tmp_path / "f"), "is not a directory"),
                          (str(tmp_path / "f" / "a" / "b"), "f is not a directory"),
                          ("/proc/self/x", "kernel file system")):
        with pytest.raises(records.RecordError, match=fragment):
            records.check_out(out)
    records.check_out(str(tmp_path / "new" / "deeper"))  # creatable: fine, and nothing is created
    assert not (tmp_path / "new").exists()


def test_memory_estimate_refuses_what_cannot_fit(tmp_path, capsys, run_copy):
    before = snapshot(run_copy)
    rc, _, err = run_cli(capsys, "train", "--out", run_copy, "--overwrite", *FLAGS[:4], "--num-envs", "1048576",
                         "--buffer-size", "2147483647", "--quiet")
    assert_one_line_error(rc, err, "needs about", "GiB", "--buffer-size")
    assert snapshot(run_copy) == before
    rc, _, err = run_cli(capsys, "train", "--out", str(tmp_path / "big"), *FLAGS[:4], "--buffer-size", "2147483647")
    assert_one_line_error(rc, err, "needs about")
    assert not (tmp_path / "big").exists()


def test_memory_estimate_counts_the_replay_buffer():
    # independent lower bound: each stored transition holds at least obs (4) + next obs (4) + action +
    # reward float32 numbers
    need = guards.check_fits(SMALL.replace(buffer_size=100_000), memory=1 << 62)
    assert need >= guards.STATE_COPIES * 100_000 * 10 * 4
    with pytest.raises(records.RecordError, match="needs about"):
        guards.check_fits(SMALL.replace(buffer_size=100_000), memory=need - 1)
    # several members: a compaction holds the larger batch and the smaller one at once
    many = guards.check_fits(SMALL.replace(buffer_size=100_000), members=4, memory=1 << 62)
    assert many >= (guards.STATE_COPIES + 1) * 4 * 100_000 * 10 * 4


def test_overflowing_vessel_file_is_one_line_everywhere(tmp_path, capsys, run_copy):
    heavy = overflowing_vessel(tmp_path)
    for argv in (["maneuver", "--test", "turning", "--vessel", heavy, "--out", str(tmp_path / "m")],
                 ["bench", "sim", "--ships", "2", "--steps", "2", "--vessel", heavy],
                 ["train", "--out", run_copy, "--overwrite", *FLAGS, "--vessel", heavy]):
        before = snapshot(run_copy)
        rc, out, err = run_cli(capsys, *argv)
        assert_one_line_error(rc, err, "heavy.json", "field 'm' must be in (0, 10]")
        assert out == ""
        assert snapshot(run_copy) == before
    assert not (tmp_path / "m").exists()


def test_diverging_run_stops_and_keeps_the_last_finite_checkpoint(tmp_path, capsys, compile_cache):
    d = str(tmp_path / "div")
    rc, _, err = run_cli(capsys, "train", "--out", d, *FLAGS, *DIVERGING, "--chunk-episodes", "1")
    assert_one_line_error(rc, err, "training diverged", "non-finite", "keeps the checkpoint", "--actor-lr")
    config, ts = runs.load_run(d)  # loads: its parameters are finite
    assert guards.nonfinite_leaves(ts.agent) == []
    assert 0 < int(ts.completed) < 20
    with open(os.path.join(d, "summary.json")) as f:
        json.loads(f.read(), parse_constant=lambda c: pytest.fail(f"non-strict JSON {c}"))


def test_diverging_overwrite_restores_the_old_run(capsys, run_copy, compile_cache):
    before = snapshot(run_copy)
    rc, _, err = run_cli(capsys, "train", "--out", run_copy, "--overwrite", *FLAGS, *DIVERGING,
                         "--chunk-episodes", "50")
    assert_one_line_error(rc, err, "training diverged", "is left as it was")
    assert snapshot(run_copy) == before


def test_evaluate_refuses_non_finite_parameters(capsys, run_copy, tmp_path):
    config, ts = runs.load_run(run_copy)
    nan_agent = jax.tree_util.tree_map(lambda x: x * np.nan if np.issubdtype(np.asarray(x).dtype, np.floating)
                                       else x, ts.agent)
    runs.save_checkpoint(os.path.join(run_copy, "checkpoint.npz"), ts.replace(agent=nan_agent), config)
    rc, _, err = run_cli(capsys, "evaluate", "--policy", run_copy, "--path", "eight-bottom-first", "--out", str(tmp_path / "ev"))
    assert_one_line_error(rc, err, "non-finite parameters", "checkpoint.npz")
    assert not (tmp_path / "ev").exists()


def test_random_bytes_checkpoint_gives_no_pickle_advice(capsys, run_copy, tmp_path):
    with open(os.path.join(run_copy, "checkpoint.npz"), "wb") as f:
        f.write(np.random.default_rng(0).bytes(4096))
    rc, _, err = run_cli(capsys, "evaluate", "--policy", run_copy, "--path", "eight-bottom-first", "--out", str(tmp_path / "ev"))
    assert_one_line_error(rc, err, "checkpoint.npz", "not readable")
    assert "allow_pickle" not in err and "pickle=True" not in err


def test_resume_of_a_finished_run_rewrites_nothing(capsys, run_copy, compile_cache):
    before = snapshot(run_copy)
    rc, out, err = run_cli(capsys, "train", "--out", run_copy, "--resume", "--quiet", "--no-tensorboard")
    assert rc == 0, err
    assert snapshot(run_copy) == before  # summary.json's wall_s did not grow


def test_resume_of_a_sweep_directory_points_to_sweep_resume(tmp_path, capsys):
    d = tmp_path / "sw"
    d.mkdir()
    (d / "config.json").write_text(json.dumps({"base": SMALL.to_dict(), "seeds": 2, "grid": {}, "eval_paths": []}))
    (d / "checkpoint.npz").write_bytes(b"")
    rc, _, err = run_cli(capsys, "train", "--out", str(d), "--resume")
    assert_one_line_error(rc, err, "is a sweep directory", f"maritime-jax sweep --resume --out {d}")


def test_failed_reproduce_leaves_no_empty_directory(tmp_path, capsys, monkeypatch):
    from maritime_jax_experiments import reproduce

    def failing(ctx, command):
        ctx.path("fig2_training", "returns.png")  # creates fig2_training/ as the real first step does
        raise records.RecordError("a run failed its validation")

    monkeypatch.setattr(reproduce, "run_all", failing)
    out = tmp_path / "rep"
    rc, _, err = run_cli(capsys, "reproduce", "--quick", "--out", str(out), "--quiet")
    assert_one_line_error(rc, err, "failed its validation")
    assert not out.exists()


def _old_reproduce(tmp_path):
    out = tmp_path / "rep"
    (out / "fig2_training").mkdir(parents=True)
    (out / "fig2_training" / "returns.png").write_bytes(b"old figure")
    (out / "results.json").write_text('{"old": true}')
    (out / "notes.txt").write_text("the user's own file")
    return out


def test_failed_reproduce_overwrite_puts_the_old_results_back(tmp_path, capsys, monkeypatch):
    from maritime_jax_experiments import reproduce

    out = _old_reproduce(tmp_path)
    before = snapshot(out)

    def failing(ctx, command):
        with open(ctx.path("fig2_training", "returns.png"), "wb") as f:
            f.write(b"half-written new figure")
        raise KeyboardInterrupt  # Ctrl-C mid-run

    monkeypatch.setattr(reproduce, "run_all", failing)
    rc, _, _ = run_cli(capsys, "reproduce", "--quick", "--overwrite", "--out", str(out), "--quiet")
    assert rc == 130
    assert snapshot(out) == before  # byte-identical, and no hidden .replaced-* left behind
    assert sorted(p.name for p in out.iterdir()) == ["fig2_training", "notes.txt", "results.json"]


def test_reproduce_overwrite_replaces_the_old_results_once_it_succeeds(tmp_path, capsys, monkeypatch):
    from maritime_jax_experiments import reproduce

    out = _old_reproduce(tmp_path)
    seen = {}

    def succeeding(ctx, command):
        seen["during"] = sorted(p.name for p in out.iterdir())
        with open(ctx.path("results.json"), "w") as f:
            f.write('{"new": true}')
        return {"timings": {"total_wall_s": 1.0}}

    monkeypatch.setattr(reproduce, "run_all", succeeding)
    monkeypatch.setattr(reproduce, "headline", lambda res: [])
    rc, _, _ = run_cli(capsys, "reproduce", "--quick", "--overwrite", "--out", str(out), "--quiet")
    assert rc == 0
    assert [n for n in seen["during"] if n.startswith(".replaced-")] and "fig2_training" not in seen["during"]
    assert snapshot(out) == {"results.json": b'{"new": true}', "notes.txt": b"the user's own file"}


def test_oversubscribed_devices_warn(capsys, monkeypatch):
    from maritime_jax import host
    from maritime_jax.cli.flags import warn_oversubscribed

    class Dev:
        platform = "cpu"

    monkeypatch.setattr(host, "usable_cores", lambda: 2)
    assert not warn_oversubscribed([Dev(), Dev()])
    assert capsys.readouterr().err == ""
    assert warn_oversubscribed([Dev()] * 99)
    err = capsys.readouterr().err
    assert "99 CPU devices on 2 core(s) oversubscribe" in err and "--devices 2" in err


def test_open_dir_rollback_and_commit(tmp_path):
    d = tmp_path / "run"
    d.mkdir()
    (d / "config.json").write_text("old")
    (d / "notes.txt").write_text("the user's")
    od = records.open_dir(str(d), ("config.json", "metrics.csv"), overwrite=True)
    assert sorted(p for p in os.listdir(d) if not p.startswith(".")) == ["notes.txt"]  # moved aside
    (d / "config.json").write_text("new")
    (d / "metrics.csv").write_text("new")
    od.rollback()
    assert sorted(os.listdir(d)) == ["config.json", "notes.txt"] and (d / "config.json").read_text() == "old"
    od = records.open_dir(str(d), ("config.json",), overwrite=True)
    (d / "config.json").write_text("new")
    od.commit()
    assert sorted(os.listdir(d)) == ["config.json", "notes.txt"] and (d / "config.json").read_text() == "new"
    fresh = tmp_path / "a" / "b"
    od = records.open_dir(str(fresh), ("config.json",))
    assert fresh.is_dir()
    od.rollback()
    assert not (tmp_path / "a").exists()


def test_sweep_overwrite_keeps_the_old_sweep_until_its_first_checkpoint(tmp_path, capsys, monkeypatch):
    from maritime_jax.training import sweep

    d = tmp_path / "sw"
    d.mkdir()
    (d / "config.json").write_text('{"old": true}')
    (d / "summary.json").write_text('{"old": true}')
    before = snapshot(str(d))

    def failing_compile(*a, **k):
        raise records.RecordError("failed before the first checkpoint")

    monkeypatch.setattr(sweep.driver, "_compile_groups", failing_compile)
    rc, _, err = run_cli(capsys, "sweep", "--out", str(d), "--overwrite", "--devices", "1", "--quiet",
                         "--eval-path", "none", *FLAGS[:8])
    assert_one_line_error(rc, err, "failed before the first checkpoint")
    assert snapshot(str(d)) == before
    rc, _, err = run_cli(capsys, "sweep", "--out", str(tmp_path / "fresh"), "--devices", "1", "--quiet",
                         "--eval-path", "none", *FLAGS[:8])
    assert rc == 2 and not (tmp_path / "fresh").exists()


def test_sweep_memory_estimate_counts_the_members(tmp_path, capsys):
    rc, _, err = run_cli(capsys, "sweep", "--out", str(tmp_path / "sw"), "--seeds", "64", "--devices", "1",
                         *FLAGS[:4], "--buffer-size", "100000000")
    assert_one_line_error(rc, err, "needs about", "64 members")
    assert not (tmp_path / "sw").exists()


_SWEEP_PROBE = """
import sys
from maritime_jax import cli
from maritime_jax.training import sweep

def probe(base, seeds, grid, out, devices=None, **kw):
    print("devices", len(devices))
    raise SystemExit(0)

sweep.run_sweep = probe
sys.exit(cli.main(["sweep", "--out", sys.argv[1], "--devices", "3", "--episodes", "20", "--pd-episodes", "10",
                   "--quiet", "--eval-path", "none"]))
"""


def test_sweep_checks_memory_after_setting_up_its_devices(tmp_path):
    """The memory estimate starts JAX: it must come after the CPU devices are configured."""
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": os.pathsep.join([os.path.dirname(os.path.dirname(__file__)),
                                                        os.environ.get("PYTHONPATH", "")])}
    env.pop("XLA_FLAGS", None)
    proc = subprocess.run([sys.executable, "-c", _SWEEP_PROBE, str(tmp_path / "o")], capture_output=True, text=True,
                          env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "devices 3" in proc.stdout
    from maritime_jax import host

    assert ("oversubscribe" in proc.stderr) == (host.usable_cores() < 3)


def test_every_numeric_flag_declares_its_range():
    """A flag that takes a number either is a config field (its Spec's range) or has a ranged type
    (``flags.int_in``/``float_in``): none parses a bare ``int``/``float``/``finite_float``."""
    import argparse

    from maritime_jax.cli import build_parser

    def walk(p, words):
        subs = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
        for a in subs:
            for name, sp in a.choices.items():
                yield from walk(sp, words + (name,))
        if not subs:
            yield words, p

    unranged, ranged = [], 0
    for words, p in walk(build_parser(), ()):
        for a in p._actions:
            if not a.option_strings or a.nargs == 0 or a.dest.startswith("cfg_"):
                continue
            if getattr(a.type, "range_text", None):
                ranged += 1
            elif a.type is not None and a.type is not str:
                unranged.append(f"{' '.join(words)} {a.option_strings[-1]}")
    assert not unranged, unranged
    assert ranged > 60


@pytest.mark.parametrize("flag", ["--seeds", "--vmap-width"])
def test_a_huge_integer_on_a_ranged_flag_is_one_line(capsys, tmp_path, flag):
    # The finiteness check takes floats only: int('9' * 400) does not convert to one.
    rc, _, err = run_cli(capsys, "sweep", flag, "9" * 400, "--out", str(tmp_path / "s"))
    assert_one_line_error(rc, err, f"argument {flag}: expected an integer in")
    assert not (tmp_path / "s").exists()
