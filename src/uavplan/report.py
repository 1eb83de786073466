"""The self-contained HTML report of a result or a mission.

One HTML file with everything embedded: figures and the animation as base64 data URIs,
inline CSS, no scripts, and a Content-Security-Policy that forbids loading anything from
elsewhere. The file it reads has been checked by :func:`uavplan.outputs.load_output`.
"""

from __future__ import annotations

import base64
import html
import math
from collections.abc import Callable
from pathlib import Path

from . import plotting
from .outputs import is_mission, mission_warnings, plan_warnings, plans_of, scenario_of, uav_rows
from .results import write_atomic
from .scenario import Scenario

__all__ = ["report_html", "write_report"]


_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0;color:#1c2430;
background:#f4f6f8;line-height:1.45}
header{background:#1f3b57;color:#fff;padding:1.2rem 2rem}
header h1{margin:0;font-size:1.6rem}header p{margin:.3rem 0 0;opacity:.85}
main{max-width:1200px;margin:0 auto;padding:1rem 2rem 3rem}
section{background:#fff;border-radius:8px;box-shadow:0 1px 3px rgba(0,0,0,.08);
padding:1rem 1.4rem;margin:1.2rem 0}
h2{font-size:1.2rem;margin:.2rem 0 .8rem;color:#1f3b57}
table{border-collapse:collapse;font-size:.92rem;width:100%}
th,td{padding:.35rem .6rem;border-bottom:1px solid #e3e7ec;text-align:left}
td.n,th.n{text-align:right;font-variant-numeric:tabular-nums}
th{background:#eef2f6;vertical-align:bottom}td:first-child,th:first-child{white-space:nowrap}
dl{display:grid;grid-template-columns:max-content 1fr;gap:.25rem 1.2rem;margin:0}
dt{font-weight:600}dd{margin:0}
.figs{display:grid;grid-template-columns:repeat(auto-fill,minmax(460px,1fr));gap:1rem}
figure{margin:0}figure img{width:100%;height:auto;border:1px solid #e3e7ec;border-radius:4px}
figure.wide{grid-column:1/-1;text-align:center}figure.wide img{width:auto;max-width:100%}
figcaption{font-size:.88rem;color:#4a5868;margin-top:.3rem}
.anim{text-align:center}.anim img{max-width:100%;height:auto}
.muted{color:#6b7785}
section.warnings{background:#fff4e0;border-left:6px solid #d98b00}
section.warnings h2{color:#8a5300}section.warnings ul{margin:0;padding-left:1.2rem}
tr.warning td{background:#fff4e0;color:#8a5300}
"""

_CAPTIONS = {
    "battlefield": "The battlefield: mesh extent, threats shaded by grade, starts, targets "
                   "and the pre-planned trajectories (paper Figs. 13, 16, 21).",
    "convergence": "Best cost of each colony per iteration (paper Figs. 14, 17).",
    "eta": "Arrival-time decision: each candidate's arrival interval, the common window S "
           "and the chosen ETA T_a (paper Fig. 15).",
    "popups": "Threats detected in flight, with the UAVs' positions at detection "
              "(paper Fig. 18).",
    "replanned": "Original (dashed) and replanned (solid) trajectories "
                 "(paper Figs. 19, 22).",
    "flown": "Tracks actually flown, with the replanning points marked "
             "(paper Figs. 20, 23).",
    "speed": "Speed of each UAV against mission time.",
}


_WIDE_PX = 900  # figures wider than this get a whole row


def _wide(png: bytes) -> bool:
    return png[:8] == b"\x89PNG\r\n\x1a\n" and int.from_bytes(png[16:20], "big") > _WIDE_PX


def _f(x, spec: str = ".1f") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return format(x, spec) if isinstance(x, int | float) else html.escape(str(x))


def _uri(mime: str, content: bytes) -> str:
    return f"data:{mime};base64,{base64.b64encode(content).decode('ascii')}"


def _table(head: list[str], rows: list, numeric: set[int]) -> str:
    """An HTML table; a row is a list of cells (HTML), or ``(css class, cells)``."""
    def cell(tag: str, k: int, v: str) -> str:
        cls = ' class="n"' if k in numeric else ""
        return f"<{tag}{cls}>{v}</{tag}>"

    def row(r) -> str:
        cls, cells = r if isinstance(r, tuple) else ("", r)
        tr = f'<tr class="{cls}">' if cls else "<tr>"
        return tr + "".join(cell("td", k, v) for k, v in enumerate(cells)) + "</tr>"

    th = "".join(cell("th", k, html.escape(h)) for k, h in enumerate(head))
    body = "".join(row(r) for r in rows)
    return f"<table><thead><tr>{th}</tr></thead><tbody>{body}</tbody></table>"


def _summary(data: dict, sc: Scenario) -> str:
    r = sc.region
    p = sc.planner
    plans = plans_of(data)
    items = [
        ("Scenario", html.escape(sc.name)),
        ("Kind", "mission (simulated flight)" if is_mission(data) else "plan (result)"),
        ("Status", html.escape(str(data.get("status", "")))),
        ("Region", f"{r.width_km:g} × {r.height_km:g} km, mesh spacing {r.spacing_km:g} km"),
        ("Threats", f"{len(sc.threats)} known, {len(sc.popup_threats)} pop-up, "
                    f"{len(sc.threat_updates)} update(s)"),
        ("UAVs", str(len(sc.uavs))),
        ("Planner", f"{html.escape(str(plans[0].get('planner', p.algorithm)))}: {p.ants} ants, "
                    f"{p.iterations} iterations, α={p.alpha:g}, β={p.beta:g}, ρ={p.rho:g}, "
                    f"seed {data.get('seed', p.seed)}"),
        ("Pre-planned ETA", f"{_f(plans[0]['eta_s'])} s"),
    ]
    if is_mission(data):
        items += [
            ("Replannings", str(len(plans) - 1)),
            ("Final ETA", f"{_f(plans[-1]['eta_s'])} s"),
            ("Arrival spread", f"{_f(data.get('arrival_spread_s'), '.2f')} s"),
            ("Min separation", f"{_f(data.get('min_separation_km'), '.2f')} km"),
        ]
    else:
        sep = (data.get("conflicts") or {}).get("min_separation_km")
        items.append(("Min separation", f"{_f(sep, '.2f')} km"))
    origin = sc.origin
    items.append(("Origin (0, 0)", f"{origin.lat_deg:.5f}°, {origin.lon_deg:.5f}°, "
                                   f"{origin.alt_m:g} m"))
    dl = "".join(f"<dt>{k}</dt><dd>{v}</dd>" for k, v in items)
    desc = f"<p>{html.escape(sc.description)}</p>" if sc.description else ""
    return f"<section><h2>Scenario</h2>{desc}<dl>{dl}</dl></section>"


def _uav_table(data: dict, sc: Scenario) -> str:
    by_id = {u.id: u for u in sc.uavs}
    mission = is_mission(data)
    head = ["UAV", "status", "start km", "target km", "speed range m/s",
            "flown length km" if mission else "length km", "speed m/s", "ETA s",
            "arrival s", "threat flown" if mission else "threat cost", "min turn radius km",
            "max bank deg", "holding loops", "inside threats km"]
    rows = []
    for row in uav_rows(data):
        u = by_id.get(row["id"])
        rows.append([
            html.escape(row["id"]), html.escape(str(row["status"])),
            f"({u.start_km[0]:g},&nbsp;{u.start_km[1]:g})" if u else "–",
            f"({u.target_km[0]:g},&nbsp;{u.target_km[1]:g})" if u else "–",
            f"{u.speed_mps[0]:g}–{u.speed_mps[1]:g}" if u else "–",
            _f(row["length_km"], ".2f"), _f(row["speed_mps"]), _f(row["eta_s"]),
            _f(row["arrival_s"]), _f(row["threat"], ".3f"),
            _f(row["min_turn_radius_km"], ".2f"), _bank(row),
            _f(row["hold_loops"], "d"),
            _f(row["inside_threat_km"], ".2f"),
        ])
    note = ("<p class=muted>Speed: the one assigned by the UAV's last plan. Holding loops "
            "and km inside threats: as planned, added up over the UAV's plans.</p>"
            if mission else "")
    return (f"<section><h2>Per-UAV numbers</h2>"
            f"{_table(head, rows, set(range(5, 14)))}{note}</section>")


def _bank(row: dict) -> str:
    """The largest bank a UAV's turns need, marked when it cannot fly them."""
    text = _f(row.get("max_bank_deg_flown"), ".1f")
    return f"{text} (unflyable)" if row.get("flyable") is False else text


def _warnings(data: dict) -> str:
    """The panel of every plan's warnings, shown first; empty when there are none."""
    texts = ([t for _, t in mission_warnings(data)] if is_mission(data)
             else plan_warnings(data))
    if not texts:
        return ""
    items = "".join(f"<li>{html.escape(t)}</li>" for t in texts)
    return (f'<section class="warnings"><h2>Warnings ({len(texts)})</h2>'
            f"<ul>{items}</ul></section>")


def _timeline(data: dict) -> str:
    """The events in time order, each plan's warnings in a row after the replan that made
    it (the pre-plan's first)."""
    head = ["t s", "event", "UAV", "threat", "ETA s", "compute s", "detail"]
    warnings = mission_warnings(data)
    events = data["events"]

    def warning_rows(index: int | None, t_s: float) -> list[tuple[str, list[str]]]:
        return [("warning", [_f(t_s), "warning", "–", "–", "–", "–", html.escape(text)])
                for k, text in warnings if k == index]

    rows = warning_rows(None, 0.0)
    for k in sorted(range(len(events)), key=lambda k: events[k]["t_s"]):
        e = events[k]
        rows.append(("", [_f(e["t_s"]), html.escape(str(e["kind"])), _f(e.get("uav")),
                          _f(e.get("threat"), "d"), _f(e.get("eta_s")),
                          _f(e.get("compute_s"), ".3f"), html.escape(str(e.get("detail", "")))]))
        rows += warning_rows(k, e["t_s"])
    if not rows:
        return "<section><h2>Event timeline</h2><p class=muted>No events.</p></section>"
    return f"<section><h2>Event timeline</h2>{_table(head, rows, {0, 3, 4, 5})}</section>"


def report_html(
    data: dict, figures: dict[str, bytes], animation: bytes | None = None
) -> str:
    """The report page: ``figures`` maps figure names to PNG bytes; ``animation`` is a GIF."""
    sc = scenario_of(data)
    figs = "".join(
        f'<figure{" class=wide" if _wide(png) else ""}><img alt="{html.escape(name)}" '
        f'src="{_uri("image/png", png)}">'
        f"<figcaption>{html.escape(_CAPTIONS.get(name, name))}</figcaption></figure>"
        for name, png in sorted(figures.items(), key=lambda kv: _wide(kv[1]))
    )
    parts = [_warnings(data), _summary(data, sc), _uav_table(data, sc)]
    if figs:
        parts.append(f'<section><h2>Figures</h2><div class="figs">{figs}</div></section>')
    if animation is not None:
        parts.append(
            '<section class="anim"><h2>Mission replay</h2>'
            f'<img alt="mission animation" src="{_uri("image/gif", animation)}">'
            "<p class=muted>UAVs fly their tracks; pop-ups appear when detected; new paths "
            "are drawn at each replanning.</p></section>"
        )
    if is_mission(data):
        parts.append(_timeline(data))
    kind = "mission" if is_mission(data) else "plan"
    csp = "default-src 'none'; img-src data:; style-src 'unsafe-inline'"
    return (
        "<!DOCTYPE html>\n<html lang=en><head><meta charset=utf-8>"
        f'<meta http-equiv="Content-Security-Policy" content="{csp}">'
        '<meta name=viewport content="width=device-width,initial-scale=1">'
        f"<title>uavplan {kind} report: {html.escape(sc.name)}</title>"
        f"<style>{_CSS}</style></head><body>"
        f"<header><h1>uavplan {kind} report: {html.escape(sc.name)}</h1>"
        f"<p>Max-Min adaptive ACO, Duan et al. (2009)</p></header>"
        f"<main>{''.join(parts)}</main></body></html>\n"
    )


def write_report(
    data: dict,
    path: str | Path,
    *,
    animation: bool = True,
    frames: int | None = None,
    fps: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> None:
    """Write the self-contained HTML report of a result or mission to ``path``.

    Parameters
    ----------
    data
        A checked result or mission (see :func:`uavplan.outputs.check_output`).
    animation
        Embed the mission replay (missions only).
    frames, fps
        Animation length and speed (the defaults of :func:`uavplan.plotting.animate`).
    progress
        Called as ``progress(done, total)`` while figures and frames are drawn.
    """
    figs = plotting.figures(data)
    n_frames = plotting.frame_count(data, frames) if animation and is_mission(data) else 0
    total = len(figs) + n_frames
    pngs = {}
    for k, (name, fig) in enumerate(figs.items()):
        pngs[name] = plotting.render(fig, "png")
        if progress is not None:
            progress(k + 1, total)
    gif = None
    if n_frames:
        def step(done: int, _n: int) -> None:
            if progress is not None:
                progress(len(figs) + done, total)

        gif = plotting.animation_bytes(data, frames=frames, fps=fps, progress=step)
    write_atomic(path, report_html(data, pngs, gif))
