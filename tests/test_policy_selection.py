"""maritime_jax_experiments.policy_selection: the sweep's per-chunk snapshots (``run_sweep``'s
``progress_fn``) end at the deployed policy, the scores are the single-policy evaluator's, and the
selected sweep deploys each member's best-scoring snapshot."""

import json
import os

import numpy as np
import pytest

from maritime_jax_experiments import policy_selection as ps
from test_experiments import TINY


@pytest.fixture(scope="module")
def selected(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("select") / "sweep")
    overrides = {k: v for k, v in TINY.items() if k != "chunk_episodes"}
    sel = ps.run("default", seeds=2, every=4, out=out, val_paths=2, val_jitter=1, overrides=overrides,
                 progress=False)
    return out, sel


def test_snapshots_end_at_the_deployed_policy_and_the_best_is_deployed(selected):
    out, sel = selected
    rec = json.load(open(os.path.join(sel, "selection.json")))
    last = np.load(os.path.join(out, "actors.npz"))
    chosen = np.load(os.path.join(sel, "actors.npz"))
    assert [m["member"] for m in rec["members"]] == [0, 1] and sorted(chosen.files) == ["m0", "m1"]
    for m in rec["members"]:
        eps = m["episodes"]
        assert eps == sorted(eps) and len(eps) >= 2 and eps[0] >= TINY["pd_episodes"] and eps[-1] == TINY["episodes"]
        assert m["chosen_score"] == min(m["scores"]) and m["last_score"] == m["scores"][-1]
        assert m["chosen_episodes"] == eps[int(np.argmin(m["scores"]))]
        if m["chosen_episodes"] == eps[-1]:
            np.testing.assert_array_equal(chosen[f"m{m['member']}"], last[f"m{m['member']}"])


def test_a_score_is_the_mean_ratio_to_pd_of_the_single_policy_evaluator(selected):
    """The last snapshot's score, from run_policies over all snapshots, equals the ratio computed case
    by case with run_cases for that one policy and for LOS-PD."""
    import jax

    from maritime_jax.control.controllers import pd_controller, rl_controller
    from maritime_jax.sim import KCS
    from maritime_jax.tasks import tracking, waypoint
    from maritime_jax.training import config as config_mod
    from maritime_jax.training import sweep

    out, sel = selected
    rec = json.load(open(os.path.join(sel, "selection.json")))
    summary = json.load(open(os.path.join(out, "summary.json")))
    cfg = config_mod.from_dict(summary["member_results"][0]["config"])
    actor = np.load(os.path.join(out, "actors.npz"))["m0"]
    cases = ps.validation_cases(2, 1)
    assert len(cases.names) == 4 and np.asarray(cases.disturbance.wind_speed)[:2].tolist() == [0.0, 0.0]
    fn, p = pd_controller(KCS.max_rudder)
    pd = np.asarray(jax.device_get(tracking.run_cases(fn, p, cases, KCS).d_rmse), np.float64)
    rl_fn = rl_controller(sweep.member_actor_apply(cfg), KCS.max_rudder)
    rl = np.asarray(jax.device_get(tracking.run_cases(rl_fn, actor, cases, KCS, waypoint.TASK.tracking_observation).d_rmse))
    want = float(np.mean(rl / np.maximum(pd, ps.PD_FLOOR)))
    assert rec["members"][0]["last_score"] == pytest.approx(want, rel=1e-4)
