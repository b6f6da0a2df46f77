"""Figs. 3-4: every named path in calm water, each preset's trained DDPG agent beside the LOS-PD baseline.

d_RMSE (paper Eq. 11) under our one waypoint protocol (``maritime_jax.tasks.tracking``), compared with the
paper's calm-water RL numbers. Writes one figure per path (RL and PD tracks on one axes) and an
overview panel figure.
"""

from __future__ import annotations

from experiments import common

NAME = "fig3_4_calm_paths"


def run(ctx: common.Context) -> dict:
    rows, panels = [], []
    for path in ctx.calm_paths:
        case = ctx.lookup(path)
        paper = common.PAPER_CALM_RL.get(path)
        rows.append({"path": path, **common.rl_pd_row(case, paper), "note": common.PAPER_CALM_NOTES.get(path)})
        panels.append(common.rl_pd_panel(case, f"{path} (calm)"))
    plots = common.save_panels(ctx, NAME, panels, [f"{common.slug(r['path'])}.png" for r in rows],
                               "calm_paths_overview.png", 5,
                               f"Calm water: {ctx.learner} per preset ({common.seeds_note(ctx.seeds)}) vs LOS-PD")
    summary = common.rl_pd_summary(rows, "paths", "path")
    return {"paths": rows, "summary": summary, "plots": plots}


def report(r: dict) -> str:
    presets = list(r["paths"][0]["presets"]) if r["paths"] else []
    rows = [[x["path"], common.fmt(x["paper_rl"]), *common.rl_pd_cells(x)] for x in r["paths"]]
    notes = [f"- {x['path']}: {x['note']}" for x in r["paths"] if x["note"]]
    text = (
        "### Figs. 3-4: calm-water paths (d_RMSE in L; every controller under the same protocol)\n\n"
        + common.md_table(["path", "paper RL", *common.rl_pd_header(presets)], rows)
        + "\n\n" + common.summary_sentence(r["summary"], "paths", "on", len(r["paths"]))
        + "\n\n" + common.CELL_NOTE + " " + common.JITTER_NOTE
    )
    if notes:
        text += "\n\n" + "\n".join(notes)
    text += "\n\nPlots: " + ", ".join(f"`{p}`" for p in r["plots"]) + "."
    return text
def main(argv=None) -> int:
    return common.standalone_main(NAME, run, report, __doc__, argv)


if __name__ == "__main__":
    raise SystemExit(main())
