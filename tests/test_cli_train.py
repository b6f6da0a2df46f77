"""``maritime-jax train``: the run directory it writes, its refusal and resume rules, bad input, and
``evaluate --policy`` on the result.

Training runs in-process through :func:`maritime_jax.cli.main` with the compile cache of conftest
(one XLA compile for the module); the installed console script is exercised for the error paths.
"""

import contextlib
import csv
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from conftest import SMALL, cached_compile_run, assert_one_line_error
from maritime_jax import cli
from maritime_jax.training import config as C
from maritime_jax.training import runs

PNG = b"\x89PNG\r\n\x1a\n"
FLAGS = ["--episodes", "20", "--pd-episodes", "10", "--buffer-size", "5000", "--batch-size", "32"]
COLUMNS = ["episode", "return", "success", "length", "critic_loss", "actor_loss", "behaviour", "env_steps"]
SUMMARY_KEYS = {"wall_s", "compile_s", "episodes", "env_steps", "updates", "success_rate_last_500"}
RUN_FILES = ("config.json", "metrics.csv", "summary.json", "checkpoint.npz", "returns.png", "losses.png")


def main(*argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = cli.main(list(argv))
    return rc, out.getvalue(), err.getvalue()



def snapshot(d):
    """Every file under ``d`` (the run's tensorboard/ too): bytes and mtime."""
    paths = sorted(os.path.join(r, n) for r, _, names in os.walk(d) for n in names)
    return {p: (open(p, "rb").read(), os.stat(p).st_mtime_ns) for p in paths}


@pytest.fixture(scope="module")
def patched():
    mp = pytest.MonkeyPatch()
    mp.setattr(runs, "compile_run", cached_compile_run)
    yield
    mp.undo()


@pytest.fixture(scope="module")
def trained(tmp_path_factory, patched):
    d = str(tmp_path_factory.mktemp("cli") / "run")
    rc, out, err = main("train", "--out", d, *FLAGS, "--quiet")
    return rc, out, err, d


# ----------------------------------------------------------------------------- a good run


def test_train_writes_the_run_directory(trained):
    rc, out, err, d = trained
    assert rc == 0, err
    assert err == ""  # --quiet: no progress bar
    assert set(RUN_FILES) <= set(os.listdir(d))
    assert f"run written to {d}" in out and "episodes=20" in out
    cfg = C.from_dict(json.load(open(os.path.join(d, "config.json"))))
    assert cfg == SMALL
    for png in ("returns.png", "losses.png"):
        assert open(os.path.join(d, png), "rb").read(8) == PNG


def test_metrics_csv_one_row_per_episode(trained):
    d = trained[3]
    with open(os.path.join(d, "metrics.csv")) as f:
        reader = csv.DictReader(f)
        rows = list(reader)
        assert reader.fieldnames == COLUMNS
    assert [int(r["episode"]) for r in rows] == list(range(20))
    assert [r["behaviour"] for r in rows] == ["pd"] * 10 + ["rl"] * 10
    for r in rows:
        assert 1 <= int(r["length"]) <= 160 and r["success"] in ("0", "1")
        assert float(r["return"]) == 100.0 * int(r["success"])
    steps = [int(r["env_steps"]) for r in rows]
    assert steps == sorted(steps) and steps[-1] == sum(int(r["length"]) for r in rows)


def test_summary_json(trained):
    d = trained[3]
    s = json.load(open(os.path.join(d, "summary.json")))
    assert SUMMARY_KEYS <= set(s)
    rows = list(csv.DictReader(open(os.path.join(d, "metrics.csv"))))
    assert s["episodes"] == 20 and s["env_steps"] == int(rows[-1]["env_steps"])
    assert s["success_rate_last_500"] == pytest.approx(np.mean([int(r["success"]) for r in rows]))
    assert s["updates"] > s["env_steps"] // 10 - 5
    # (compile_s may exceed this run's wall_s here: the module reuses a program compiled by another test)
    assert s["wall_s"] > 0 and s["compile_s"] > 0
    assert s["run_s"] == pytest.approx(s["wall_s"] - s["compile_s"], abs=2e-3)


def test_checkpoint_is_the_final_state(trained):
    d = trained[3]
    cfg, ts = runs.load_run(d)
    assert cfg == SMALL and int(ts.completed) == 20
    s = json.load(open(os.path.join(d, "summary.json")))
    assert int(ts.agent.updates) == s["updates"] and int(ts.env_steps) == s["env_steps"]


# ----------------------------------------------------------------------------- directory rules


def test_refuses_non_empty_dir_and_touches_nothing(trained):
    d = trained[3]
    before = snapshot(d)
    rc, out, err = main("train", "--out", d, *FLAGS, "--quiet")
    assert_one_line_error(rc, err, "is not empty", "--resume", "--overwrite")
    assert snapshot(d) == before  # bytes and mtimes


def test_refuses_foreign_non_empty_dir(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    before = snapshot(tmp_path)
    rc, _, err = main("train", "--out", str(tmp_path), *FLAGS, "--quiet")
    assert_one_line_error(rc, err, "is not empty")
    assert snapshot(tmp_path) == before


def test_resume_continues_an_interrupted_run(trained, tmp_path, patched):
    d = str(tmp_path / "run")
    runs.run_training(SMALL.replace(chunk_episodes=5), d, progress=False, stop_after_chunks=1)
    part = list(csv.DictReader(open(os.path.join(d, "metrics.csv"))))
    assert 0 < len(part) < 20
    rc, out, err = main("train", "--out", d, "--resume", *FLAGS, "--quiet")
    assert rc == 0, err
    # The resumed run ends exactly where the uninterrupted CLI run did.
    assert open(os.path.join(d, "metrics.csv"), "rb").read() == open(os.path.join(trained[3], "metrics.csv"), "rb").read()
    s = json.load(open(os.path.join(d, "summary.json")))
    s_ref = json.load(open(os.path.join(trained[3], "summary.json")))
    for k in ("episodes", "env_steps", "updates", "success_rate_last_500"):
        assert s[k] == s_ref[k]


def test_resume_of_a_finished_run_changes_no_results(trained, tmp_path, patched):
    d = str(tmp_path / "copy")
    shutil.copytree(trained[3], d)
    rc, out, err = main("train", "--out", d, "--resume", *FLAGS, "--quiet")
    assert rc == 0, err
    for name in ("metrics.csv", "checkpoint.npz", "config.json"):
        assert open(os.path.join(d, name), "rb").read() == open(os.path.join(trained[3], name), "rb").read()


def test_overwrite_replaces_run_files_only(trained, tmp_path, patched):
    d = str(tmp_path / "copy")
    shutil.copytree(trained[3], d)
    with open(os.path.join(d, "metrics.csv"), "w") as f:
        f.write("garbage\n")
    (tmp_path / "copy" / "notes.txt").write_text("keep me")
    rc, _, err = main("train", "--out", d, "--overwrite", *FLAGS, "--quiet")
    assert rc == 0, err
    assert open(os.path.join(d, "metrics.csv"), "rb").read() == open(os.path.join(trained[3], "metrics.csv"), "rb").read()
    assert (tmp_path / "copy" / "notes.txt").read_text() == "keep me"


@pytest.mark.parametrize("argv, fragments", [
    (["--resume", "--batch-size", "64"], ["config differs", "batch_size", "run 32, given 64", "omit"]),
    (["--resume", "--episodes", "30", "--gamma", "0.9"], ["config differs", "episodes, gamma"]),
    (["--resume", "--overwrite"], ["not allowed with argument"]),
    (["--resume", "--preset", "paper"], ["--preset paper differs", "(preset default)"]),
])
def test_resume_errors(trained, tmp_path, argv, fragments):
    d = str(tmp_path / "copy")
    shutil.copytree(trained[3], d)
    before = snapshot(d)
    rc, _, err = main("train", "--out", d, *argv, "--quiet")  # only the flags given explicitly are compared
    assert_one_line_error(rc, err, *fragments)
    assert snapshot(d) == before


def test_resume_with_no_flags_takes_the_saved_config(trained, tmp_path, patched):
    """The issue-13 bug: a run started with non-default flags resumes with none (chunk_episodes may change)."""
    d = str(tmp_path / "run")
    runs.run_training(SMALL.replace(chunk_episodes=5), d, progress=False, stop_after_chunks=1)
    rc, _, err = main("train", "--out", d, "--resume", "--chunk-episodes", "7", "--quiet")
    assert rc == 0, err
    assert open(os.path.join(d, "metrics.csv"), "rb").read() == open(os.path.join(trained[3], "metrics.csv"), "rb").read()
    assert runs.read_config(os.path.join(d, "config.json")) == SMALL.replace(chunk_episodes=5)  # as first written


def _kill_mid_way(d, env):
    """Start ``maritime-jax train`` on SMALL with 5-episode chunks; SIGKILL it after its first checkpoint.

    Returns the episodes the checkpoint left holds (0 < n < 20). The process is restarted from
    scratch on the rare occasion it finished before the kill landed.
    """
    from maritime_jax.training import checkpoint

    exe = os.path.join(os.path.dirname(sys.executable), "maritime-jax")
    ckpt = os.path.join(d, "checkpoint.npz")
    for _ in range(3):
        shutil.rmtree(d, ignore_errors=True)
        p = subprocess.Popen([exe, "train", "--out", d, *FLAGS, "--chunk-episodes", "5", "--quiet"], env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        deadline = time.monotonic() + 300
        while p.poll() is None and time.monotonic() < deadline and not os.path.exists(ckpt):
            time.sleep(0.001)  # the checkpoint appears whole (atomic rename)
        p.kill()  # SIGKILL: no cleanup of any kind
        p.wait()
        done = checkpoint.read_meta(ckpt)["completed"] if os.path.exists(ckpt) else 0
        if p.returncode == -signal.SIGKILL and 0 < done < 20:
            return done
    pytest.fail(f"could not kill the run mid-way (rc {p.returncode}, {done} episodes): {p.stderr.read()[-500:]}")


def test_kill_9_mid_way_then_resume_with_no_flags_is_the_uninterrupted_run(trained, tmp_path, patched):
    """``kill -9`` a CLI run between chunks, then ``train --out D --resume`` alone: bit-identical result."""
    d = str(tmp_path / "killed")
    assert 0 < _kill_mid_way(d, dict(os.environ)) < 20
    rc, out, err = main("train", "--out", d, "--resume", "--quiet")
    assert rc == 0, err
    assert open(os.path.join(d, "metrics.csv"), "rb").read() == open(os.path.join(trained[3], "metrics.csv"), "rb").read()
    _, ts = runs.load_run(d)
    _, ts_ref = runs.load_run(trained[3])
    leaves, ref = jax.tree_util.tree_leaves(ts), jax.tree_util.tree_leaves(ts_ref)
    assert len(leaves) == len(ref) and len(ref) > 30
    for a, b in zip(leaves, ref):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.parametrize("damage", ["garbage", "truncated", "pickle", "npy", "empty"])
def test_corrupt_checkpoint_is_one_line_for_resume_and_evaluate(trained, tmp_path, damage):
    d = str(tmp_path / "copy")
    shutil.copytree(trained[3], d)
    ckpt = os.path.join(d, "checkpoint.npz")
    good = open(ckpt, "rb").read()
    if damage == "garbage":
        open(ckpt, "wb").write(b"garbage\n")
    elif damage == "truncated":
        open(ckpt, "wb").write(good[: len(good) // 2])
    elif damage == "pickle":  # an object array: numpy would need pickle to read it
        np.savez(open(ckpt, "wb"), **{"__header__": np.array([{"format": "x"}], dtype=object)})
    elif damage == "npy":
        np.save(open(ckpt, "wb"), np.zeros(3))
    else:
        open(ckpt, "wb").close()
    before = snapshot(d)
    rc, _, err = main("train", "--out", d, "--resume", "--quiet")
    assert_one_line_error(rc, err, "checkpoint", ckpt)
    rc, _, err = main("evaluate", "--policy", d, "--path", "straight", "--out", str(tmp_path / "ev"), "--no-plots")
    assert_one_line_error(rc, err, "--policy", "checkpoint")
    assert snapshot(d) == before and not (tmp_path / "ev").exists()


@pytest.mark.parametrize("text, fragment", [
    ("garbage", "invalid JSON"), ('{"episodes": 1e999}', "episodes expects int (32-bit), got inf"),
    ('{"actor_lr": 1e39}', "actor_lr expects float (finite, 32-bit)"), ('{"gamma": NaN}', "gamma expects float"),
    ('{"seed": 4294967296}', "seed expects int (32-bit)"), ('{"gamma": 1.5}', "gamma must be in [0, 1)"),
    ('{"episodes": ' + "9" * 5000 + "}", "invalid JSON"), ('[1, 2]', "JSON object"),
    ('{"nope": 1}', "unknown config field"), ("[" * 100000, "invalid JSON"),
])
def test_corrupt_config_is_one_line_for_resume_and_evaluate(trained, tmp_path, text, fragment):
    d = str(tmp_path / "copy")
    shutil.copytree(trained[3], d)
    with open(os.path.join(d, "config.json"), "w") as f:
        f.write(text)
    before = snapshot(d)
    rc, _, err = main("train", "--out", d, "--resume", "--quiet")
    assert_one_line_error(rc, err, "config.json", fragment)
    rc, _, err = main("evaluate", "--policy", d, "--path", "straight", "--out", str(tmp_path / "ev"), "--no-plots")
    assert_one_line_error(rc, err, "config.json", fragment)
    assert snapshot(d) == before


def test_resume_without_checkpoint(tmp_path):
    rc, _, err = main("train", "--out", str(tmp_path / "none"), "--resume", *FLAGS, "--quiet")
    assert_one_line_error(rc, err, "--resume: no checkpoint.npz")
    assert not (tmp_path / "none").exists()


# ----------------------------------------------------------------------------- bad values


@pytest.mark.parametrize("argv, fragments", [
    (["--episodes", "-5"], ["episodes must be an integer in [1, 10000000] episodes, got -5"]),
    (["--episodes", "20", "--pd-episodes", "30"], ["pd_episodes (30) must not exceed episodes (20)"]),
    (["--batch-size", "6000", "--buffer-size", "5000"], ["batch_size (6000) must not exceed buffer_size (5000)"]),
    (["--episodes", "1e3x"], ["episodes expects int, got '1e3x'"]),
    (["--actor-lr", "fast"], ["actor_lr expects float, got 'fast'"]),
    (["--actor-hidden", "64,a"], ["actor_hidden expects comma-separated ints"]),
    (["--bogus", "1"], ["unrecognized arguments: --bogus 1"]),
    (["--critic-loss", "l1"], ["critic_loss must be one of huber, mse"]),
    (["--algo", "nosuch"], ["algo must be one of ddpg, td3, sac, got 'nosuch'"]),
    (["--td3-policy-delay", "0"], ["td3_policy_delay must be an integer in [1, 10000] updates, got 0"]),
    (["--sac-alpha-init", "0"], ["sac_alpha_init must be in (0, 1e+06] reward units per nat, got 0.0"]),
])
def test_bad_values_one_line_exit_2(tmp_path, argv, fragments):
    out = tmp_path / "o"
    rc, stdout, err = main("train", "--out", str(out), *argv, "--quiet")
    assert_one_line_error(rc, err, *fragments)
    assert not out.exists()  # nothing written on bad input


def test_missing_out_flag():
    rc, _, err = main("train", "--episodes", "20")
    assert_one_line_error(rc, err, "--out")


@pytest.mark.parametrize("argv, fragment", [
    (["--episodes", "-1"], "episodes must be an integer in [1, 10000000]"),
    (["--nope"], "unrecognized arguments: --nope"),
])
def test_console_script_bad_values(tmp_path, argv, fragment):
    """The installed entry point: exit 2, a single stderr line, no traceback, nothing written."""
    exe = os.path.join(os.path.dirname(sys.executable), "maritime-jax")
    out = tmp_path / "o"
    p = subprocess.run([exe, "train", "--out", str(out), *argv], capture_output=True, text=True, timeout=300)
    assert_one_line_error(p.returncode, p.stderr, fragment)
    assert p.stdout == "" and not out.exists()


# ----------------------------------------------------------------------------- evaluate --policy


def test_evaluate_policy_writes_same_metrics_as_pd(trained, tmp_path):
    d = trained[3]
    rc, out, err = main("evaluate", "--policy", d, "--path", "straight", "--out", str(tmp_path / "rl"), "--no-plots")
    assert rc == 0, err
    rc2, _, err2 = main("evaluate", "--controller", "pd", "--path", "straight", "--out", str(tmp_path / "pd"),
                        "--no-plots")
    assert rc2 == 0, err2
    rl = json.load(open(tmp_path / "rl" / "metrics.json"))
    pd = json.load(open(tmp_path / "pd" / "metrics.json"))
    assert len(rl) == len(pd) == 1
    assert set(rl[0]) == set(pd[0])
    assert {"path", "d_rmse", "waypoints_reached_fraction", "completed", "steps", "controller"} <= set(rl[0])
    assert rl[0]["path"] == pd[0]["path"] == "straight"
    assert rl[0]["controller"] == f"policy {d}" and pd[0]["controller"] == "LOS-PD"
    assert pd[0]["d_rmse"] < 0.2 and pd[0]["waypoints_reached_fraction"] == 1.0  # the expert tracks a line
    # The RL metrics are those of the checkpoint's actor flown by an independent plain-Python rollout of
    # the protocol (test_evaluate.reference_rollout), with the action scaled to the rudder here (x 35°).
    from test_evaluate import reference_rollout
    from maritime_jax.tasks.paths import get_path

    actor_apply, _ = runs.load_policy(d)
    params = runs.load_run(d)[1].agent.actor  # the checkpoint's (behaviour) actor

    def controller(p, obs, carry):
        return jnp.clip(jnp.reshape(actor_apply(p, obs), ()), -1, 1) * np.deg2rad(35.0), carry

    ref = reference_rollout(controller, params, get_path("straight"), (0.0, 0.0))
    assert rl[0]["steps"] == ref["steps"] and rl[0]["completed"] == ref["completed"]
    assert (rl[0]["waypoints_reached"], rl[0]["waypoints_missed"]) == (ref["reached"], ref["missed"])
    assert rl[0]["d_rmse"] == pytest.approx(ref["d_rmse"], rel=1e-3, abs=1e-5)
    assert rl[0]["d_rmse"] != pytest.approx(pd[0]["d_rmse"], rel=1e-3)  # a different controller flew it


# ----------------------------------------------------------------------------- compile cache, --version


def test_second_train_loads_its_programs_from_the_compile_cache(trained, tmp_path):
    """The session's cache (conftest) holds SMALL's programs from the ``trained`` run: a new process's
    ``train`` loads both from it, says so in summary.json, and trains the same run."""
    from maritime_jax import host

    exe = os.path.join(os.path.dirname(sys.executable), "maritime-jax")
    d = str(tmp_path / "warm")
    p = subprocess.run([exe, "train", "--out", d, *FLAGS, "--quiet"], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    s = json.load(open(os.path.join(d, "summary.json")))
    assert s["compile_cache"] == {"requests": 2, "hits": 2, "writes": 0, "hit": True}, s["compile_cache"]
    assert s["host"]["compile_cache_dir"] == os.environ[host.COMPILE_CACHE_ENV]
    assert "compile_cache_hit=True" in p.stdout
    assert open(os.path.join(d, "metrics.csv"), "rb").read() == open(os.path.join(trained[3], "metrics.csv"), "rb").read()


@pytest.mark.parametrize("how", ["flag", "env"])
def test_compile_cache_can_be_turned_off(how):
    exe = os.path.join(os.path.dirname(sys.executable), "maritime-jax")
    env = dict(os.environ, MARITIME_JAX_COMPILE_CACHE="0") if how == "env" else dict(os.environ)
    flag = ["--no-compile-cache"] if how == "flag" else []
    p = subprocess.run([exe, "bench", "sim", "--ships", "4", "--steps", "2", "--repeats", "1", "--json", *flag],
                       capture_output=True, text=True, timeout=600, env=env)
    assert p.returncode == 0, p.stderr[-2000:]
    assert json.loads(p.stdout.strip().splitlines()[-1])["host"]["compile_cache_dir"] is None


def test_compile_cache_keeps_jax_own_threshold(monkeypatch):
    """A threshold set through JAX's variable (as this suite sets it, conftest) is JAX's to apply;
    unset, setup_compile_cache applies the project's 0.2 s."""
    import jax

    from maritime_jax import host

    monkeypatch.setenv(host.MIN_CACHED_COMPILE_ENV, "0")
    assert host.cached_compile_min_s() is None
    assert jax.config.jax_persistent_cache_min_compile_time_secs == 0.0  # this session: JAX read it at import
    monkeypatch.delenv(host.MIN_CACHED_COMPILE_ENV)
    assert host.cached_compile_min_s() == host.MIN_CACHED_COMPILE_S == 0.2


def test_compile_cache_dir_rules(monkeypatch, tmp_path):
    from maritime_jax import host

    monkeypatch.delenv(host.COMPILE_CACHE_ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert host.compile_cache_dir() == str(tmp_path / "xdg" / "maritime-jax" / "xla")
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert host.compile_cache_dir() == str(tmp_path / "home" / ".cache" / "maritime-jax" / "xla")
    for off in ("0", "off", "no", "FALSE"):
        monkeypatch.setenv(host.COMPILE_CACHE_ENV, off)
        assert host.compile_cache_dir() is None
    monkeypatch.setenv(host.COMPILE_CACHE_ENV, "~/c")
    assert host.compile_cache_dir() == str(tmp_path / "home" / "c")
    assert not (tmp_path / "home").exists()  # naming a directory creates nothing


def test_version(tmp_path):
    from maritime_jax import __version__

    exe = os.path.join(os.path.dirname(sys.executable), "maritime-jax")
    for cmd in ([exe, "--version"], [sys.executable, "-m", "maritime_jax", "--version"]):
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=tmp_path)
        assert p.returncode == 0 and p.stdout.strip() == f"maritime-jax {__version__}", (p.stdout, p.stderr)
