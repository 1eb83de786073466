"""Scenario files from GeoJSON (``uavplan import-geojson``).

A GeoJSON FeatureCollection (coordinates ``[lon, lat]``, WGS84) describes the mission; the
``role`` property of each feature says what it is:

- a Point with ``role: start`` or ``role: target`` and ``uav: <id>``: where that UAV starts
  or goes (one of each per UAV). The start may carry ``speed_mps: [min, max]`` (default
  :data:`DEFAULT_SPEEDS_MPS`) and ``min_turn_radius_km``.
- a Point or a Polygon with ``role: threat``: a Point needs ``radius_km``; a Polygon becomes
  its enclosing circle (the smallest circle containing it, found in local km). ``grade``
  (default 1) is Eq. 2's weight; ``popup: true`` with ``appears_at_s`` (default 0) makes
  it a pop-up threat.

Other feature properties are ignored. The collection's own ``properties`` may give
``name``, ``description``, ``origin`` (``lat_deg``, ``lon_deg``, ``alt_m``) and ``region``
(``width_km``, ``height_km``, ``spacing_km``). Without an origin, the origin is the
south-west corner of the features' bounding box (threat circles included) less a margin
of :func:`margin_km`; a width or height not given covers every feature with that margin
on the far side too, rounded up to whole mesh steps.

The scenario written keeps the points in degrees (``start_latlon``, ``target_latlon``,
``center_latlon``), so that the file reads like its source and loads back exactly.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import shapely
import shapely.geometry
import yaml
from pydantic import ConfigDict, Field, ValidationError

from .geodesy import to_geodetic, to_local_km
from .scenario import (
    InputModel,
    Origin,
    PositiveFloat,
    ScenarioError,
    describe_error,
    parse_scenario,
)

__all__ = ["DEFAULT_SPEEDS_MPS", "margin_km", "scenario_from_geojson", "scenario_yaml"]

#: The speed range of a UAV whose start gives no ``speed_mps`` (the paper's UAVs').
DEFAULT_SPEEDS_MPS = (200.0, 300.0)

#: Enclosing-circle radii are rounded up to this many decimals of a km (a millimetre).
_RADIUS_DECIMALS = 6


def margin_km(extent_km: float) -> float:
    """The margin around the features: 5% of their larger extent, at least 2 km."""
    return max(2.0, 0.05 * extent_km)


class _Props(InputModel):
    """Feature properties: other keys (names, styles) are ignored."""

    model_config = ConfigDict(extra="ignore")


class _Start(_Props):
    role: Literal["start"]
    uav: str = Field(min_length=1, max_length=64)
    speed_mps: tuple[PositiveFloat, PositiveFloat] = DEFAULT_SPEEDS_MPS
    min_turn_radius_km: PositiveFloat | None = None


class _Target(_Props):
    role: Literal["target"]
    uav: str = Field(min_length=1, max_length=64)


class _Threat(_Props):
    role: Literal["threat"]
    radius_km: PositiveFloat | None = None
    grade: PositiveFloat = 1.0
    popup: bool = False
    appears_at_s: float = Field(0.0, ge=0)


_ROLES = {"start": _Start, "target": _Target, "threat": _Threat}


class _Region(InputModel):
    width_km: PositiveFloat | None = None
    height_km: PositiveFloat | None = None
    spacing_km: PositiveFloat = 1.0


class _Collection(InputModel):
    """The FeatureCollection's own ``properties``."""

    name: str | None = None
    description: str = ""
    origin: Origin | None = None
    region: _Region = _Region()


def _feature(k: int, feature: object, source: str):
    """``(properties model, shapely geometry in lon/lat)`` of feature ``k``, checked."""
    where = f"{source}: features[{k}]"
    if not isinstance(feature, dict) or feature.get("type") != "Feature":
        raise ScenarioError(f"{where}: not a GeoJSON Feature")
    props = feature.get("properties")
    if not isinstance(props, dict):
        raise ScenarioError(f"{where}.properties: missing (a feature needs a role)")
    role = props.get("role")
    if role not in _ROLES:
        got = "missing" if role is None else repr(role)[:40]
        raise ScenarioError(f"{where}.properties.role: {got} is not start, target or threat")
    try:
        info = _ROLES[role].model_validate(props)
    except ValidationError as err:
        raise ScenarioError(f"{where}.properties.{describe_error(err)}") from None
    try:
        geom = shapely.geometry.shape(feature.get("geometry"))
    except (shapely.errors.ShapelyError, ValueError, TypeError, KeyError, IndexError,
            AttributeError):
        raise ScenarioError(f"{where}.geometry: not a valid GeoJSON geometry") from None
    kinds = ("Point", "Polygon") if role == "threat" else ("Point",)
    if geom.geom_type not in kinds or geom.is_empty:
        raise ScenarioError(f"{where}.geometry: a {role} is a {' or a '.join(kinds)}, "
                            f"not {'an empty ' if geom.is_empty else 'a '}{geom.geom_type}")
    lon, lat = shapely.get_coordinates(geom).T
    if not (np.all(np.isfinite(lon)) and np.all(np.abs(lat) <= 90) and np.all(np.abs(lon) <= 180)):
        raise ScenarioError(f"{where}.geometry: coordinates must be [lon, lat] in degrees")
    if role == "threat" and (info.radius_km is None) == (geom.geom_type == "Point"):
        need = ("a Point threat needs radius_km" if geom.geom_type == "Point" else
                "a Polygon threat's radius is its enclosing circle's; remove radius_km")
        raise ScenarioError(f"{where}.properties: {need}")
    return info, geom


def _circle_km(info: _Threat, geom, origin: Origin) -> tuple[np.ndarray, float]:
    """Centre (km) and radius (km) of a threat in the local frame at ``origin``."""
    km = shapely.transform(geom, lambda lonlat: to_local_km(lonlat[:, 1], lonlat[:, 0], origin))
    if geom.geom_type == "Point":
        return shapely.get_coordinates(km)[0], info.radius_km
    centre = shapely.get_coordinates(shapely.minimum_bounding_circle(km).centroid)[0]
    radius = shapely.minimum_bounding_radius(km)
    return centre, math.ceil(radius * 10**_RADIUS_DECIMALS) / 10**_RADIUS_DECIMALS


def _bounds_km(features, origin: Origin) -> np.ndarray:
    """``[x_min, y_min, x_max, y_max]`` of every feature (threat circles whole), in km."""
    boxes = []
    for info, geom in features:
        if isinstance(info, _Threat):
            c, r = _circle_km(info, geom, origin)
            boxes.append([c[0] - r, c[1] - r, c[0] + r, c[1] + r])
        else:
            lon, lat = shapely.get_coordinates(geom)[0]
            x, y = to_local_km(lat, lon, origin)
            boxes.append([x, y, x, y])
    boxes = np.asarray(boxes, dtype=float)
    return np.concatenate([boxes[:, :2].min(axis=0), boxes[:, 2:].max(axis=0)])


def _origin(features, alt_m: float) -> Origin:
    """The south-west corner of the features' bounding box, less the margin."""
    coords = np.concatenate([shapely.get_coordinates(g) for _, g in features])
    guess = Origin(lat_deg=float(coords[:, 1].min()), lon_deg=float(coords[:, 0].min()),
                   alt_m=alt_m)
    x0, y0, x1, y1 = _bounds_km(features, guess)
    m = margin_km(max(x1 - x0, y1 - y0))
    lat, lon = to_geodetic([x0 - m, y0 - m], guess)
    return Origin(lat_deg=float(lat), lon_deg=float(lon), alt_m=alt_m)


def _latlon(geom) -> list[float]:
    lon, lat = shapely.get_coordinates(geom)[0]
    return [float(lat), float(lon)]


def scenario_from_geojson(data: object, source: str = "geojson", name: str = "geojson") -> dict:
    """The scenario tree (as a scenario file holds it) of a GeoJSON FeatureCollection.

    ``name`` is the scenario's name unless the collection's properties give one.

    Raises
    ------
    ScenarioError
        With one line naming the feature and the property, or the scenario field, at fault.
    """
    if not isinstance(data, dict) or data.get("type") != "FeatureCollection":
        got = type(data).__name__ if not isinstance(data, dict) else repr(data.get("type"))[:40]
        raise ScenarioError(f"{source}: not a GeoJSON FeatureCollection (type is {got})")
    if not isinstance(data.get("features"), list) or not data["features"]:
        raise ScenarioError(f"{source}: features: a FeatureCollection with no features")
    try:
        meta = _Collection.model_validate(data.get("properties") or {})
    except ValidationError as err:
        raise ScenarioError(f"{source}: properties.{describe_error(err, _Collection)}") from None
    features = [_feature(k, f, source) for k, f in enumerate(data["features"])]

    ends: dict[str, dict[str, tuple[int, object, object]]] = {}
    for k, (info, geom) in enumerate(features):
        if not isinstance(info, _Threat):
            mine = ends.setdefault(info.uav, {})
            if info.role in mine:
                raise ScenarioError(f"{source}: features[{k}]: UAV {info.uav!r} has a second "
                                    f"{info.role} (features[{mine[info.role][0]}])")
            mine[info.role] = (k, info, geom)
    if not ends:
        raise ScenarioError(f"{source}: features: no UAV (Points with role start or target)")
    for uav, mine in ends.items():
        for role in ("start", "target"):
            if role not in mine:
                k = next(iter(mine.values()))[0]
                raise ScenarioError(f"{source}: features[{k}]: UAV {uav!r} has no {role} "
                                    f"(a Point with role {role} and uav {uav!r})")

    origin = meta.origin or _origin(features, Origin().alt_m)
    region = meta.region
    h = region.spacing_km
    x0, y0, x1, y1 = _bounds_km(features, origin)
    m = margin_km(max(x1 - x0, y1 - y0))
    width = region.width_km or math.ceil((x1 + m) / h) * h
    height = region.height_km or math.ceil((y1 + m) / h) * h

    threats, popups = [], []
    for info, geom in features:
        if isinstance(info, _Threat):
            centre, radius = _circle_km(info, geom, origin)
            if geom.geom_type == "Point":  # the degrees as given
                latlon = _latlon(geom)
            else:
                latlon = [float(v) for v in to_geodetic(centre, origin)]
            t = {"center_latlon": latlon, "radius_km": radius, "grade": info.grade}
            if info.popup:
                popups.append({**t, "appears_at_s": info.appears_at_s})
            else:
                threats.append(t)
    uavs = []
    for uav, mine in ends.items():
        _, start, start_geom = mine["start"]
        u = {"id": uav, "start_latlon": _latlon(start_geom),
             "target_latlon": _latlon(mine["target"][2]), "speed_mps": list(start.speed_mps)}
        if start.min_turn_radius_km is not None:
            u["min_turn_radius_km"] = start.min_turn_radius_km
        uavs.append(u)

    tree = {"name": meta.name or name, "description": meta.description,
            "origin": origin.model_dump(),
            "region": {"width_km": width, "height_km": height, "spacing_km": h},
            "threats": threats, "popup_threats": popups, "uavs": uavs}
    if not tree["description"]:
        del tree["description"]
    parse_scenario(tree, f"{source}: as a scenario")
    return tree


def scenario_yaml(tree: dict) -> str:
    """The scenario file's text: YAML, points as ``[lat_deg, lon_deg]``."""
    head = ("# built by uavplan import-geojson; points are [lat_deg, lon_deg], placed on the "
            "region through origin\n")
    return head + yaml.safe_dump(tree, sort_keys=False, default_flow_style=None,
                                 allow_unicode=True, width=100)
