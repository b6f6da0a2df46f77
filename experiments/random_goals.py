"""Fresh random destinations: the trained actor (deterministic, no exploration noise) on the training task.

200 (by default) new episodes of the training task (``maritime_jax.tasks.env``: start at the origin, a
destination at an integer radius 8-27 L and uniform angle, 160-step limit), drawn from a key unrelated
to the training seed. Reports success rate (destination reached within 0.5 L), the outcome split
(reached / passed / time limit), and mean steps; the LOS-PD expert flies the same destinations.
"""

from __future__ import annotations

import functools

import numpy as np

from experiments import common

NAME = "random_goals"


def _rollout(policy, params, keys, env_params, max_steps: int):
    import jax
    import jax.numpy as jnp

    from maritime_jax.tasks import env

    def one(key):
        obs, st = env.reset(key, env_params)

        def body(c, _):
            obs, st, done, reached, passed, steps = c
            a = policy(params, obs)
            obs2, st2, _, term, trunc, info = env.step(None, st, a, env_params)
            act = ~done
            st_new = jax.tree_util.tree_map(lambda n, o: jnp.where(act, n, o), st2, st)
            c_new = (jnp.where(act, obs2, obs), st_new, done | (act & (term | trunc)),
                     reached | (act & info["reached"]), passed | (act & info["passed"]),
                     steps + act.astype(jnp.int32))
            return c_new, st_new.ship[3:5]

        init = (obs, st, jnp.zeros((), bool), jnp.zeros((), bool), jnp.zeros((), bool), jnp.zeros((), jnp.int32))
        (obs, st, done, reached, passed, steps), pos = jax.lax.scan(body, init, None, length=max_steps)
        pos = jnp.concatenate([jnp.zeros((1, 2), pos.dtype), pos], axis=0)  # start at the origin
        return {"goal": st.goal, "reached": reached, "passed": passed, "steps": steps, "position": pos}

    return jax.vmap(one)(keys)


@functools.lru_cache(maxsize=8)
def _compiled(policy, max_steps: int):
    """Jitted rollout of ``policy`` vmapped over a leading parameter-set axis (one compile for all)."""
    import jax

    per_params = functools.partial(_rollout, policy, max_steps=max_steps)
    return jax.jit(jax.vmap(per_params, in_axes=(0, None, None)))


@functools.lru_cache(maxsize=8)
def _rl_or_pd_policy(actor_apply, max_rudder: float):
    def policy(params, obs):
        import jax.numpy as jnp

        from maritime_jax.control import guidance

        actor_params, los_params, use_rl = params
        a_rl = jnp.reshape(actor_apply(actor_params, obs), ())
        a_pd = guidance.rudder_to_action(guidance.los_pd(obs, los_params, max_rudder), max_rudder)
        return jnp.where(use_rl, a_rl, a_pd)

    return policy


def evaluate(actor_apply, actor_params, n: int, seed: int, max_steps: int, substeps: int,
             vessel) -> dict[str, dict]:
    """The RL actor and LOS-PD steering ``vessel`` to the same ``n`` random destinations:
    ``{"rl": outcome, "pd": outcome}``."""
    import jax
    import jax.numpy as jnp

    from maritime_jax.tasks import env
    from maritime_jax.control import controllers

    keys = jax.random.split(jax.random.PRNGKey(seed), n)
    p = env.EnvParams(vessel=vessel, max_steps=max_steps, substeps=substeps)
    los = controllers.pd_controller(vessel.max_rudder).params
    one = lambda flag: (actor_params, los, jnp.asarray(flag))  # noqa: E731
    batch = jax.tree_util.tree_map(lambda a, b: jnp.stack([jnp.asarray(a), jnp.asarray(b)]), one(True), one(False))
    policy = _rl_or_pd_policy(actor_apply, float(vessel.max_rudder))
    out = jax.device_get(jax.block_until_ready(_compiled(policy, max_steps)(batch, keys, p)))
    return {label: {k: np.asarray(v)[i] for k, v in out.items()} for i, label in enumerate(("rl", "pd"))}


def stats(o: dict) -> dict:
    reached, passed, steps = o["reached"], o["passed"], o["steps"]
    radius = np.linalg.norm(o["goal"], axis=-1)
    timeout = ~reached & ~passed
    bins = [(8, 12), (13, 17), (18, 22), (23, 27)]
    by_r = {}
    for lo, hi in bins:
        m = (radius >= lo - 0.01) & (radius <= hi + 0.01)
        by_r[f"{lo}-{hi}"] = {"episodes": int(m.sum()), "success_rate": float(reached[m].mean()) if m.any() else None}
    return {
        "episodes": int(len(reached)),
        "success_rate": float(reached.mean()),
        "passed_rate": float(passed.mean()),
        "time_limit_rate": float(timeout.mean()),
        "mean_steps": float(steps.mean()),
        "mean_steps_success": float(steps[reached].mean()) if reached.any() else None,
        "mean_steps_per_L_success": float((steps[reached] / radius[reached]).mean()) if reached.any() else None,
        "success_by_radius": by_r,
    }


def _plot(file: str, outs: dict, max_steps: int) -> str:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 5.4), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(outs), squeeze=False)[0]
    for ax, (label, o) in zip(axes, outs.items()):
        for i in range(len(o["reached"])):
            s = int(o["steps"][i])
            color = "tab:green" if o["reached"][i] else "tab:red"
            ax.plot(o["position"][i, : s + 1, 0], o["position"][i, : s + 1, 1], color=color, lw=0.5, alpha=0.5)
        g = o["goal"]
        ax.scatter(g[o["reached"], 0], g[o["reached"], 1], s=10, c="tab:green", label="reached", zorder=3)
        ax.scatter(g[~o["reached"], 0], g[~o["reached"], 1], s=18, c="tab:red", marker="x", label="not reached",
                   zorder=3)
        ax.plot([0], [0], "ks", ms=5, label="start")
        ax.set_aspect("equal", adjustable="datalim")
        ax.invert_yaxis()
        ax.grid(True, lw=0.4, alpha=0.5)
        ax.set_xlabel("x [L]")
        ax.set_ylabel("y [L]")
        ax.set_title(f"{label}: success {o['reached'].mean():.3f} over {len(o['reached'])} destinations")
        ax.legend(fontsize=7, loc="upper right")
    fig.suptitle(f"Fresh random destinations (8-27 L, {max_steps}-step limit), deterministic controllers")
    fig.savefig(file, dpi=120)
    return file


def run(ctx: common.Context) -> dict:
    import time

    from maritime_jax.training.runs import load_run

    d = ctx.train("expert")
    cfg, _ = load_run(d)
    actor_apply, params = ctx.policy("expert")
    n, seed = ctx.random_goal_episodes, common.RANDOM_GOAL_SEED
    common.say(f"[random_goals] {n} fresh destinations (seed {seed}), RL actor without noise and LOS-PD")
    t0 = time.perf_counter()
    both = evaluate(actor_apply, params, n, seed, cfg.max_steps, cfg.substeps, ctx.ship(cfg.vessel))
    outs = {"DDPG (RL)": both["rl"], "LOS-PD": both["pd"]}
    ctx.timings["random_goals_s"] = round(time.perf_counter() - t0, 2)
    f = _plot(ctx.path(NAME, "random_goals.png"), outs, cfg.max_steps)
    rl, pd = stats(outs["DDPG (RL)"]), stats(outs["LOS-PD"])
    train_succ = ctx.training_record("expert")["summary"]
    return {"seed": seed, "episodes": n, "max_steps": cfg.max_steps, "rl": rl, "pd": pd,
            "training_success_last_500": train_succ.get("success_rate_last_500"),
            "plots": [ctx.rel(f)]}


def report(r: dict) -> str:
    rl, pd = r["rl"], r["pd"]
    rows = [
        ["success rate", common.fmt(rl["success_rate"], 3), common.fmt(pd["success_rate"], 3)],
        ["passed the destination", common.fmt(rl["passed_rate"], 3), common.fmt(pd["passed_rate"], 3)],
        [f"hit the {r['max_steps']}-step limit", common.fmt(rl["time_limit_rate"], 3),
         common.fmt(pd["time_limit_rate"], 3)],
        ["mean steps (all episodes)", common.fmt(rl["mean_steps"], 1), common.fmt(pd["mean_steps"], 1)],
        ["mean steps (successful)", common.fmt(rl["mean_steps_success"], 1), common.fmt(pd["mean_steps_success"], 1)],
        ["mean steps per L of radius (successful)", common.fmt(rl["mean_steps_per_L_success"], 2),
         common.fmt(pd["mean_steps_per_L_success"], 2)],
    ]
    for b, v in rl["success_by_radius"].items():
        rows.append([f"success, radius {b} L (n={v['episodes']})", common.fmt(v["success_rate"], 3),
                     common.fmt(pd["success_by_radius"][b]["success_rate"], 3)])
    return (f"### Fresh random destinations ({r['episodes']} episodes, seed {r['seed']}, no exploration noise)\n\n"
            "Not an experiment of the paper (no paper number): a check that the trained actor solves the "
            "training task on destinations it has not seen. For reference, the training run's success over "
            f"its last 500 (noisy) episodes: {common.fmt(r['training_success_last_500'], 3)}.\n\n"
            + common.md_table(["quantity", "DDPG (RL)", "LOS-PD"], rows)
            + "\n\nPlot: " + ", ".join(f"`{p}`" for p in r["plots"]) + ".")


def main(argv=None) -> int:
    return common.standalone_main(NAME, run, report, __doc__, argv)


if __name__ == "__main__":
    raise SystemExit(main())
