"""Sweeps (maritime_jax.training.sweep): grid parsing, member == single run, sharded == unsharded, CLI files.

Tiny configs (6 episodes, 3 expert, 2000-row buffer, batch 32) keep this to one compilation of the
sweep program and one of the single run in this process, plus a 2-device sweep in a subprocess that
runs concurrently (XLA fixes the host device count when it starts, so it needs its own process); that
one also chunks per episode and compacts its batch from 4 to 2 members halfway.

Tolerances. A sweep member runs the same operations as the single run, but vmapped: every matmul
becomes a batched dot_general that XLA:CPU may tile and accumulate in a different order, so single
ops can differ by an ulp. Everything discrete must still be identical (episode outcomes, lengths,
counts, behaviour, env steps, update and buffer counts, RNG key): it is, since no decision in six
episodes sits within rounding of its threshold. Continuous values drift apart through ~75 Adam
updates (Adam divides by sqrt(v), so where a gradient is ~0 rounding moves its step) and, more, through
the Q filter of the expert-cloning term (``bc_weight``): a sample whose Q(s, a_expert) and Q(s, pi(s))
are within rounding of each other can switch the filter, a step change in the actor's gradient. The
learner's trajectories then inherit the actor's differences. Measured: without the filter (bc_weight
0) ~1e-4 on parameters and buffer rows; with it (the default) up to ~3e-3 on parameters of scale
~1, ~1.4e-2 (L) on buffer observations, ~6e-4 relative on the logged actor loss. The tolerances
below are ~3-4x those; a real change (another seed, a different gamma) moves them by O(0.1-1).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from maritime_jax import sim
from maritime_jax.control import controllers
from maritime_jax.training import sweep
from maritime_jax.training.config import TRACED_FIELDS, TrainConfig

TINY = dict(episodes=6, pd_episodes=3, buffer_size=2000, batch_size=32, num_envs=1)
GRID = {"expert_noise_std": (0.3, 0.0)}  # traced; the noisy members run longer, so compaction triggers
SEEDS = 2
DISCRETE = ("success", "length", "expert", "env_steps", "done")
PARAM_ATOL = 1e-2  # measured up to ~3e-3 (see module docstring)

_SHARDED = r"""
import json, sys
import numpy as np
import jax
from maritime_jax.training import sweep
from maritime_jax.training.config import TrainConfig
assert jax.device_count() == 2, jax.devices()
# chunk_episodes=1: members finish in different chunks, so "always" compacts 4 -> 2 members once half
# are done (one more compilation); neither chunking nor compaction may change any result.
r = sweep.run_sweep(TrainConfig(**json.loads(sys.argv[2]), chunk_episodes=1), int(sys.argv[3]),
                    {k: tuple(v) for k, v in json.loads(sys.argv[4]).items()}, eval_paths=(), progress=False,
                    compact="always", log=lambda *a: None)
g = r.summary["groups"][0]
assert r.summary["device_count"] == 2 and g["padded_members"] == 4, g
assert [c["padded_members"] for c in g["compactions"]] == [2], g
np.savez(sys.argv[1], logs=np.stack(r.logs), actors=np.stack(r.actors),
         counts=np.array([[m["env_steps"], m["updates"]] for m in r.summary["member_results"]]))
"""


@pytest.fixture(scope="module")
def sharded(tmp_path_factory):
    """A 2-device sweep in a subprocess, started at once so it runs beside the in-process tests."""
    out = str(tmp_path_factory.mktemp("sharded") / "sharded.npz")
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_PLATFORMS="cpu")
    proc = subprocess.Popen([sys.executable, "-c", _SHARDED, out, json.dumps(TINY), str(SEEDS),
                             json.dumps({k: list(v) for k, v in GRID.items()})],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    yield proc, out
    if proc.poll() is None:
        proc.kill()


@pytest.fixture(scope="module")
def one_device():
    import jax

    return [jax.devices()[0]]


@pytest.fixture(scope="module")
def swept(one_device):
    return sweep.run_sweep(TrainConfig(**TINY), SEEDS, GRID, eval_paths=(), devices=one_device, progress=False,
                           keep_states=True, log=lambda *a: None)


# ----------------------------------------------------------------------------- grid (no compilation)


def test_parse_grid_and_members(sharded):
    g = sweep.parse_grid(["gamma=0.9,0.95", "pd-episodes=0,3", "actor_hidden=64x64,32", "critic_loss=mse,huber",
                          "episode_end_update=true,false"])
    assert g == {"gamma": (0.9, 0.95), "pd_episodes": (0, 3), "actor_hidden": ((64, 64), (32,)),
                 "critic_loss": ("mse", "huber"), "episode_end_update": (True, False)}
    base = TrainConfig(**TINY)
    ms = sweep.make_members(base, 3, {"gamma": (0.9, 0.95), "pd_episodes": (0, 3)})
    assert len(ms) == 12 and [m.index for m in ms] == list(range(12))
    assert [m.seed for m in ms[:4]] == [base.seed, base.seed + 1, base.seed + 2, base.seed]
    assert ms[4].values == {"gamma": 0.9, "pd_episodes": 3} and ms[4].config.pd_episodes == 3
    assert ms[4].label == "gamma=0.9, pd_episodes=3"
    # Traced fields only: one compiled group; a static field splits the grid into groups.
    assert len(sweep.group_members(ms)) == 1
    ms2 = sweep.make_members(base, 2, {"batch_size": (32, 64), "tau": (0.01, 0.02)})
    groups = sweep.group_members(ms2)
    assert [[m.config.batch_size for m in g] for g in groups] == [[32] * 4, [64] * 4]
    # A traced field whose zero compiles its feature out (no target-based stop) splits like a static one.
    ms3 = sweep.make_members(base, 1, {"target_success": (0.0, 0.9, 0.95)})
    assert [[m.config.target_success for m in g] for g in sweep.group_members(ms3)] == [[0.0], [0.9, 0.95]]
    hp = sweep.stack_hyperparams([m.config for m in ms])
    assert hp.gamma.shape == (12,) and hp.gamma.dtype == np.float32 and hp.pd_episodes.dtype == np.int32


def _traced(config) -> str:
    """The jaxprs of ``config``'s ``init`` and ``run_blocks`` (what XLA compiles; a value closed over
    from the config is a literal in them)."""
    import jax
    import jax.numpy as jnp

    from maritime_jax.training.config import hyperparams
    from maritime_jax.training.loop import make_train

    init, run_blocks, _ = make_train(config)
    key, hp = jax.random.PRNGKey(0), hyperparams(config)
    ts = jax.eval_shape(init, key, hp)
    return str(jax.make_jaxpr(init)(key, hp)) + str(jax.make_jaxpr(run_blocks)(ts, hp, jnp.int32(1)))


def _moved(value):
    """Another valid value of a traced field (ints up by one, floats scaled, ranges shrunk to their middle half)."""
    if isinstance(value, tuple):
        lo, hi = value
        return lo + 0.25 * (hi - lo), hi - 0.25 * (hi - lo)
    if isinstance(value, int):
        return value + 1
    return 0.3 if value == 0.0 else 0.9 * value


def test_traced_fields_never_change_the_compiled_program():
    """Members that differ only in traced fields share one program: moving every traced field traces to
    the same jaxpr (once with fixed wind and current, once with every per-episode range, which replaces
    its fixed field), while a static field changes it."""
    from maritime_jax.training.config import RANGE_FIELDS

    fixed = TrainConfig(**TINY, current_speed=0.1, water_depth=2.0, target_success=0.5,  # every part on
                        policy_average=0.01, select_every=5)
    ranged = TrainConfig(**TINY, wind_speed_range=(0.0, 6.0), wind_dir_range=(-3.0, 3.0),
                         current_speed_range=(0.0, 0.3), current_dir_range=(-3.0, 3.0), water_depth_range=(1.5, 3.0))
    for base, fields in ((fixed, [f for f in TRACED_FIELDS if f not in RANGE_FIELDS]), (ranged, list(RANGE_FIELDS))):
        moved = base.replace(**{f: _moved(getattr(base, f)) for f in fields})
        assert all(getattr(moved, f) != getattr(base, f) for f in fields)
        assert sweep.static_key(moved) == sweep.static_key(base)
        assert _traced(moved) == _traced(base), fields
    assert _traced(fixed.replace(critic_loss="huber")) != _traced(fixed)
    # A part switched off is another program, and another group: its state has no target, average or slots.
    for off in ({"target_success": 0.0}, {"policy_average": 0.0}, {"select_every": 0}):
        assert sweep.static_key(fixed.replace(**off)) != sweep.static_key(fixed)
        assert _traced(fixed.replace(**off)) != _traced(fixed), off
    # The selection's validation set is used on the host after training: one program, one group.
    assert sweep.static_key(fixed.replace(select_paths=7)) == sweep.static_key(fixed)
    assert _traced(fixed.replace(select_paths=7)) == _traced(fixed)
    assert len(sweep.group_members(sweep.make_members(fixed, 1, sweep.parse_grid(["select_paths=2,7"])))) == 1


def test_algo_is_static_learner_settings_traced():
    """``--set algo=...`` makes one compiled group per learner; a learner's own settings stay vmapped."""
    g = sweep.parse_grid(["algo=ddpg,td3,sac", "td3_policy_delay=1,2", "sac_alpha_init=0.1,1"])
    assert g["algo"] == ("ddpg", "td3", "sac") and g["td3_policy_delay"] == (1, 2)
    assert "algo" in sweep.STATIC_FIELDS and {"td3_policy_delay", "sac_alpha_init"} <= set(TRACED_FIELDS)
    groups = sweep.group_members(sweep.make_members(TrainConfig(**TINY), 2, g))
    assert [{m.config.algo for m in grp} for grp in groups] == [{"ddpg"}, {"td3"}, {"sac"}]
    assert [len(grp) for grp in groups] == [8, 8, 8]
    hp = sweep.stack_hyperparams([m.config for m in groups[1]])
    assert hp.td3_policy_delay.dtype == np.int32 and sorted(set(hp.td3_policy_delay.tolist())) == [1, 2]
    with pytest.raises(sweep.SweepError, match="algo must be one of ddpg, td3, sac"):
        sweep.make_members(TrainConfig(**TINY), 1, sweep.parse_grid(["algo=ddpg,nosuch"]))


@pytest.mark.parametrize("item, needle", [
    ("nope=1", "unknown config field 'nope'; valid fields: traced"),
    ("gamma", "expects FIELD=v1,v2"),
    ("gamma=0.9,,0.8", "empty value"),
    ("gamma=", "empty value"),
    ("gamma=abc", "gamma expects float"),
    ("episodes=1.5", "episodes expects int"),
    ("seed=1,2", "cannot be swept"),
    ("gamma=0.9,0.9", "repeated value"),
])
def test_parse_grid_errors(item, needle):
    with pytest.raises(sweep.SweepError, match=None) as e:
        sweep.parse_grid([item])
    assert needle in str(e.value)
    if "unknown" in needle:
        assert "pd_episodes" in str(e.value) and "batch_size" in str(e.value)


def test_grid_errors_more():
    with pytest.raises(sweep.SweepError, match="given twice"):
        sweep.parse_grid(["gamma=0.9", "gamma=0.8"])
    with pytest.raises(sweep.SweepError, match=r"pd_episodes=9: pd_episodes \(9\) must not exceed"):
        sweep.make_members(TrainConfig(**TINY), 1, {"pd_episodes": (0, 9)})
    with pytest.raises(sweep.SweepError, match="gamma must be in"):
        sweep.make_members(TrainConfig(**TINY), 1, {"gamma": (1.5,)})


def test_cli_bad_grid_is_one_line(tmp_path, capsys):
    from maritime_jax import cli

    for argv, needle in ((["--set", "nope=1"], "valid fields:"), (["--set", "kp=x"], "kp expects float"),
                         (["--seeds", "0"], "integer in [1, 100000] seeds"), (["--eval-path", "moon"], "valid paths"),
                         (["--eval-path", "all", "--eval-path", "sine"], "stand alone")):
        rc = cli.main(["sweep", "--out", str(tmp_path / "s"), *argv])
        err = capsys.readouterr().err
        assert rc == 2 and needle in err and err.count("\n") == 1, err
    assert not (tmp_path / "s").exists()


def test_eval_path_all_is_every_named_path_and_none_is_no_path():
    from maritime_jax.cli.sweep import _eval_paths
    from maritime_jax.tasks.paths import PATH_NAMES

    assert _eval_paths(["all"]) == list(PATH_NAMES) and len(PATH_NAMES) == 10
    assert _eval_paths(["none"]) == [] and _eval_paths(["sine", "straight", "sine"]) == ["sine", "straight"]


# ----------------------------------------------------------------------------- numerics


def _compare(log_a, log_b, what):
    from maritime_jax.agents import ddpg
    from maritime_jax.training.loop import log_fields

    LOG_FIELDS = log_fields(ddpg.METRICS)  # the swept members are DDPG
    for f in DISCRETE:
        i = LOG_FIELDS.index(f)
        np.testing.assert_array_equal(log_a[:, i], log_b[:, i], err_msg=f"{what}: {f}")
    for f in ("return", "critic_loss", "actor_loss"):
        i = LOG_FIELDS.index(f)
        np.testing.assert_allclose(log_a[:, i], log_b[:, i], rtol=2e-3, atol=1e-5, err_msg=f"{what}: {f}")


def test_member_equals_single_run(swept):
    import jax
    import jax.numpy as jnp

    from maritime_jax.training import config as config_mod
    from maritime_jax.training.runs import compile_run

    assert swept.summary["compiled_groups"] == 1 and swept.summary["members"] == 4
    comp = None
    for m in swept.members:
        hp = config_mod.hyperparams(m.config)
        if comp is None:  # one compilation serves every member: the grid field is traced
            comp = compile_run(m.config, hp)
        ts = comp.init(jax.random.PRNGKey(m.seed), hp)
        while int(ts.completed) < m.config.episodes:
            ts = comp.run_blocks(ts, hp, jnp.int32(1000))
        single = jax.device_get(ts)
        member = swept.states[m.index]
        _compare(np.asarray(single.log), np.asarray(member.log), f"member {m.index}")
        for name in ("completed", "env_steps", "next_episode", "credit"):
            assert int(getattr(single, name)) == int(getattr(member, name)), name
        assert int(single.agent.updates) == int(member.agent.updates)
        assert int(single.buffer.size) == int(member.buffer.size)
        np.testing.assert_array_equal(np.asarray(single.key), np.asarray(member.key))
        np.testing.assert_array_equal(np.asarray(single.ships.episode), np.asarray(member.ships.episode))
        for name in ("actor", "critic", "target_actor", "target_critic"):
            np.testing.assert_allclose(getattr(single.agent, name), getattr(member.agent, name), rtol=0,
                                       atol=PARAM_ATOL, err_msg=name)
        np.testing.assert_allclose(single.buffer.data, member.buffer.data, rtol=0, atol=5e-2)
        np.testing.assert_array_equal(swept.actors[m.index], member.agent.actor)


def test_sharded_equals_unsharded(swept, sharded):
    proc, out = sharded
    try:
        stdout, stderr = proc.communicate(timeout=240)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail("2-device sweep subprocess timed out")
    assert proc.returncode == 0, stderr[-3000:]
    z = np.load(out)
    for m in swept.members:
        _compare(np.asarray(swept.logs[m.index]), z["logs"][m.index], f"member {m.index} sharded")
        np.testing.assert_allclose(swept.actors[m.index], z["actors"][m.index], rtol=0, atol=PARAM_ATOL)
        row = swept.summary["member_results"][m.index]
        assert [row["env_steps"], row["updates"]] == list(z["counts"][m.index])


# ----------------------------------------------------------------------------- CLI files


def test_cli_writes_sweep_files(tmp_path, swept, capsys):
    import csv

    from maritime_jax import cli
    from maritime_jax.tasks import tracking

    out = tmp_path / "sweep"
    flags = [f"--{k.replace('_', '-')}={v}" for k, v in TINY.items()]
    rc = cli.main(["sweep", "--out", str(out), "--seeds", str(SEEDS), "--set", "expert_noise_std=0.3,0.0",
                   "--eval-path", "eight-bottom-first", "--quiet", "--devices", "1", *flags])
    printed = capsys.readouterr().out
    assert rc == 0
    assert "expert_noise_std=0.3: n=2" in printed and "d_RMSE eight-bottom-first" in printed
    for name in sweep.SWEEP_FILES:
        if name == "tensorboard":  # a directory: one TensorBoard run per member
            assert sorted(os.listdir(out / name)) == [f"member_{i:03d}" for i in range(2 * SEEDS)]
            continue
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name

    rows = list(csv.DictReader(open(out / "metrics.csv")))
    assert len(rows) == 4 * TINY["episodes"]
    assert {r["member"] for r in rows} == {"0", "1", "2", "3"} and {float(r["expert_noise_std"]) for r in rows} == {0.3, 0.0}
    # Same compiled program and chunking as the in-memory sweep: identical episode logs.
    for m in swept.members:
        ret = [float(r["return"]) for r in rows if r["member"] == str(m.index)]
        np.testing.assert_allclose(ret, swept.logs[m.index][:, 0], rtol=1e-5)

    s = json.load(open(out / "summary.json"))
    assert s["members"] == 4 and s["compiled_groups"] == 1 and s["device_count"] == 1
    assert s["eval_paths"] == ["eight-bottom-first"]
    for key in ("wall_s", "compile_s", "run_s", "reach_95_last_500", "by_value", "grouping"):
        assert key in s
    r0 = s["member_results"][0]
    for key in ("success_rate_last_500", "success_rate_all", "episodes", "env_steps", "updates", "config"):
        assert key in r0
    # The summary's numbers, recomputed from the episode log in metrics.csv.
    succ = {m: np.array([int(r["success"]) for r in rows if r["member"] == str(m)]) for m in range(4)}
    for m, res in enumerate(s["member_results"]):
        mine = [r for r in rows if r["member"] == str(m)]
        assert res["member"] == m and res["seed"] == TrainConfig().seed + m % SEEDS
        assert res["episodes"] == len(mine) and res["env_steps"] == int(mine[-1]["env_steps"])
        assert res["env_steps"] == sum(int(r["length"]) for r in mine)
        assert res["success_rate_all"] == pytest.approx(succ[m].mean())
        assert res["success_rate_last_500"] == pytest.approx(succ[m][-500:].mean())
    assert 0 < sum(succ[m].sum() for m in succ) < 4 * TINY["episodes"]  # the rates are not all 0 or all 1
    rate = {m: succ[m][-500:].mean() for m in succ}
    assert s["reach_95_last_500"] == sum(v >= 0.95 for v in rate.values())
    assert r0["episodes"] == TINY["episodes"] and r0["config"]["expert_noise_std"] == 0.3
    assert set(r0["eval"]["eight-bottom-first"]) >= {"d_rmse", "reached_fraction"}
    bv = {e["label"]: e for e in s["by_value"]}
    noisy, clean = (sweep.grid_label({"expert_noise_std": v}) for v in (0.3, 0.0))
    assert set(bv) == {noisy, clean} and bv[clean]["members"] == [2, 3]
    assert set(bv[clean]["eval"]["eight-bottom-first"]["d_rmse"]) == {"mean", "std", "n"}
    for label, members in ((noisy, [0, 1]), (clean, [2, 3])):
        e = bv[label]
        assert e["members"] == members and e["n"] == 2
        sr = [rate[m] for m in members]
        assert e["success_rate_last_500"]["mean"] == pytest.approx(np.mean(sr))
        assert e["success_rate_last_500"]["std"] == pytest.approx(np.std(sr, ddof=1))
        assert e["reach_95_last_500"] == sum(v >= 0.95 for v in sr)
        d = [s["member_results"][m]["eval"]["eight-bottom-first"]["d_rmse"] for m in members]
        assert e["eval"]["eight-bottom-first"]["d_rmse"]["mean"] == pytest.approx(np.mean(d))
        assert e["eval"]["eight-bottom-first"]["d_rmse"]["std"] == pytest.approx(np.std(d, ddof=1))

    srows = list(csv.DictReader(open(out / "summary.csv")))
    assert len(srows) == 4 and "d_rmse[eight-bottom-first]" in srows[0] and float(srows[3]["cfg.expert_noise_std"]) == 0.0

    # The saved actor of a member re-evaluates to the recorded d_RMSE.
    apply, params = sweep.load_member_policy(str(out), 3)
    np.testing.assert_array_equal(np.asarray(params), swept.actors[3])
    res = tracking.run_cases(controllers.rl_controller(apply, sim.KCS.max_rudder), params,
                             tracking.make_cases(["eight-bottom-first"]), sim.KCS)
    d = s["member_results"][3]["eval"]["eight-bottom-first"]["d_rmse"]
    np.testing.assert_allclose(float(res.d_rmse[0]), d, rtol=1e-5)

    # A second sweep into the same directory needs --overwrite.
    rc = cli.main(["sweep", "--out", str(out), "--quiet", *flags])
    assert rc == 2 and "--overwrite" in capsys.readouterr().err


# ----------------------------------------------------------------------------- resume


def _sweep_files(d):
    """The result files of a sweep directory (summary.csv without its chunk_episodes column, which a
    resume may change)."""
    import csv

    out = {n: open(os.path.join(d, n), "rb").read() for n in (sweep.METRICS_FILE, sweep.ACTORS_FILE)}
    rows = [r for r in csv.DictReader(open(os.path.join(d, sweep.SUMMARY_CSV)))]
    out[sweep.SUMMARY_CSV] = [{k: v for k, v in r.items() if k != "cfg.chunk_episodes"} for r in rows]
    return out


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory, one_device):
    """A sweep with one-episode chunks that compacts 4 -> 2 members (deterministically: "always")."""
    d = str(tmp_path_factory.mktemp("full") / "sweep")
    r = sweep.run_sweep(TrainConfig(**TINY, chunk_episodes=1), SEEDS, GRID, d, eval_paths=(), devices=one_device,
                        compact="always", progress=False, log=lambda *a: None)
    assert [c["padded_members"] for c in r.summary["groups"][0]["compactions"]] == [2]
    return r, d


@pytest.mark.parametrize("stop_at", ["first chunk", "after compaction"])
def test_resumed_sweep_equals_uninterrupted_exactly(uninterrupted, tmp_path, one_device, monkeypatch, stop_at):
    """Interrupted after a chunk's checkpoint (before or after a compaction), then resumed: bit for bit."""
    full, d_full = uninterrupted
    d = str(tmp_path / "sweep")
    real = sweep.state.save_checkpoint
    seen = []

    def interrupt(path, prog, next_group, batch, wall_s):  # the checkpoint is written, then the process "dies"
        real(path, prog, next_group, batch, wall_s)
        seen.append(batch)
        if batch is not None and (stop_at == "first chunk" or batch.compactions):
            raise KeyboardInterrupt

    kw = dict(eval_paths=(), devices=one_device, compact="always", progress=False, log=lambda *a: None)
    monkeypatch.setattr(sweep.state, "save_checkpoint", interrupt)
    with pytest.raises(KeyboardInterrupt):
        sweep.run_sweep(TrainConfig(**TINY, chunk_episodes=1), SEEDS, GRID, d, **kw)
    monkeypatch.undo()
    assert len(seen[-1].members) == (4 if stop_at == "first chunk" else 2)
    assert not os.path.exists(os.path.join(d, sweep.SUMMARY_FILE))  # it really stopped mid-way
    # chunk_episodes may change on resume; the result may not.
    res = sweep.run_sweep(TrainConfig(**TINY, chunk_episodes=2), SEEDS, GRID, d, resume=True, **kw)
    for m in full.members:
        np.testing.assert_array_equal(res.logs[m.index], full.logs[m.index])
        np.testing.assert_array_equal(res.actors[m.index], full.actors[m.index])
    assert [r["env_steps"] for r in res.summary["member_results"]] == [r["env_steps"] for r in full.summary["member_results"]]
    if stop_at == "after compaction":  # the compaction before the interruption is on record
        assert [c["members_left"] for c in res.summary["groups"][0]["compactions"]][:1] == [2]
    assert _sweep_files(d) == _sweep_files(d_full)
    assert _tensorboard(d, full.members) == _tensorboard(d_full, full.members)  # every episode once, as uninterrupted


def _tensorboard(d, members):
    """Each member's TensorBoard episode series (TensorBoard's reader), keyed by tag."""
    import tbread

    out = {}
    for m in members:
        ea = tbread.read(os.path.join(d, "tensorboard", f"member_{m.index:03d}"))
        out[m.index] = {t: tbread.series(ea, t) for t in ("episode/success", "episode/return", "episode/critic_loss")}
    return out


def test_sweep_writes_one_tensorboard_run_per_member_with_its_hparams(uninterrupted):
    import csv

    import tbread

    r, d = uninterrupted
    rows = list(csv.DictReader(open(os.path.join(d, sweep.METRICS_FILE))))
    assert sorted(os.listdir(os.path.join(d, "tensorboard"))) == [f"member_{m.index:03d}" for m in r.members]
    for m in r.members:
        ea = tbread.read(os.path.join(d, "tensorboard", f"member_{m.index:03d}"))
        mine = [x for x in rows if int(x["member"]) == m.index]
        assert tbread.series(ea, "episode/success") == ([int(x["episode"]) for x in mine],
                                                        [float(x["success"]) for x in mine])
        hp = tbread.hparams(ea)
        assert (hp["seed"], hp["algo"]) == (m.seed, "ddpg")
        assert hp["expert_noise_std"] == pytest.approx(m.values["expert_noise_std"])
        succ = [float(x["success"]) for x in mine]
        assert tbread.series(ea, "hparams/success_last_500")[1] == [pytest.approx(np.mean(succ[-500:]))]


def test_cli_sweep_resume_takes_the_saved_settings(uninterrupted, tmp_path, capsys):
    """``sweep --out D --resume`` alone continues with D's config, seeds and grid; other values are refused."""
    from maritime_jax import cli

    full, d_full = uninterrupted
    d = str(tmp_path / "copy")
    shutil.copytree(d_full, d)
    before = _sweep_files(d)
    for argv, needle in ((["--seeds", "3"], "--seeds differs"), (["--set", "gamma=0.9,0.8"], "--set differs"),
                         (["--gamma", "0.9"], "config differs from the sweep"), (["--overwrite"], "not allowed")):
        rc = cli.main(["sweep", "--out", d, "--resume", "--quiet", *argv])
        err = capsys.readouterr().err
        assert rc == 2 and needle in err and err.count("\n") == 1, err
    assert _sweep_files(d) == before
    rc = cli.main(["sweep", "--out", d, "--resume", "--quiet", "--devices", "1", "--chunk-episodes", "3"])
    assert rc == 0, capsys.readouterr().err
    assert _sweep_files(d) == before  # a finished sweep resumes to the same outputs
    rc = cli.main(["sweep", "--out", str(tmp_path / "none"), "--resume", "--quiet"])
    assert rc == 2 and "--resume: no config.json" in capsys.readouterr().err


@pytest.mark.parametrize("name, content, needle", [
    ("config.json", b"garbage", "invalid JSON"),
    ("config.json", b'{"base": {}, "seeds": 1e999, "grid": {}, "eval_paths": []}', "seeds"),
    ("checkpoint.npz", b"garbage", "checkpoint"),
])
def test_cli_sweep_resume_of_corrupt_files_is_one_line(uninterrupted, tmp_path, capsys, name, content, needle):
    from maritime_jax import cli

    d = str(tmp_path / "copy")
    shutil.copytree(uninterrupted[1], d)
    open(os.path.join(d, name), "wb").write(content)
    def files():  # every file under d, the members' tensorboard/ runs too
        return {p: open(p, "rb").read() for p in (os.path.join(r, n) for r, _, ns in os.walk(d) for n in ns)}

    before = files()
    rc = cli.main(["sweep", "--out", d, "--resume", "--quiet", "--devices", "1"])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and err.count("\n") == 1, err
    assert files() == before


def test_learners_table_aggregates_a_sweep_per_learner_and_expert_setting(uninterrupted, tmp_path):
    """maritime_jax_experiments/learners.py: one cell per (algo, pd_episodes, swept values), statistics over its members."""
    from maritime_jax_experiments import learners

    r, d = uninterrupted
    res = learners.run([d], str(tmp_path / "t"))
    rows = r.summary["member_results"]
    assert len(res["cells"]) == len(GRID["expert_noise_std"])
    for cell in res["cells"]:
        mine = [m for m in rows if m["values"]["expert_noise_std"] == cell["values"]["expert_noise_std"]]
        assert (cell["algo"], cell["pd_episodes"], cell["expert"]) == ("ddpg", TINY["pd_episodes"], True)
        assert sorted(cell["seeds"]) == sorted(m["seed"] for m in mine) and len(mine) == SEEDS
        assert cell["success_last_500"]["mean"] == pytest.approx(np.mean([m["success_rate_last_500"] for m in mine]))
        assert cell["seeds_ge_95"] == sum(m["success_rate_last_500"] >= 0.95 for m in mine)
        firsts = [m["first_learner_success_episode"] for m in mine]
        assert cell["first_learner_success_episode"]["valid"] == sum(f is not None for f in firsts)
        assert cell["first_learner_success_episode"]["n"] == len(firsts)
        assert cell["gains"] == {"kp": 4.0, "kd": 2.0, "lookahead": 2.0}
        g = r.summary["groups"][0]
        assert (cell["group_run_s"], cell["group_members"]) == (g["run_s"], len(g["members"]))
    text = (tmp_path / "t" / "table.md").read_text()
    assert text.count("| - | DDPG | yes |") == 2  # a library sweep has no preset; one row per noise value
    # An earlier table's cells join where no sweep has them: here every cell is the sweep's own.
    again = learners.run([d], str(tmp_path / "t2"), tables=(str(tmp_path / "t" / "results.json"),))
    assert len(again["cells"]) == len(res["cells"])
    old = {"success_all": {"mean": 0.5, "std": 0.1, "n": 2, "of": 3}, "d_rmse": {"p": {"mean": 1.0, "std": 0.0, "n": 1, "of": 1}}}
    assert learners._upgrade(old) == {"success_all": {"mean": 0.5, "std": 0.1, "valid": 2, "n": 3},
                                      "d_rmse": {"p": {"mean": 1.0, "std": 0.0, "valid": 1, "n": 1}}}
