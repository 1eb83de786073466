"""Figures of results and missions (the paper's Figs. 13-23) and the mission animation.

The only module that imports matplotlib. Figures are drawn with the object-oriented API
on Agg canvases: no pyplot, so importing this module changes no global backend state.
Every figure reads a checked result or mission dict (:mod:`uavplan.report`); a UAV keeps
its colour in all of them.
"""

from __future__ import annotations

import io
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Rectangle
from matplotlib.ticker import MaxNLocator

from .outputs import flown_km, is_mission, plans_of, scenario_of, threats_at
from .results import create_beside

__all__ = [
    "FIGURES",
    "MISSION_FIGURES",
    "figures",
    "render",
    "uav_colors",
    "frame_count",
    "animate",
    "animation_bytes",
    "can_write_mp4",
    "DEFAULT_FRAMES",
    "DEFAULT_FPS",
    "SWEEP_LABELS",
    "marginal_png",
]

#: Figure names, in the order the report shows them.
FIGURES = ("battlefield", "convergence", "eta", "popups", "replanned", "flown", "speed")
#: Figures drawn for missions only.
MISSION_FIGURES = ("popups", "replanned", "flown")
DEFAULT_FRAMES = 120
DEFAULT_FPS = 12

# no reds or oranges: those are the threats' colours
_PALETTE = ("#1f77b4", "#2ca02c", "#9467bd", "#17becf", "#8c564b", "#e377c2", "#000080",
            "#bcbd22", "#7f7f7f", "#006d5b")
_THREAT_CMAP = colormaps["OrRd"]
_DPI = 110


def uav_colors(data: dict) -> dict[str, str]:
    """One colour per UAV, by its place in the scenario."""
    ids = [u.id for u in scenario_of(data).uavs]
    for plan in plans_of(data):
        ids += [u["id"] for u in plan["uavs"] if u["id"] not in ids]
    return {uid: _PALETTE[k % len(_PALETTE)] for k, uid in enumerate(ids)}


def render(fig: Figure, fmt: str = "png") -> bytes:
    """The figure as PNG or SVG bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=_DPI, bbox_inches="tight", pad_inches=0.1)
    return buf.getvalue()


def _figure(width_in: float, height_in: float) -> Figure:
    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


class _Map:
    """What every map figure shares: the scenario, colours and the threat colour scale."""

    def __init__(self, data: dict):
        self.data = data
        self.scenario = scenario_of(data)
        self.colors = uav_colors(data)
        grades = [t["grade"] for t in threats_at(data, 0.0)] + [
            h["grade"] for t in (data["threats"] if is_mission(data) else [])
            for h in t.get("history") or [] if "grade" in h
        ]
        self.norm = Normalize(0.0, max(grades, default=1.0))

    def figure(self) -> Figure:
        """A figure shaped for the region, with room for the legend at the right."""
        r = self.scenario.region
        return _figure(2.8 + 5.6 * min(max(r.width_km / r.height_km, 0.5), 2.0), 7.6)

    def axes(self, fig: Figure, title: str):
        ax = fig.add_subplot()
        r = self.scenario.region
        h = r.spacing_km
        nx, ny = round(r.width_km / h) + 1, round(r.height_km / h) + 1
        if nx * ny <= 20_000:
            gx, gy = np.meshgrid(np.arange(nx) * h, np.arange(ny) * h)
            ax.plot(gx.ravel(), gy.ravel(), ",", color="#c8ced6", zorder=0)
        ax.add_patch(Rectangle((0, 0), (nx - 1) * h, (ny - 1) * h, fill=False, lw=1.0,
                               ec="#555", zorder=1))
        pad = 0.03 * max(r.width_km, r.height_km)
        ax.set_xlim(-pad, r.width_km + pad)
        ax.set_ylim(-pad, r.height_km + pad)
        ax.set_aspect("equal")
        ax.set_xlabel("x (east) [km]")
        ax.set_ylabel("y (north) [km]")
        ax.set_title(title)
        return ax

    def threat(self, ax, t: dict, *, label: bool = True, alpha: float = 0.45,
               ls: str = "-"):
        color = _THREAT_CMAP(self.norm(t["grade"]))
        patch = Circle(t["center_km"], t["radius_km"], fc=color, alpha=alpha,
                       ec="#7a1c00", lw=1.0, ls=ls, hatch="//" if t["popup"] else None,
                       zorder=2)
        ax.add_patch(patch)
        text = None
        if label:
            text = ax.text(*t["center_km"], f"#{t['index']}", ha="center", va="center",
                           fontsize=8, color="#5a1500", zorder=3)
        return patch, text

    def threats(self, ax, t_s: float | None, *, popups: str = "detected"):
        """Known threats at ``t_s``; pop-ups: ``none``, ``detected`` (by ``t_s``) or ``all``."""
        for t in threats_at(self.data, t_s):
            if t["popup"]:
                seen = t["detected_s"] is not None and (t_s is None or t["detected_s"] <= t_s)
                if popups == "none" or (popups == "detected" and not seen):
                    continue
            self.threat(ax, t)

    def ends(self, ax):
        for u in self.scenario.uavs:
            c = self.colors[u.id]
            ax.plot(*u.start_km, "o", ms=7, mfc=c, mec="k", mew=0.8, zorder=6)
            ax.plot(*u.target_km, "*", ms=13, mfc=c, mec="k", mew=0.8, zorder=6)

    def legend(self, ax, fig, extra=(), popups: bool = False, labels: dict | None = None):
        labels = labels or {}
        handles = [Line2D([], [], color=c, lw=2.2, label=labels.get(uid, uid))
                   for uid, c in self.colors.items()]
        handles += [
            Line2D([], [], ls="", marker="o", mfc="#ddd", mec="k", label="start"),
            Line2D([], [], ls="", marker="*", ms=11, mfc="#ddd", mec="k", label="target"),
            Patch(fc=_THREAT_CMAP(0.6), ec="#7a1c00", alpha=0.6, label="known threat"),
        ]
        if popups:
            handles.append(Patch(fc=_THREAT_CMAP(0.6), ec="#7a1c00", alpha=0.6, hatch="//",
                                 label="pop-up threat"))
        handles += list(extra)
        fig.legend(handles=handles, loc="outside right upper", fontsize=8, frameon=False)
        sm = _scalar_mappable(self.norm)
        fig.colorbar(sm, ax=ax, location="bottom", shrink=0.6, aspect=30, pad=0.01,
                     label="threat grade $w_k$")


def _scalar_mappable(norm):
    from matplotlib.cm import ScalarMappable

    return ScalarMappable(norm=norm, cmap=_THREAT_CMAP)


def _xy(points) -> np.ndarray:
    return np.asarray(points, dtype=float).reshape(-1, 2)


def _track(u: dict) -> np.ndarray:
    return np.asarray(u["track"], dtype=float).reshape(-1, 4)


def _position(track: np.ndarray, t_s: float) -> np.ndarray:
    return np.array([np.interp(t_s, track[:, 0], track[:, 1]),
                     np.interp(t_s, track[:, 0], track[:, 2])])


def _replans(data: dict) -> list[dict]:
    return plans_of(data)[1:]


# -- the figures -----------------------------------------------------------------------


def _battlefield(m: _Map) -> Figure:
    plan = plans_of(m.data)[0]
    eta = plan["eta_s"]
    fig = m.figure()
    title = "Pre-planned trajectories" + (f" (ETA {eta:.1f} s)" if eta is not None else
                                          " (no simultaneous arrival)")
    ax = m.axes(fig, title)
    m.threats(ax, 0.0, popups="none")
    labels = {}
    for u in plan["uavs"]:
        xy = _xy(u["smoothed_km"] or u["waypoints_km"])
        if not len(xy):
            continue
        c = m.colors[u["id"]]
        ax.plot(*_xy(u["waypoints_km"]).T, ".", ms=2.5, color=c, alpha=0.6, zorder=4)
        ax.plot(*xy.T, color=c, lw=2.0, zorder=5)
        length = flown_km(u)
        speed = f", {u['speed_mps']:.0f} m/s" if u["speed_mps"] else ""
        labels[u["id"]] = f"{u['id']}: {length:.1f} km{speed}"
    m.ends(ax)
    extra = [Line2D([], [], ls="", marker=".", color="#666", label="mesh nodes of the path")]
    m.legend(ax, fig, extra=extra, labels=labels)
    return fig


def _grid(n: int) -> tuple[int, int]:
    cols = min(n, 3)
    return (n + cols - 1) // cols, cols


def _plan_title(plan: dict, k: int) -> str:
    if k == 0:
        return "pre-plan"
    return f"replan {k} at t = {plan.get('t_s', 0.0):.1f} s ({plan.get('cause', '')})"


def _convergence(m: _Map) -> Figure:
    plans = plans_of(m.data)
    rows, cols = _grid(len(plans))
    fig = _figure(4.6 * cols, 3.6 * rows)
    axs = np.atleast_1d(fig.subplots(rows, cols, squeeze=False).ravel())
    for k, (ax, plan) in enumerate(zip(axs, plans, strict=False)):
        for uid, costs in (plan.get("convergence") or {}).items():
            y = [c for c in costs if c is not None]
            if y:
                ax.plot(np.arange(1, len(y) + 1), y, marker="o", ms=3,
                        color=m.colors.get(uid, "k"), label=uid)
        ax.set_title(_plan_title(plan, k), fontsize=10)
        ax.set_xlabel("iteration")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_ylabel("best path cost $J$ (Eq. 3) [km]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    for ax in axs[len(plans):]:
        ax.set_visible(False)
    fig.suptitle("Cost evolution of each colony")
    return fig


def _eta(m: _Map) -> Figure:
    plans = plans_of(m.data)
    n_rows = [sum(max(len(u.get("candidates") or []), 1) for u in p["uavs"]) for p in plans]
    fig = _figure(10.5, sum(0.9 + 0.28 * n for n in n_rows) + 0.4)
    axs = fig.subplots(len(plans), 1, squeeze=False, height_ratios=n_rows)[:, 0]
    for k, (ax, plan) in enumerate(zip(axs, plans, strict=True)):
        y = 0.0
        ticks, labels = [], []
        for u in plan["uavs"]:
            c = m.colors.get(u["id"], "k")
            cands = u.get("candidates") or []
            y0 = y
            for cand in cands:
                lo, hi = cand.get("window_s") or (None, None)
                if lo is None:
                    continue
                chosen = cand.get("chosen", False)
                ax.barh(y, hi - lo, left=lo, height=0.7, color=c, alpha=0.95 if chosen else 0.35,
                        ec="k" if chosen else "none", lw=1.0)
                length = flown_km(cand)
                note = ""
                if chosen:
                    hold = u.get("hold")
                    note = (f" (flown, {hold['loops']} holding loop(s) first)" if hold
                            else " (flown)")
                ax.text(hi, y, f" {length:.1f} km{note}", va="center", fontsize=7)
                y += 1
            if not cands:
                y += 1
            ticks.append((y0 + y - 1) / 2)
            labels.append(u["id"])
            y += 0.6
        for lo, hi in plan.get("common_windows_s") or []:
            ax.axvspan(lo, hi, color="#888", alpha=0.18, label="S (all UAVs can arrive)")
        if plan["eta_s"] is not None:
            ax.axvline(plan["eta_s"], color="#c00000", ls="--", lw=1.5,
                       label=f"$T_a$ = {plan['eta_s']:.1f} s")
        ax.set_yticks(ticks, labels)
        ax.invert_yaxis()
        ax.set_xlabel("arrival time (mission clock) [s]")
        ax.set_title(_plan_title(plan, k) + ": candidate arrival intervals (Eq. 4)",
                     fontsize=10)
        ax.grid(axis="x", alpha=0.3)
        handles, names = ax.get_legend_handles_labels()
        uniq = dict(zip(names, handles, strict=True))
        if uniq:
            ax.legend(uniq.values(), uniq.keys(), fontsize=8, loc="upper left",
                      bbox_to_anchor=(1.01, 1.0), frameon=False)
        ends = [w for u in plan["uavs"] for c in u.get("candidates") or []
                for w in c.get("window_s") or [] if w is not None]
        if ends:
            span = max(max(ends) - min(ends), 1.0)
            ax.set_xlim(min(ends) - 0.02 * span, max(ends) + 0.2 * span)
    fig.suptitle("ETA decision: bars are candidate arrival intervals; the outlined one is "
                 "flown")
    return fig


def _detections(data: dict) -> list[dict]:
    return [e for e in data["events"] if e["kind"] in ("detect", "update")]


def _popups(m: _Map) -> Figure:
    data = m.data
    fig = m.figure()
    ax = m.axes(fig, "Threats detected in flight")
    m.threats(ax, 0.0, popups="none")
    pre = plans_of(data)[0]
    for u in pre["uavs"]:
        ax.plot(*_xy(u["smoothed_km"]).T, "--", color=m.colors[u["id"]], lw=1.3, zorder=4)
    tracks = {u["id"]: _track(u) for u in data["uavs"]}
    events = _detections(data)
    t_last = max(e["t_s"] for e in events)
    for uid, tr in tracks.items():
        part = tr[tr[:, 0] <= t_last]
        ax.plot(*np.vstack([part[:, 1:3], _position(tr, t_last)]).T, color=m.colors[uid],
                lw=2.2, zorder=5)
    final = {t["index"]: t for t in threats_at(data)}
    for e in events:
        t = final.get(e.get("threat"))
        if t is None:
            continue
        now = threats_at(data, e["t_s"])[t["index"]]
        m.threat(ax, now, alpha=0.6, ls="--" if e["kind"] == "update" else "-")
        what = "pop-up" if e["kind"] == "detect" else "update of"
        cx, cy = now["center_km"]
        ax.text(cx, cy + now["radius_km"] + 0.4, f"{what} #{t['index']} at {e['t_s']:.1f} s",
                ha="center", va="bottom", fontsize=7.5, color="#5a1500", zorder=7,
                bbox={"fc": "white", "ec": "none", "alpha": 0.7, "pad": 1.0})
        for uid, tr in tracks.items():
            ax.plot(*_position(tr, e["t_s"]), "X", ms=8, mfc=m.colors[uid], mec="k", zorder=7)
    m.ends(ax)
    extra = [
        Line2D([], [], ls="--", color="#444", label="pre-planned"),
        Line2D([], [], color="#444", lw=2.2, label="flown until the last detection"),
        Line2D([], [], ls="", marker="X", mfc="#ddd", mec="k", ms=8, label="UAVs at detection"),
    ]
    m.legend(ax, fig, extra=extra, popups=True)
    return fig


def _replanned(m: _Map) -> Figure:
    data = m.data
    fig = m.figure()
    ax = m.axes(fig, "Original and replanned trajectories")
    m.threats(ax, None, popups="detected")
    plans = plans_of(data)
    for u in plans[0]["uavs"]:
        ax.plot(*_xy(u["smoothed_km"]).T, "--", color=m.colors[u["id"]], lw=1.3, zorder=4)
    last = {u["id"]: k for k, p in enumerate(plans) for u in p["uavs"]}
    for k, plan in enumerate(plans[1:], start=1):
        for u in plan["uavs"]:
            xy = _xy(u["smoothed_km"])
            if not len(xy):
                continue
            final = last[u["id"]] == k
            ax.plot(*xy.T, color=m.colors[u["id"]], lw=2.2 if final else 1.4,
                    alpha=1.0 if final else 0.55, ls="-" if final else "-.", zorder=5)
            ax.plot(*xy[0], "D", ms=6, mfc=m.colors[u["id"]], mec="k", zorder=6)
            ax.annotate(f"R{k}", xy[0], xytext=(4, 4), textcoords="offset points",
                        fontsize=7.5, zorder=7)
    m.ends(ax)
    extra = [
        Line2D([], [], ls="--", color="#444", label="original (pre-plan)"),
        Line2D([], [], color="#444", lw=2.2, label="last replan"),
        Line2D([], [], ls="-.", color="#444", alpha=0.55, label="earlier replan"),
        Line2D([], [], ls="", marker="D", mfc="#ddd", mec="k", label="new start (Rk: replan k)"),
    ]
    m.legend(ax, fig, extra=extra, popups=True)
    return fig


def _flown(m: _Map) -> Figure:
    data = m.data
    fig = m.figure()
    ax = m.axes(fig, "Tracks flown")
    m.threats(ax, None, popups="detected")
    tracks = {u["id"]: _track(u) for u in data["uavs"]}
    for uid, tr in tracks.items():
        ax.plot(tr[:, 1], tr[:, 2], color=m.colors.get(uid, "k"), lw=2.2, zorder=5)
    for k, plan in enumerate(_replans(data), start=1):
        for u in plan["uavs"]:
            tr = tracks.get(u["id"])
            if tr is None:
                continue
            p = _position(tr, plan.get("t_s", 0.0))
            ax.plot(*p, "X", ms=9, mfc=m.colors[u["id"]], mec="k", zorder=7)
            ax.annotate(f"R{k}", p, xytext=(5, -9), textcoords="offset points", fontsize=7.5,
                        zorder=7)
    m.ends(ax)
    extra = [Line2D([], [], ls="", marker="X", ms=9, mfc="#ddd", mec="k",
                    label="position at replan k (Rk)")]
    m.legend(ax, fig, extra=extra, popups=True)
    return fig


def _speed(m: _Map) -> Figure:
    data = m.data
    fig = _figure(8.6, 4.2)
    ax = fig.add_subplot()
    if is_mission(data):
        for u in data["uavs"]:
            tr = _track(u)
            ax.plot(tr[:, 0], tr[:, 3], drawstyle="steps-post", lw=1.8,
                    color=m.colors.get(u["id"], "k"), label=u["id"])
        for k, plan in enumerate(_replans(data), start=1):
            ax.axvline(plan.get("t_s", 0.0), color="#666", ls=":", lw=1.2,
                       label="replanning" if k == 1 else None)
    else:
        for u in data["uavs"]:
            if u["speed_mps"] and u.get("arrival_s") is not None:
                t0 = u.get("departure_s", 0.0)
                ax.plot([t0, u["arrival_s"]], [u["speed_mps"]] * 2, lw=1.8,
                        color=m.colors[u["id"]], label=u["id"])
    lo = min(u.speed_mps[0] for u in m.scenario.uavs)
    hi = max(u.speed_mps[1] for u in m.scenario.uavs)
    ax.axhspan(lo, hi, color="#888", alpha=0.1, label="speed range")
    ax.set_ylim(lo - 0.1 * (hi - lo + 1), hi + 0.1 * (hi - lo + 1))
    ax.set_xlabel("mission time [s]")
    ax.set_ylabel("speed [m/s]")
    ax.set_title("Speed of each UAV")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    return fig


_DRAW = {
    "battlefield": _battlefield,
    "convergence": _convergence,
    "eta": _eta,
    "popups": _popups,
    "replanned": _replanned,
    "flown": _flown,
    "speed": _speed,
}


def _applies(name: str, data: dict) -> bool:
    if name in MISSION_FIGURES and not is_mission(data):
        return False
    if name == "popups":
        return bool(_detections(data))
    if name == "replanned":
        return len(plans_of(data)) > 1
    if name == "convergence":
        return any(p.get("convergence") for p in plans_of(data))
    return True


def figures(data: dict) -> dict[str, Figure]:
    """The figures that apply to ``data`` (mission-only ones are skipped for a result)."""
    m = _Map(data)
    return {name: _DRAW[name](m) for name in FIGURES if _applies(name, data)}


# -- the animation ---------------------------------------------------------------------


def can_write_mp4() -> bool:
    """Whether ffmpeg is there to write ``.mp4`` animations."""
    from matplotlib.animation import writers

    return writers.is_available("ffmpeg")


def frame_count(data: dict, frames: int | None = None) -> int:
    """How many frames :func:`animate` draws."""
    n = DEFAULT_FRAMES if frames is None else int(frames)
    return max(n, 2)


class _Replay:
    """The animation's artists, updated to a mission time by :meth:`show`."""

    def __init__(self, data: dict, dpi: int):
        self.m = m = _Map(data)
        r = m.scenario.region
        self.fig = _figure(1.2 + 5.2 * min(max(r.width_km / r.height_km, 0.5), 2.0), 6.0)
        self.fig.set_dpi(dpi)
        ax = self.ax = m.axes(self.fig, "")
        self.fig.suptitle(f"{m.scenario.name}: mission replay", fontsize=11)
        self.tracks = {u["id"]: _track(u) for u in data["uavs"]}
        self.threats = []
        for t in threats_at(data, 0.0):
            patch, text = m.threat(ax, t)
            self.threats.append((t, patch, text))
        self.paths = []  # (t_s, uav, line, is_last_plan_of_uav)
        plans = plans_of(data)
        for k, plan in enumerate(plans):
            for u in plan["uavs"]:
                xy = _xy(u["smoothed_km"])
                if len(xy):
                    (line,) = ax.plot(*xy.T, "--", lw=1.2, color=m.colors[u["id"]], zorder=4)
                    self.paths.append((plan.get("t_s", 0.0) if k else 0.0, u["id"], line))
        self.trails, self.marks = {}, {}
        for uid in self.tracks:
            c = m.colors.get(uid, "k")
            (self.trails[uid],) = ax.plot([], [], color=c, lw=2.2, zorder=5)
            (self.marks[uid],) = ax.plot([], [], "o", ms=8, mfc=c, mec="k", zorder=8)
        m.ends(ax)
        self.clock = ax.text(0.0, 1.015, "", transform=ax.transAxes, ha="left", va="bottom",
                             fontsize=10, family="monospace")
        self.news = ax.text(1.0, 1.015, "", transform=ax.transAxes, ha="right", va="bottom",
                            fontsize=8.5, color="#7a1c00")
        self.events = sorted((e for e in data["events"] if e["kind"] != "arrive"),
                             key=lambda e: e["t_s"])
        ax.legend(handles=[Line2D([], [], color=c, lw=2, label=uid)
                           for uid, c in m.colors.items()], loc="lower right", fontsize=8)
        self.end_s = max((float(tr[-1, 0]) for tr in self.tracks.values() if len(tr)),
                         default=1.0)
        self._background = None

    def blit(self) -> None:
        """Draw frames by blitting: the static figure is drawn once, and each frame only
        draws, over a copy of it, what moves or changes (and what lies above that)."""
        ax = self.ax
        moving = [a for t0, patch, text in self.threats for a in (patch, text) if a is not None]
        moving += [line for _, _, line in self.paths]
        moving += [*self.trails.values(), *self.marks.values(), self.clock, self.news]
        top = min(a.get_zorder() for a in moving)
        above = [a for a in [*ax.lines, *ax.texts, *ax.patches]
                 if a.get_zorder() > top and a not in moving]
        if ax.get_legend() is not None:
            above.append(ax.get_legend())
        self._blitted = sorted(moving + above, key=lambda a: a.get_zorder())
        for a in self._blitted:
            a.set_animated(True)

    def rgb(self) -> np.ndarray:
        """The current frame's pixels."""
        canvas = self.fig.canvas
        if getattr(self, "_blitted", None) is None:
            canvas.draw()
        else:
            if self._background is None:
                canvas.draw()
                self._background = canvas.copy_from_bbox(self.fig.bbox)
            canvas.restore_region(self._background)
            for a in self._blitted:
                self.ax.draw_artist(a)
        return np.ascontiguousarray(np.asarray(canvas.buffer_rgba())[..., :3])

    def show(self, t: float) -> None:
        data = self.m.data
        now = threats_at(data, t)
        for t0, patch, text in self.threats:
            cur = now[t0["index"]]
            seen = not cur["popup"] or (cur["detected_s"] is not None and cur["detected_s"] <= t)
            patch.set_visible(seen)
            text.set_visible(seen)
            patch.set_radius(cur["radius_km"])
            patch.set_facecolor(_THREAT_CMAP(self.m.norm(cur["grade"])))
            patch.set_alpha(0.45)
        current: dict[str, Line2D] = {}
        for t0, uid, line in self.paths:
            line.set_visible(t0 <= t)
            if t0 <= t:
                line.set_alpha(0.25)
                line.set_linestyle(":")
                current[uid] = line
        for line in current.values():
            line.set_alpha(0.9)
            line.set_linestyle("--")
        for uid, tr in self.tracks.items():
            done = tr[tr[:, 0] <= t]
            p = _position(tr, t)
            self.trails[uid].set_data(*np.vstack([done[:, 1:3], p]).T)
            self.marks[uid].set_data([p[0]], [p[1]])
        past = [e for e in self.events if e["t_s"] <= t]
        news = ""
        if past:
            e = past[-1]
            k = e.get("threat")
            what = {"detect": f"pop-up #{k} detected", "update": f"threat #{k} changed",
                    "replan": f"team replanned (threat #{k})",
                    "abort": f"{e.get('uav')} aborted"}.get(e["kind"], e["kind"])
            news = f"{what} at {e['t_s']:.1f} s"
        self.clock.set_text(f"t = {t:6.1f} s")
        self.news.set_text(news)


class _GifSink:
    def __init__(self, replay: _Replay, fps: int):
        self.replay, self.fps, self.frames = replay, fps, []
        replay.blit()

    def add(self) -> None:
        from PIL import Image

        self.frames.append(Image.fromarray(self.replay.rgb()))

    def save(self, path: str) -> None:
        from PIL import Image

        # one palette for all frames keeps colours steady and lets unchanged areas compress
        first = self.frames[0].quantize(colors=128, method=Image.Quantize.MEDIANCUT)
        frames = [f.quantize(palette=first, dither=Image.Dither.NONE) for f in self.frames]
        frames[0].save(path, format="GIF", save_all=True, append_images=frames[1:],
                       duration=round(1000 / self.fps), loop=0, optimize=False)


class _Mp4Sink:
    def __init__(self, fig: Figure, fps: int, path: str, dpi: int):
        from matplotlib.animation import FFMpegWriter

        # yuv420p (what players expect) needs even frame sizes
        self.writer = FFMpegWriter(fps=fps, codec="libx264", extra_args=[
            "-pix_fmt", "yuv420p", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2"])
        self.writer.setup(fig, path, dpi=dpi)

    def add(self) -> None:
        self.writer.grab_frame()

    def save(self, _path: str) -> None:
        self.writer.finish()


def animate(
    data: dict,
    path: str | Path,
    *,
    frames: int | None = None,
    fps: int | None = None,
    dpi: int = 80,
    progress: Callable[[int, int], None] | None = None,
) -> None:
    """Write the mission replay to ``path`` (``.gif``, or ``.mp4`` where ffmpeg exists).

    UAVs move along their tracks, pop-ups appear when detected, each replan's paths are
    drawn when it is made (older ones fade), and a clock runs. The file is written to a
    temporary name in the same folder, then renamed.

    Parameters
    ----------
    data
        A checked mission.
    frames, fps
        Number of frames (default 120) and frames per second (default 12).
    progress
        Called as ``progress(done, total)`` after each frame.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"animation file must end in .gif or .mp4, got {path.name!r}")
    if suffix == ".mp4" and not can_write_mp4():
        raise RuntimeError("writing .mp4 needs ffmpeg, which is not installed")
    if not is_mission(data):
        raise ValueError("only a mission can be animated")
    n = frame_count(data, frames)
    fps = DEFAULT_FPS if fps is None else int(fps)
    replay = _Replay(data, dpi)
    fd, tmp = create_beside(path, suffix)
    os.close(fd)
    try:
        sink = (_GifSink(replay, fps) if suffix == ".gif"
                else _Mp4Sink(replay.fig, fps, tmp, dpi))
        for k, t in enumerate(np.linspace(0.0, replay.end_s, n)):
            replay.show(float(t))
            sink.add()
            if progress is not None:
                progress(k + 1, n)
        sink.save(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def animation_bytes(data: dict, **kwargs) -> bytes:
    """The GIF replay of a mission as bytes (options as :func:`animate`)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "mission.gif"
        animate(data, path, **kwargs)
        return path.read_bytes()


# -- sweep summaries -------------------------------------------------------------------

#: The summary columns that are plotted, with their axis titles.
SWEEP_LABELS = {
    "success_rate": "success rate",
    "eta_feasible_rate": "simultaneous arrival rate",
    "cost_ratio_mean": "cost / exact bound (mean)",
    "cost_ratio_max": "cost / exact bound (max)",
    "shared_nodes_mean": "shared nodes (mean)",
    "replans_mean": "replans (mean)",
    "arrival_spread_s_max": "arrival spread s (max)",
    "plan_s_median": "plan time s (median)",
}


def marginal_png(param: str, rows: list[dict], title: str = "") -> bytes:
    """A PNG with one panel per summary column against ``param``.

    ``rows`` has one row per value of ``param`` (:func:`uavplan.sweep.summarize` with
    ``by=[param]``: each value averaged over the other parameters and the seeds).
    """
    values = [r[param] for r in rows]
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
    if numeric:
        rows = sorted(rows, key=lambda r: r[param])
    metrics = [m for m in SWEEP_LABELS if m in rows[0]]
    ncols = min(len(metrics), 4)
    nrows = math.ceil(len(metrics) / ncols)
    fig = Figure(figsize=(3.2 * ncols, 2.6 * nrows), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    x = [r[param] for r in rows] if numeric else list(range(len(rows)))
    for ax, m in zip(axes, metrics, strict=False):
        y = [math.nan if r[m] is None else r[m] for r in rows]
        ax.plot(x, y, marker="o", color="tab:blue")
        ax.set_title(SWEEP_LABELS[m], fontsize=9)
        ax.set_xlabel(param, fontsize=8)
        ax.tick_params(labelsize=8)
        ax.grid(alpha=0.3)
        if not numeric:
            ax.set_xticks(x, [str(r[param]) for r in rows])
    for ax in axes[len(metrics):]:
        ax.set_visible(False)
    fig.suptitle(f"{title} against {param}".strip(), fontsize=10)
    return render(fig)
