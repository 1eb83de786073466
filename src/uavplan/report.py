"""Reading uavplan's output files (SPEC §9, §10) and the self-contained HTML report.

The first half checks a result or mission file once, at the boundary, and answers the
questions plots, exports and the report ask of it (the plan each UAV flies last, the
threats as the team knew them at a time, per-UAV numbers). The second half writes one HTML
file with everything embedded: figures and the animation as base64 data URIs, inline CSS,
no scripts, and a Content-Security-Policy that forbids loading anything from elsewhere.
"""

from __future__ import annotations

import base64
import html
import math
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    ValidationError,
    model_validator,
)

from .results import write_atomic
from .scenario import Scenario, ScenarioError, describe_error, parse_scenario, read_tree

__all__ = [
    "RESULT_FORMAT",
    "MISSION_FORMAT",
    "load_output",
    "check_output",
    "is_mission",
    "scenario_of",
    "plans_of",
    "final_plans",
    "threats_at",
    "uav_rows",
    "report_html",
    "write_report",
]

RESULT_FORMAT = "uavplan-result/1"
MISSION_FORMAT = "uavplan-mission/1"


# -- reading ---------------------------------------------------------------------------

Finite = Annotated[float, Field(allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
XY = tuple[Finite, Finite]
Window = tuple[Finite, Finite]


class _Read(BaseModel):
    """What the plots, exports and the report read; other keys are allowed and ignored."""

    model_config = ConfigDict(extra="ignore", allow_inf_nan=False)


class _Cost(_Read):
    total: Finite
    threat: NonNeg
    fuel: NonNeg


class _Candidate(_Read):
    waypoints_km: list[XY] = Field(min_length=1)
    length_km: NonNeg
    cost: Finite
    flown_length_km: NonNeg | None = None
    window_s: Window | None = None
    chosen: bool = False


class _Hold(_Read):
    loops: int = Field(ge=1, le=10_000)
    radius_km: Positive
    clockwise: StrictBool = False


class _PlanUav(_Read):
    id: str
    status: str = "ok"
    waypoints_km: list[XY]
    smoothed_km: list[XY]
    length_km: NonNeg = 0.0
    flown_length_km: NonNeg | None = None
    speed_mps: Positive | None
    departure_s: NonNeg = 0.0
    arrival_s: Finite | None = None
    cost: _Cost | None = None
    candidates: list[_Candidate] = []
    min_turn_radius_km: Positive | None = None
    hold: _Hold | None = None

    @model_validator(mode="after")
    def _flyable(self) -> _PlanUav:
        if self.speed_mps is not None and not (self.waypoints_km and self.smoothed_km):
            raise ValueError("a UAV with a speed needs waypoints_km and smoothed_km")
        return self


class _Conflicts(_Read):
    shared_nodes: int = Field(0, ge=0)
    crossings: int = Field(0, ge=0)
    min_separation_km: NonNeg | None = None


class _Plan(_Read):
    scenario: str
    eta_s: Finite | None
    uavs: list[_PlanUav] = Field(min_length=1)
    status: str = "ok"
    t_s: NonNeg = 0.0
    common_windows_s: list[Window] = []
    convergence: dict[str, list[Finite | None]] = {}
    conflicts: _Conflicts | None = None

    @model_validator(mode="after")
    def _distinct(self) -> _Plan:
        ids = [u.id for u in self.uavs]
        if len(set(ids)) != len(ids):
            raise ValueError(f"duplicate UAV ids in {ids}")
        return self


class _Result(_Plan):
    format: Literal["uavplan-result/1"]


class _MissionUav(_Read):
    id: str
    status: str = "arrived"
    track: list[tuple[NonNeg, Finite, Finite, NonNeg]] = Field(min_length=1)
    arrival_s: NonNeg | None = None
    threat_flown: NonNeg = 0.0
    min_turn_radius_km: Positive | None = None

    @model_validator(mode="after")
    def _in_time(self) -> _MissionUav:
        times = [p[0] for p in self.track]
        if any(b < a for a, b in zip(times[:-1], times[1:], strict=True)):
            raise ValueError("track times go backwards")
        return self


class _Event(_Read):
    t_s: NonNeg
    kind: Literal["detect", "update", "replan", "arrive", "abort"]
    uav: str | None = None
    threat: int | None = Field(None, ge=0)
    eta_s: Finite | None = None
    compute_s: NonNeg | None = None
    detail: str = ""


class _Change(_Read):
    t_s: NonNeg
    radius_km: Positive
    grade: Positive


class _ThreatState(_Read):
    index: int = Field(ge=0)
    center_km: XY
    radius_km: Positive
    grade: Positive = 1.0
    popup: bool
    appears_at_s: NonNeg | None = None
    detected_s: NonNeg | None = None
    history: list[_Change] = []


class _Mission(_Read):
    format: Literal["uavplan-mission/1"]
    scenario: str
    plans: list[_Plan] = Field(min_length=1)
    events: list[_Event]
    uavs: list[_MissionUav] = Field(min_length=1)
    threats: list[_ThreatState]
    arrival_spread_s: NonNeg | None = None
    min_separation_km: NonNeg | None = None


def _within_region(checked, plans, sc: Scenario, source: str) -> None:
    """Every point of the file lies on the battlefield (holding loops may overhang it)."""
    w, h = sc.region.width_km, sc.region.height_km
    pad = max(1.0, 0.1 * max(w, h), 4.0 * max(u.min_turn_radius_km for u in sc.uavs))
    groups = []
    for k, plan in enumerate(plans):
        for j, u in enumerate(plan.uavs):
            where = f"plans[{k}].uavs[{j}]" if len(plans) > 1 or k else f"uavs[{j}]"
            groups.append((f"{where}.waypoints_km", u.waypoints_km))
            groups.append((f"{where}.smoothed_km", u.smoothed_km))
            groups += [(f"{where}.candidates[{c}]", x.waypoints_km)
                       for c, x in enumerate(u.candidates)]
    if isinstance(checked, _Mission):
        groups += [(f"uavs[{j}].track", [p[1:3] for p in u.track])
                   for j, u in enumerate(checked.uavs)]
    for where, points in groups:
        for x, y in points:
            if not (-pad <= x <= w + pad and -pad <= y <= h + pad):
                raise ScenarioError(f"{source}: {where}: point {[x, y]} is off the region "
                                    f"[0, {w:g}] x [0, {h:g}]")


def _drawn_km(u: _PlanUav) -> float:
    """How long a UAV's file says it flies: its smoothed path plus any holding loops."""
    pts = np.asarray(u.smoothed_km or u.waypoints_km or [(0.0, 0.0)], dtype=float)
    loops = 2 * math.pi * u.hold.radius_km * u.hold.loops if u.hold else 0.0
    return float(np.hypot(*np.diff(pts, axis=0).T).sum()) + loops


def load_output(path: str | Path) -> dict:
    """Read and check a result or mission file; :class:`ScenarioError` if it is neither."""
    return check_output(read_tree(path), str(path))


def check_output(data: object, source: str = "input") -> dict:
    """Check, once, that ``data`` is a uavplan result or mission; return it unchanged.

    The file's fields are validated with the types and ranges the readers rely on, its
    ``scenario_data`` like a scenario file, and the UAVs and threats it names against that
    scenario.

    Raises
    ------
    ScenarioError
        With one line naming the file and the first missing or malformed field.
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: not a uavplan result or mission (not a JSON object)")
    fmt = data.get("format")
    if fmt not in (RESULT_FORMAT, MISSION_FORMAT):
        got = "missing" if fmt is None else repr(fmt)[:40]
        raise ScenarioError(
            f"{source}: not a uavplan result or mission (format is {got}; expected "
            f"{RESULT_FORMAT!r} or {MISSION_FORMAT!r})"
        )
    if "scenario_data" not in data:
        raise ScenarioError(f"{source}: missing key 'scenario_data'")
    sc = parse_scenario(data["scenario_data"], f"{source}: scenario_data")
    model = _Result if fmt == RESULT_FORMAT else _Mission
    try:
        checked = model.model_validate(data)
    except ValidationError as err:
        raise ScenarioError(f"{source}: {describe_error(err)}") from None
    speeds = {u.id: u.speed_mps for u in sc.uavs}
    plans = [checked] if fmt == RESULT_FORMAT else checked.plans
    for k, plan in enumerate(plans):
        where = "uavs" if fmt == RESULT_FORMAT else f"plans[{k}].uavs"
        stray = [u.id for u in plan.uavs if u.id not in speeds]
        if stray:
            raise ScenarioError(f"{source}: {where}: UAV {stray[0]!r} is not in scenario_data")
        for j, u in enumerate(plan.uavs):
            lo, hi = speeds[u.id]
            if u.speed_mps is not None and not lo * (1 - 1e-9) <= u.speed_mps <= hi * (1 + 1e-9):
                raise ScenarioError(
                    f"{source}: {where}[{j}].speed_mps: {u.speed_mps:g} is outside the "
                    f"speed range [{lo:g}, {hi:g}] m/s of UAV {u.id!r}")
            if u.flown_length_km is not None and u.flown_length_km > _drawn_km(u) * 1.01 + 0.1:
                raise ScenarioError(
                    f"{source}: {where}[{j}].flown_length_km: {u.flown_length_km:g} is longer "
                    f"than its smoothed_km and holding loops ({_drawn_km(u):.3f} km)")
    _within_region(checked, plans, sc, source)
    if fmt == MISSION_FORMAT:
        if sorted(u.id for u in checked.uavs) != sorted(speeds):
            raise ScenarioError(f"{source}: uavs: the UAVs differ from scenario_data's")
        n = len(sc.all_threats())
        if any(t.index >= n for t in checked.threats) or any(
                e.threat is not None and e.threat >= n for e in checked.events):
            raise ScenarioError(f"{source}: a threat number is beyond the scenario's {n}")
    return data


def is_mission(data: dict) -> bool:
    """Whether ``data`` is a mission (else a single result)."""
    return data.get("format") == MISSION_FORMAT


def scenario_of(data: dict) -> Scenario:
    """The validated scenario the file was made from."""
    return parse_scenario(data["scenario_data"], "scenario_data")


def flown_km(d: dict) -> float:
    """The flown length of a UAV plan or candidate (``flown_length_km``, which counts
    holding loops and may be ``null``), else its path length, else 0."""
    x = d.get("flown_length_km")
    return x if x is not None else d.get("length_km") or 0.0


def plans_of(data: dict) -> list[dict]:
    """Every team plan: the pre-plan first, then one per replanning."""
    return list(data["plans"]) if is_mission(data) else [data]


def final_plans(data: dict) -> dict[str, tuple[dict, dict]]:
    """For each UAV, ``(plan, uav entry)`` of the last plan it is part of, in team order."""
    out: dict[str, tuple[dict, dict]] = {}
    for plan in plans_of(data):
        for u in plan["uavs"]:
            out[u["id"]] = (plan, u)
    order = [u.id for u in scenario_of(data).uavs]
    return dict(sorted(out.items(), key=lambda kv: order.index(kv[0]) if kv[0] in order
                       else len(order)))


def threats_at(data: dict, t_s: float | None = None) -> list[dict]:
    """Every threat of the scenario (known ones first, then pop-ups) as it is at ``t_s``.

    Each item has ``index``, ``center_km``, ``radius_km``, ``grade``, ``popup``,
    ``appears_at_s`` and ``detected_s`` (``None`` for a pop-up the team never saw, and for
    every pop-up of a result). ``t_s=None`` means the end of the mission: every recorded
    radius or grade change applied.
    """
    sc = scenario_of(data)
    base = sc.all_threats()
    n_known = len(sc.threats)
    recorded = {t["index"]: t for t in data["threats"]} if is_mission(data) else {}
    out = []
    for k, t in enumerate(base):
        rec = recorded.get(k, {})
        item = {
            "index": k,
            "center_km": list(t.center_km),
            "radius_km": float(t.radius_km),
            "grade": float(t.grade),
            "popup": k >= n_known,
            "appears_at_s": getattr(t, "appears_at_s", None),
            "detected_s": rec.get("detected_s"),
        }
        for change in rec.get("history") or []:
            if t_s is None or change["t_s"] <= t_s:
                item["radius_km"] = float(change.get("radius_km", item["radius_km"]))
                item["grade"] = float(change.get("grade", item["grade"]))
        out.append(item)
    return out


def _track_length_km(track: list) -> float:
    xy = np.asarray(track, dtype=float).reshape(-1, 4)[:, 1:3]
    return float(np.hypot(*np.diff(xy, axis=0).T).sum()) if len(xy) > 1 else 0.0


def uav_rows(data: dict) -> list[dict]:
    """Per-UAV numbers: length, speed, ETA, arrival, threat flown and smallest turn radius.

    For a result these are the plan's (``threat`` is the planned path's threat cost); for a
    mission, the flown track's, with the speed and ETA of the UAV's last plan.
    """
    finals = final_plans(data)
    flown = {u["id"]: u for u in data["uavs"]} if is_mission(data) else {}
    rows = []
    for uid, (plan, u) in finals.items():
        row = {
            "id": uid,
            "status": u.get("status", ""),
            "length_km": flown_km(u),
            "speed_mps": u["speed_mps"],
            "eta_s": plan["eta_s"],
            "arrival_s": u.get("arrival_s"),
            "threat": (u.get("cost") or {}).get("threat"),
            "min_turn_radius_km": u.get("min_turn_radius_km"),
            "replans": sum(1 for p in plans_of(data)[1:] if any(v["id"] == uid
                                                                   for v in p["uavs"])),
        }
        if uid in flown:
            f = flown[uid]
            speeds = [r[3] for r in f["track"]]
            row.update({
                "status": f.get("status", row["status"]),
                "length_km": _track_length_km(f["track"]),
                "speed_range_mps": [min(speeds), max(speeds)] if speeds else None,
                "arrival_s": f.get("arrival_s"),
                "threat": f.get("threat_flown"),
                "min_turn_radius_km": f.get("min_turn_radius_km"),
            })
        rows.append(row)
    return rows


# -- the HTML report -------------------------------------------------------------------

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
th{background:#eef2f6}td:first-child,th{white-space:nowrap}
dl{display:grid;grid-template-columns:max-content 1fr;gap:.25rem 1.2rem;margin:0}
dt{font-weight:600}dd{margin:0}
.figs{display:grid;grid-template-columns:repeat(auto-fill,minmax(460px,1fr));gap:1rem}
figure{margin:0}figure img{width:100%;height:auto;border:1px solid #e3e7ec;border-radius:4px}
figure.wide{grid-column:1/-1;text-align:center}figure.wide img{width:auto;max-width:100%}
figcaption{font-size:.88rem;color:#4a5868;margin-top:.3rem}
.anim{text-align:center}.anim img{max-width:100%;height:auto}
.muted{color:#6b7785}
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


def _table(head: list[str], rows: list[list[str]], numeric: set[int]) -> str:
    def cell(tag: str, k: int, v: str) -> str:
        cls = ' class="n"' if k in numeric else ""
        return f"<{tag}{cls}>{v}</{tag}>"

    th = "".join(cell("th", k, html.escape(h)) for k, h in enumerate(head))
    body = "".join("<tr>" + "".join(cell("td", k, v) for k, v in enumerate(r)) + "</tr>"
                   for r in rows)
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
            "arrival s", "threat flown" if mission else "threat cost", "min turn radius km"]
    rows = []
    for row in uav_rows(data):
        u = by_id.get(row["id"])
        rows.append([
            html.escape(row["id"]), html.escape(str(row["status"])),
            f"({u.start_km[0]:g}, {u.start_km[1]:g})" if u else "–",
            f"({u.target_km[0]:g}, {u.target_km[1]:g})" if u else "–",
            f"{u.speed_mps[0]:g}–{u.speed_mps[1]:g}" if u else "–",
            _f(row["length_km"], ".2f"), _f(row["speed_mps"]), _f(row["eta_s"]),
            _f(row["arrival_s"]), _f(row["threat"], ".3f"),
            _f(row["min_turn_radius_km"], ".2f"),
        ])
    note = ("<p class=muted>Speed: the one assigned by the UAV's last plan.</p>"
            if mission else "")
    return (f"<section><h2>Per-UAV numbers</h2>"
            f"{_table(head, rows, set(range(5, 11)))}{note}</section>")


def _timeline(data: dict) -> str:
    head = ["t s", "event", "UAV", "threat", "ETA s", "compute s", "detail"]
    rows = [[_f(e["t_s"]), html.escape(str(e["kind"])), _f(e.get("uav")),
             _f(e.get("threat"), "d"), _f(e.get("eta_s")), _f(e.get("compute_s"), ".3f"),
             html.escape(str(e.get("detail", "")))]
            for e in sorted(data["events"], key=lambda e: e["t_s"])]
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
    parts = [_summary(data, sc), _uav_table(data, sc)]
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
        A checked result or mission (see :func:`check_output`).
    animation
        Embed the mission replay (missions only).
    frames, fps
        Animation length and speed (the defaults of :func:`uavplan.plotting.animate`).
    progress
        Called as ``progress(done, total)`` while figures and frames are drawn.
    """
    from . import plotting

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
