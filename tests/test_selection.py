"""Policy selection (``select_every`` > 0, training/selection.py): the slots hold the policy at each crossing
of a multiple of ``select_every`` (checked block by block against the compiled block runner), the run
deploys the best-scoring candidate, the scores are the single-policy evaluator's, a resumed run selects
the uninterrupted run's policy, and a sweep member deploys its own best candidate."""

import json
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from maritime_jax.training import presets, runs, selection
from test_experiments import TINY

EVERY = 4
CFG = presets.preset_config("default", **TINY, select_every=EVERY, select_paths=2)


def test_record_fills_the_latest_slot_crossed():
    """Against a plain-Python reference over random block increments (some crossing two thresholds)."""
    k, every = 6, 3
    s = selection.Snapshots(params=jnp.zeros((k, 2)), at=jnp.full((k,), -1, jnp.int32), selected=jnp.int32(-1))
    rec = jax.jit(selection.record, static_argnums=4)
    want_at, want_p = [-1] * k, [0.0] * k
    done = 0
    for step, inc in enumerate(np.random.default_rng(0).integers(0, 5, 20)):
        new = done + int(inc)
        s = rec(s, jnp.int32(done), jnp.int32(new), jnp.full((2,), float(step + 1)), every)
        if new // every > done // every and new // every - 1 < k:
            want_at[new // every - 1], want_p[new // every - 1] = new, float(step + 1)
        done = new
    assert np.asarray(s.at).tolist() == want_at
    np.testing.assert_array_equal(np.asarray(s.params)[:, 0], want_p)


def test_deployed_takes_the_selected_slot_with_and_without_a_member_axis():
    params = jnp.arange(24.0).reshape(2, 3, 4)  # 2 members, 3 slots, 4 parameters
    last = -jnp.ones((2, 4))
    s = selection.Snapshots(params=params, at=jnp.zeros((2, 3), jnp.int32), selected=jnp.array([1, 3]))
    got = np.asarray(selection.deployed(s, last))
    np.testing.assert_array_equal(got, np.stack([params[0, 1], last[1]]))
    for m in range(2):
        one = jax.tree_util.tree_map(lambda a, m=m: a[m], s)
        np.testing.assert_array_equal(np.asarray(selection.deployed(one, last[m])), got[m])
    unselected = s.replace(selected=jnp.array([-1, -1]))
    np.testing.assert_array_equal(np.asarray(selection.deployed(unselected, last)), np.asarray(last))


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    from maritime_jax.training.sweep import run_sweep

    root = tmp_path_factory.mktemp("selection")
    a, b, s = (str(root / n) for n in ("a", "b", "sweep"))
    ts, summary = runs.run_training(CFG, a, progress=False, tensorboard=False)
    runs.run_training(CFG, b, progress=False, tensorboard=False, stop_after_chunks=1)
    ts_b, summary_b = runs.run_training(CFG, b, resume=True, progress=False, tensorboard=False)
    swept = run_sweep(CFG, seeds=2, out=s, eval_paths=(), progress=False, tensorboard=False, keep_states=True,
                      log=lambda *_: None)
    return {"a": a, "b": b, "ts": ts, "summary": summary, "ts_b": ts_b, "summary_b": summary_b, "sweep": s,
            "swept": swept}


def test_slots_hold_the_policy_at_each_crossing_block_by_block(trained):
    """One block per call of the compiled runner from the run's initial state: whenever the finished
    episodes cross a multiple of select_every, the slot holds that block's policy; the end state is the
    chunked run's."""
    from maritime_jax.agents import learner as learner_mod
    from maritime_jax.training import config as config_mod

    hp = config_mod.hyperparams(CFG)
    comp = runs.compile_run(CFG, hp)
    learner = learner_mod.make(CFG)
    state = comp.init(jax.random.PRNGKey(CFG.seed), hp)
    seen = {}
    while int(state.completed) < CFG.episodes:
        before = int(state.completed)
        state = comp.run_blocks(state, hp, jnp.int32(1))
        after = int(state.completed)
        if after // EVERY > before // EVERY and after // EVERY - 1 < selection.slots(CFG):
            seen[after // EVERY - 1] = (after, np.asarray(learner.policy(state.agent)))
    snaps = trained["ts"].snapshots
    assert sorted(seen) == list(range(selection.slots(CFG))) == list(range(4))
    for k, (after, policy) in seen.items():
        assert int(snaps.at[k]) == after
        np.testing.assert_array_equal(np.asarray(snaps.params[k]), policy)
    np.testing.assert_array_equal(np.asarray(learner.policy(state.agent)),
                                  np.asarray(learner.policy(trained["ts"].agent)))


def test_the_best_scoring_candidate_is_deployed(trained):
    rec = trained["summary"]["selection"]
    snaps = trained["ts"].snapshots
    cand = [k for k in range(4) if int(snaps.at[k]) >= CFG.pd_episodes]
    assert rec["episodes"] == [int(snaps.at[k]) for k in cand] + [CFG.episodes] and len(cand) == 2
    best = int(np.argmin(rec["scores"]))
    assert rec["chosen_score"] == min(rec["scores"]) and rec["last_score"] == rec["scores"][-1]
    assert rec["chosen_episodes"] == rec["episodes"][best]
    assert int(snaps.selected) == (cand[best] if best < len(cand) else 4)
    _, params = runs.load_policy(trained["a"])
    from maritime_jax.agents import learner as learner_mod

    want = snaps.params[cand[best]] if best < len(cand) else learner_mod.make(CFG).policy(trained["ts"].agent)
    np.testing.assert_array_equal(np.asarray(params), np.asarray(want))
    assert json.load(open(os.path.join(trained["a"], "summary.json")))["selection"] == rec


def test_a_score_is_the_mean_ratio_to_pd_of_the_single_policy_evaluator(trained):
    """The last iterate's score equals the ratio computed case by case with run_cases for that policy
    and for LOS-PD with the run's gains."""
    from maritime_jax.agents import learner as learner_mod
    from maritime_jax.control.controllers import pd_controller, rl_controller
    from maritime_jax.sim import KCS
    from maritime_jax.tasks import tracking, waypoint

    cases = selection.validation_cases(2)
    assert cases.num_cases == 8 and np.asarray(cases.disturbance.wind_speed)[:4].tolist() == [0.0] * 4
    assert np.all(np.asarray(cases.disturbance.wind_speed)[4:] <= selection.WIND_MAX)
    fn, p = pd_controller(KCS.max_rudder)
    pd = np.asarray(tracking.run_cases(fn, p, cases, KCS).d_rmse, np.float64)
    actor = learner_mod.make(CFG).policy(trained["ts"].agent)
    rl_fn = rl_controller(learner_mod.policy_apply(CFG), KCS.max_rudder)
    rl = np.asarray(tracking.run_cases(rl_fn, actor, cases, KCS, waypoint.TASK.tracking_observation).d_rmse)
    want = float(np.mean(rl / np.maximum(pd, selection.PD_FLOOR)))
    assert trained["summary"]["selection"]["last_score"] == pytest.approx(want, rel=1e-4)


def test_a_resumed_run_selects_the_uninterrupted_runs_policy(trained):
    a, b = trained["ts"].snapshots, trained["ts_b"].snapshots
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    drop = lambda r: {k: v for k, v in r.items() if k != "seconds"}  # noqa: E731
    assert drop(trained["summary_b"]["selection"]) == drop(trained["summary"]["selection"])
    for run, summary in ((trained["a"], trained["summary"]), (trained["b"], trained["summary_b"])):
        with open(os.path.join(run, runs.SUMMARY_FILE)) as f:  # the written summary holds the selection
            assert json.load(f)["selection"] == summary["selection"]


def test_a_sweep_member_deploys_its_best_candidate_and_checkpoints_its_slots(trained):
    """Each member's actors.npz entry is its own best-scoring candidate (a sweep member equals the single
    run up to float reassociation, so its scores are its own), and its kept state deploys it; the
    checkpoint holds the final slots."""
    from maritime_jax.agents import learner as learner_mod
    from maritime_jax.training.loop import deployed_policy
    from maritime_jax.training.sweep import group_members, load_checkpoint, make_members

    actors = np.load(os.path.join(trained["sweep"], "actors.npz"))
    summary = json.load(open(os.path.join(trained["sweep"], "summary.json")))
    members = make_members(CFG, 2, {})
    prog, _, _ = load_checkpoint(os.path.join(trained["sweep"], "checkpoint.npz"), members,
                                 group_members(members), False)
    for m, rec in enumerate(summary["selection"]["members"]):
        state = trained["swept"].states[m]
        assert rec["member"] == m and rec["seed"] == CFG.seed + m
        at = np.asarray(state.snapshots.at)
        np.testing.assert_array_equal(prog.snapshots[m][0], at)
        np.testing.assert_array_equal(prog.snapshots[m][1], np.asarray(state.snapshots.params))
        cand = [k for k in range(len(at)) if at[k] >= CFG.pd_episodes]
        assert rec["episodes"] == [int(at[k]) for k in cand] + [CFG.episodes]
        best = int(np.argmin(rec["scores"]))
        want = state.snapshots.params[cand[best]] if best < len(cand) else learner_mod.make(CFG).policy(state.agent)
        np.testing.assert_array_equal(actors[f"m{m}"], np.asarray(want))
        np.testing.assert_array_equal(np.asarray(deployed_policy(learner_mod.make(CFG), state)), actors[f"m{m}"])
    assert summary["selection"]["every"] == EVERY and summary["selection"]["validation_paths"] == 2
