"""Figures: paper-style track plots (and, later, training curves).

Everything renders through matplotlib's Agg canvas on explicit :class:`~matplotlib.figure.Figure`
objects: no ``pyplot``, no change to the global backend or rcParams. Lengths are in L.
"""

from __future__ import annotations

import math
import os
from typing import Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon
from matplotlib.transforms import ScaledTranslation


def _new_figure(figsize) -> Figure:
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, file, dpi: int) -> str:
    file = os.fspath(file)
    parent = os.path.dirname(file)
    if parent:
        os.makedirs(parent, exist_ok=True)
    fig.savefig(file, dpi=dpi, format="png")
    return file


# ============================================================================= track plots

_HULL = np.array([  # body frame (x forward, y to port), length 1 centred on midships
    [0.50, 0.0], [0.38, 0.5], [0.20, 0.5], [-0.42, 0.5], [-0.50, 0.36],
    [-0.50, -0.36], [-0.42, -0.5], [0.20, -0.5], [0.38, -0.5],
])


def hull_outline(x: float, y: float, psi: float, beam: float, length: float = 1.0) -> np.ndarray:
    """Ship outline polygon ``(9, 2)`` in earth coordinates (L) at ``(x, y)`` with heading ``psi`` (rad);
    ``beam`` is the vessel's B/L (:attr:`maritime_jax.sim.Vessel.B` over ``L``)."""
    body = _HULL * np.array([length, beam])
    c, s = math.cos(psi), math.sin(psi)
    rot = np.array([[c, -s], [s, c]])
    return body @ rot.T + np.array([x, y])


class TrackLine:
    """One track for :func:`draw_tracks`: ``position`` (S+1, 2) L, ``psi`` (S+1,) rad, a legend ``label``.

    ``d_rmse`` (L) is appended to the label when given; ``color`` / ``linestyle`` are matplotlib styles;
    ``beam`` (the vessel's B/L) draws hull outlines along the track where there are headings.
    """

    def __init__(self, position, psi=None, label: str | None = None, d_rmse: float | None = None,
                 color: str | None = None, linestyle: str = "-", beam: float | None = None):
        self.position = np.asarray(position, dtype=float).reshape(-1, 2)
        self.psi = None if psi is None else np.asarray(psi, dtype=float).reshape(-1)
        self.label = label
        self.d_rmse = d_rmse
        self.color = color
        self.linestyle = linestyle
        self.beam = beam


def _wind_arrow(ax, wind_speed: float, wind_dir: float, invert_y: bool) -> None:
    """Arrow (fixed size, upper-left corner) pointing where the wind blows, labelled with V_w."""
    c, s = math.cos(wind_dir), math.sin(wind_dir) * (-1.0 if invert_y else 1.0)  # display direction
    half = 14.0 / 72.0  # inches
    tip = ax.transAxes + ScaledTranslation(half * c, half * s, ax.figure.dpi_scale_trans)
    ax.annotate("", xy=(0.11, 0.86), xycoords=tip, xytext=(-28.0 * c, -28.0 * s), textcoords="offset points",
                arrowprops=dict(arrowstyle="-|>", color="tab:blue", lw=1.8))
    ax.text(0.11, 0.95, f"wind $V_w$={wind_speed:g}", transform=ax.transAxes, ha="center", va="center",
            fontsize=8, color="tab:blue")


def draw_tracks(ax, waypoints, tracks: Sequence[TrackLine], *, wind_speed: float = 0.0, wind_dir: float = 0.0,
                title: str | None = None, outlines: int = 12, legend: bool = True, invert_y: bool = True) -> None:
    """Draw a desired path and one or more actual tracks on ``ax``.

    The desired path is the polyline through ``waypoints`` (K, 2) with waypoint markers (the first
    one as a start marker); each track is a line with ``outlines`` hull outlines (scaled to L, of the
    track's ``beam``) evenly spaced in time when it has headings and a beam; a wind arrow is drawn
    when ``wind_speed > 0``.
    Equal aspect, axes in L. ``invert_y`` (default) draws y downwards as the authors' figures do
    (so a positive-yaw, starboard turn is clockwise on the page and "eight-bottom-first" starts with
    the bottom circle).
    """
    wp = np.asarray(waypoints, dtype=float).reshape(-1, 2)
    ax.plot(wp[:, 0], wp[:, 1], "--", color="0.45", lw=1.0, label="desired path", zorder=1)
    ax.plot(wp[1:, 0], wp[1:, 1], "o", ms=4.5, mfc="none", mec="k", mew=0.9, label="waypoints", zorder=2)
    ax.plot(wp[:1, 0], wp[:1, 1], "s", ms=5.5, color="k", label="start", zorder=2)
    default_colors = ["tab:red", "tab:green", "tab:purple", "tab:orange", "tab:brown"]
    for j, tr in enumerate(tracks):
        color = tr.color or default_colors[j % len(default_colors)]
        label = tr.label or ("track" if len(tracks) == 1 else f"track {j + 1}")
        if tr.d_rmse is not None:
            label = f"{label} ($d_{{RMSE}}$={tr.d_rmse:.4f} L)"
        ax.plot(tr.position[:, 0], tr.position[:, 1], tr.linestyle, color=color, lw=1.4, label=label, zorder=3)
        if tr.psi is not None and tr.beam is not None and outlines > 0 and len(tr.psi) > 0:
            idx = np.unique(np.linspace(0, len(tr.psi) - 1, outlines).round().astype(int))
            for k in idx:
                poly = hull_outline(tr.position[k, 0], tr.position[k, 1], tr.psi[k], tr.beam)
                ax.add_patch(Polygon(poly, closed=True, fc=color, ec="k", lw=0.7, alpha=0.9, zorder=4))
    if wind_speed > 0:
        _wind_arrow(ax, wind_speed, wind_dir, invert_y)
    ax.set_aspect("equal", adjustable="datalim")
    if invert_y and not ax.yaxis_inverted():
        ax.invert_yaxis()
    ax.set_xlabel("x [L]")
    ax.set_ylabel("y [L]")
    ax.grid(True, lw=0.4, alpha=0.5)
    if title:
        ax.set_title(title, fontsize=10)
    if legend:
        ax.legend(fontsize=7, loc="best", framealpha=0.8)


def save_track_plot(file, waypoints, position, psi=None, *, d_rmse: float | None = None, wind_speed: float = 0.0,
                    wind_dir: float = 0.0, title: str | None = None, label: str = "track",
                    beam: float | None = None, figsize=(6.0, 5.5), dpi: int = 120, invert_y: bool = True) -> str:
    """One case as a PNG: desired path, waypoints, the track with hull outlines (of ``beam`` = B/L),
    wind arrow, d_RMSE in the title. Returns the file name."""
    fig = _new_figure(figsize)
    ax = fig.add_subplot()
    full_title = title or "track"
    if d_rmse is not None:
        full_title += f"\n$d_{{RMSE}}$ = {d_rmse:.4f} L"
    if wind_speed > 0:
        full_title += f", $V_w$ = {wind_speed:g}, $\\beta_w$ = {wind_dir:.3f} rad"
    draw_tracks(ax, waypoints, [TrackLine(position, psi, label=label, beam=beam)], wind_speed=wind_speed,
                wind_dir=wind_dir, title=full_title, invert_y=invert_y)
    return _save(fig, file, dpi)


class Panel:
    """One panel of :func:`save_track_panels`: a path's waypoints, its tracks, wind and a title."""

    def __init__(self, waypoints, tracks: Sequence[TrackLine], title: str | None = None,
                 wind_speed: float = 0.0, wind_dir: float = 0.0):
        self.waypoints = waypoints
        self.tracks = list(tracks)
        self.title = title
        self.wind_speed = wind_speed
        self.wind_dir = wind_dir


def save_track_panels(file, panels: Sequence[Panel], *, ncols: int = 3, panel_size=(4.6, 4.2),
                      dpi: int = 120, suptitle: str | None = None, invert_y: bool = True) -> str:
    """Paper-style multi-panel figure (e.g. RL vs PD tracks per path, each with labels) as a PNG."""
    if not panels:
        raise ValueError("save_track_panels needs at least one panel")
    ncols = max(1, min(ncols, len(panels)))
    nrows = math.ceil(len(panels) / ncols)
    fig = _new_figure((panel_size[0] * ncols, panel_size[1] * nrows))
    axes = fig.subplots(nrows, ncols, squeeze=False)
    for ax, p in zip(axes.flat, panels):
        draw_tracks(ax, p.waypoints, p.tracks, wind_speed=p.wind_speed, wind_dir=p.wind_dir, title=p.title,
                    invert_y=invert_y)
    for ax in list(axes.flat)[len(panels):]:
        ax.set_axis_off()
    if suptitle:
        fig.suptitle(suptitle)
    return _save(fig, file, dpi)


# ============================================================================= training curves
# (training-curve plots go here)
