"""Table 3 / Fig. 5: the six wind cases, the trained DDPG agent beside the LOS-PD baseline.

The agent was trained in calm water (as in the paper) and is evaluated in a constant wind (V_w in
U_des, β_w the direction it blows towards, rad). One figure per case and an overview panel figure.
"""

from __future__ import annotations

import math

import numpy as np

from experiments import common

NAME = "table3_wind"


def paper_case(path: str, wind) -> dict | None:
    for c in common.PAPER_WIND_RL:
        if c["path"] == path and math.isclose(c["wind_speed"], wind[0]) and math.isclose(c["wind_dir"], wind[1],
                                                                                         abs_tol=1e-6):
            return c
    return None


def run(ctx: common.Context) -> dict:
    from maritime_jax.plots import save_track_panels

    ctx.train("expert")
    rows, panels, plots = [], [], []
    for k, (path, wind) in enumerate(ctx.wind_cases):
        vw, bw = float(wind[0]), float(wind[1])
        case = ctx.lookup(path, (vw, bw))
        paper = paper_case(path, (vw, bw))
        rl, pd = case["rl"], case["pd"]
        rows.append({
            "case": paper["case"] if paper else k + 1,
            "path": path, "wind_speed": vw, "wind_dir": bw,
            "paper_rl": paper["d_rmse"] if paper else None,
            "paper_fig5": paper["fig5"] if paper else None,
            "rl": common.short_record(rl),
            "rl_jitter": case["rl_jitter"],
            "pd": common.short_record(pd),
            "rl_vs_paper": common.verdict(rl["d_rmse"], paper["d_rmse"] if paper else None),
            "rl_minus_pd": rl["d_rmse"] - pd["d_rmse"],
        })
        title = f"case {rows[-1]['case']}: {path}, $V_w$={vw:g}, $\\beta_w$={bw:.3f}"
        panel = common.rl_pd_panel(case, title, wind_speed=vw, wind_dir=bw)
        panels.append(panel)
        f = ctx.path(NAME, f"case{rows[-1]['case']}_{common.slug(path)}.png")
        save_track_panels(f, [panel], ncols=1, panel_size=(6.0, 5.5))
        plots.append(ctx.rel(f))
    overview = ctx.path(NAME, "wind_cases_overview.png")
    save_track_panels(overview, panels, ncols=min(3, len(panels)),
                      suptitle="Wind (Table 3): DDPG trained in calm water vs LOS-PD")
    plots.insert(0, ctx.rel(overview))
    with_paper = [r for r in rows if r["paper_rl"] is not None]
    summary = {
        "cases_with_paper_number": len(with_paper),
        "rl_meets_paper": sum(r["rl"]["d_rmse"] <= r["paper_rl"] for r in with_paper),
        "rl_beats_pd": sum(r["rl"]["d_rmse"] < r["pd"]["d_rmse"] for r in rows),
        "mean_rl": float(np.mean([r["rl"]["d_rmse"] for r in with_paper])) if with_paper else None,
        "mean_pd": float(np.mean([r["pd"]["d_rmse"] for r in with_paper])) if with_paper else None,
        "mean_paper_rl": float(np.mean([r["paper_rl"] for r in with_paper])) if with_paper else None,
        "rl_max_jitter_spread_rel": max((r["rl_jitter"]["spread_rel"] for r in rows if r["rl_jitter"]), default=None),
        "rl_incomplete_cases": [r["case"] for r in rows if r["rl"]["waypoints_missed"] > 0 or not r["rl"]["completed"]],
        "pd_incomplete_cases": [r["case"] for r in rows if r["pd"]["waypoints_missed"] > 0 or not r["pd"]["completed"]],
    }
    return {"cases": rows, "summary": summary, "plots": plots}


def report(r: dict) -> str:
    rows = []
    for x in r["cases"]:
        rl, pd = x["rl"], x["pd"]
        paper = common.fmt(x["paper_rl"]) + (f" ({x['paper_fig5']:.4f} in Fig. 5)" if x["paper_fig5"] else "")
        rows.append([
            str(x["case"]), x["path"], f"{x['wind_speed']:g}", f"{x['wind_dir']:.4f}", paper,
            common.fmt(rl["d_rmse"]), common.jitter_cell(x["rl_jitter"]), common.fmt(pd["d_rmse"]),
            f"{rl['waypoints_reached']}/{rl['waypoints_total']}", f"{pd['waypoints_reached']}/{pd['waypoints_total']}",
            x["rl_vs_paper"], "RL" if rl["d_rmse"] < pd["d_rmse"] else "PD",
        ])
    s = r["summary"]
    text = (
        "### Table 3 / Fig. 5: wind cases (d_RMSE in L; RL trained in calm water)\n\n"
        + common.md_table(["case", "path", "V_w", "beta_w (rad)", "paper RL", "our RL", "our RL, jittered (min-max)", "our PD",
                           "RL wp reached",
                           "PD wp reached", "our RL vs paper", "better here"], rows)
        + f"\n\nOur RL meets or beats the paper in {s['rl_meets_paper']} of {s['cases_with_paper_number']} cases "
          f"(mean: ours {common.fmt(s['mean_rl'])}, paper {common.fmt(s['mean_paper_rl'])}, our PD "
          f"{common.fmt(s['mean_pd'])}); our RL beats our PD in {s['rl_beats_pd']} of {len(r['cases'])}."
    )
    if s["rl_incomplete_cases"]:
        text += f" RL missed waypoints in case(s) {', '.join(map(str, s['rl_incomplete_cases']))}."
    if s["pd_incomplete_cases"]:
        text += f" PD missed waypoints in case(s) {', '.join(map(str, s['pd_incomplete_cases']))}."
    text += "\n\nPlots: " + ", ".join(f"`{p}`" for p in r["plots"]) + "."
    return text


def main(argv=None) -> int:
    return common.standalone_main(NAME, run, report, __doc__, argv)


if __name__ == "__main__":
    raise SystemExit(main())
