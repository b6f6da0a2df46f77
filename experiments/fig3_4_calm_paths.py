"""Figs. 3-4: every named path in calm water, the trained DDPG agent beside the LOS-PD baseline.

d_RMSE (paper Eq. 11) under our one waypoint protocol (``maritime_jax.evaluate``), compared with the
paper's calm-water RL numbers. Writes one figure per path (RL and PD tracks on one axes) and an
overview panel figure.
"""

from __future__ import annotations

import numpy as np

from experiments import common

NAME = "fig3_4_calm_paths"


def run(ctx: common.Context) -> dict:
    from maritime_jax.plots import save_track_panels

    ctx.train("expert")
    rows, panels, plots = [], [], []
    for path in ctx.calm_paths:
        case = ctx.lookup(path)
        paper = common.PAPER_CALM_RL.get(path)
        rl, pd = case["rl"], case["pd"]
        rows.append({
            "path": path,
            "paper_rl": paper,
            "rl": common.short_record(rl),
            "rl_jitter": case["rl_jitter"],
            "pd": common.short_record(pd),
            "rl_vs_paper": common.verdict(rl["d_rmse"], paper),
            "rl_minus_pd": rl["d_rmse"] - pd["d_rmse"],
            "note": common.PAPER_CALM_NOTES.get(path),
        })
        panel = common.rl_pd_panel(case, f"{path} (calm)")
        panels.append(panel)
        f = ctx.path(NAME, f"{common.slug(path)}.png")
        save_track_panels(f, [panel], ncols=1, panel_size=(6.0, 5.5))
        plots.append(ctx.rel(f))
    overview = ctx.path(NAME, "calm_paths_overview.png")
    save_track_panels(overview, panels, ncols=min(5, len(panels)),
                      suptitle="Calm water: DDPG (trained with the LOS-PD expert) vs LOS-PD")
    plots.insert(0, ctx.rel(overview))

    with_paper = [r for r in rows if r["paper_rl"] is not None]
    summary = {
        "paths_with_paper_number": len(with_paper),
        "rl_meets_paper": sum(r["rl"]["d_rmse"] <= r["paper_rl"] for r in with_paper),
        "rl_beats_pd": sum(r["rl"]["d_rmse"] < r["pd"]["d_rmse"] for r in rows),
        "mean_rl_paper_paths": float(np.mean([r["rl"]["d_rmse"] for r in with_paper])) if with_paper else None,
        "mean_pd_paper_paths": float(np.mean([r["pd"]["d_rmse"] for r in with_paper])) if with_paper else None,
        "mean_paper_rl": float(np.mean([r["paper_rl"] for r in with_paper])) if with_paper else None,
        "rl_max_jitter_spread_rel": max((r["rl_jitter"]["spread_rel"] for r in rows if r["rl_jitter"]), default=None),
        "rl_incomplete_paths": [r["path"] for r in rows if r["rl"]["waypoints_missed"] > 0 or not r["rl"]["completed"]],
        "pd_incomplete_paths": [r["path"] for r in rows if r["pd"]["waypoints_missed"] > 0 or not r["pd"]["completed"]],
    }
    return {"paths": rows, "summary": summary, "plots": plots}


def report(r: dict) -> str:
    rows = []
    for x in r["paths"]:
        rl, pd = x["rl"], x["pd"]
        rows.append([
            x["path"], common.fmt(x["paper_rl"]), common.fmt(rl["d_rmse"]), common.jitter_cell(x["rl_jitter"]),
            common.fmt(pd["d_rmse"]),
            f"{rl['waypoints_reached']}/{rl['waypoints_total']}", f"{pd['waypoints_reached']}/{pd['waypoints_total']}",
            x["rl_vs_paper"], "RL" if rl["d_rmse"] < pd["d_rmse"] else "PD",
        ])
    s = r["summary"]
    notes = [f"- {x['path']}: {x['note']}" for x in r["paths"] if x["note"]]
    text = (
        "### Figs. 3-4: calm-water paths (d_RMSE in L; RL and PD under the same protocol)\n\n"
        + common.md_table(["path", "paper RL", "our RL", "our RL, jittered (min-max)", "our PD", "RL wp reached",
                           "PD wp reached", "our RL vs paper", "better here"], rows)
        + f"\n\nOur RL meets or beats the paper on {s['rl_meets_paper']} of {s['paths_with_paper_number']} paths "
          f"with a paper number (mean d_RMSE over them: ours {common.fmt(s['mean_rl_paper_paths'])}, paper "
          f"{common.fmt(s['mean_paper_rl'])}, our PD {common.fmt(s['mean_pd_paper_paths'])}); our RL beats our PD "
          f"on {s['rl_beats_pd']} of {len(r['paths'])} paths."
    )
    if s["rl_incomplete_paths"]:
        text += f" RL missed waypoints on: {', '.join(s['rl_incomplete_paths'])}."
    if s["pd_incomplete_paths"]:
        text += f" PD missed waypoints on: {', '.join(s['pd_incomplete_paths'])}."
    text += "\n\n" + common.JITTER_NOTE
    if notes:
        text += "\n\n" + "\n".join(notes)
    text += "\n\nPlots: " + ", ".join(f"`{p}`" for p in r["plots"]) + "."
    return text


def main(argv=None) -> int:
    return common.standalone_main(NAME, run, report, __doc__, argv)


if __name__ == "__main__":
    raise SystemExit(main())
