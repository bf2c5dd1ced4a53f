"""Where dispersed flights land: the landing points' ellipses and their distance to the range's edge.

The ellipse of probability P about the points' mean is the covariance's, scaled by the radius of the
bivariate normal's P contour, ``k = sqrt(-2 ln(1 - P))`` (the chi-square quantile with two degrees of
freedom): 1.52, 2.45 and 3.44 for 68, 95 and 99.7 %. The distance to the range's edge is the
smallest distance from the ellipse's boundary to the edge, positive while the ellipse is inside.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["ELLIPSE_LEVELS", "ellipse_scale", "landing_ellipse", "ellipse_boundary", "inside_polygon",
           "edge_distance", "landing_dispersion"]

ELLIPSE_LEVELS = (0.68, 0.95, 0.997)  #: probabilities of the reported ellipses [-]


def ellipse_scale(probability: float) -> float:
    """Radius, in standard deviations, of the bivariate normal's contour holding ``probability``.

    Parameters
    ----------
    probability : float
        Share of the points inside [-], in (0, 1).

    Returns
    -------
    float
        ``sqrt(-2 ln(1 - P))`` [-].
    """
    return math.sqrt(-2.0 * math.log(1.0 - probability))


def landing_ellipse(east, north, probability: float) -> dict:
    """The ellipse of ``probability`` of the landing points.

    Parameters
    ----------
    east, north : array_like
        Landing points about the pad [m].
    probability : float
        Share of the points it holds under a bivariate normal [-].

    Returns
    -------
    dict
        ``centre_east_m``, ``centre_north_m`` [m], ``semi_major_m``, ``semi_minor_m`` [m],
        ``major_azimuth_deg`` (the major axis, clockwise from north) [deg], ``probability`` [-]
        and ``inside_share`` (the share of the points actually inside) [-].
    """
    p = np.column_stack([np.asarray(east, float), np.asarray(north, float)])
    c = p.mean(axis=0)
    cov = np.cov(p.T) if len(p) > 1 else np.zeros((2, 2))
    w, v = np.linalg.eigh(cov)
    w = np.clip(w, 0.0, None)
    k = ellipse_scale(probability)
    major = v[:, 1]
    d = p - c
    with np.errstate(divide="ignore", invalid="ignore"):
        r2 = (d @ v[:, 1]) ** 2 / w[1] + (d @ v[:, 0]) ** 2 / w[0] if w[0] > 0 else np.full(len(p), np.inf)
    return {"probability": probability, "centre_east_m": float(c[0]), "centre_north_m": float(c[1]),
            "semi_major_m": float(k * math.sqrt(w[1])), "semi_minor_m": float(k * math.sqrt(w[0])),
            "major_azimuth_deg": float(math.degrees(math.atan2(major[0], major[1])) % 180.0),
            "inside_share": float(np.mean(r2 <= k * k))}


def ellipse_boundary(e: dict, n: int = 181) -> np.ndarray:
    """Points on an ellipse of :func:`landing_ellipse`.

    Parameters
    ----------
    e : dict
        The ellipse.
    n : int
        Points [-].

    Returns
    -------
    ndarray
        ``(n, 2)`` east, north [m].
    """
    s = np.linspace(0.0, 2 * math.pi, n)
    az = math.radians(e["major_azimuth_deg"])
    major, minor = np.array([math.sin(az), math.cos(az)]), np.array([math.cos(az), -math.sin(az)])
    return (np.array([e["centre_east_m"], e["centre_north_m"]])
            + np.outer(e["semi_major_m"] * np.cos(s), major) + np.outer(e["semi_minor_m"] * np.sin(s), minor))


def inside_polygon(point, polygon) -> bool:
    """Whether ``point`` lies inside ``polygon`` (even-odd rule).

    Parameters
    ----------
    point : tuple
        East, north [m].
    polygon : sequence
        Vertices (east, north) [m].

    Returns
    -------
    bool
    """
    x, y = point
    inside = False
    pts = list(polygon)
    for (x1, y1), (x2, y2) in zip(pts, pts[1:] + pts[:1]):
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def edge_distance(points, rng) -> np.ndarray:
    """Signed distance of each point to the range's edge, positive inside.

    Parameters
    ----------
    points : array_like
        ``(n, 2)`` east, north [m].
    rng : Range
        The range (:class:`~apogee_ctl.model.recovery.Range`).

    Returns
    -------
    ndarray
        Distance [m] per point.
    """
    p = np.atleast_2d(np.asarray(points, float))
    if rng.radius_m is not None:
        return rng.radius_m - np.hypot(p[:, 0], p[:, 1])
    poly = np.asarray(rng.polygon_m, float)
    a, b = poly, np.roll(poly, -1, axis=0)
    ab = b - a
    t = np.clip(((p[:, None, :] - a[None]) * ab[None]).sum(-1) / (ab * ab).sum(-1)[None], 0.0, 1.0)
    dist = np.linalg.norm(p[:, None, :] - (a[None] + t[..., None] * ab[None]), axis=-1).min(axis=1)
    sign = np.array([1.0 if inside_polygon(q, poly.tolist()) else -1.0 for q in p])
    return sign * dist


def landing_dispersion(east, north, rng=None) -> dict:
    """The landing points' figures: the ellipses of :data:`ELLIPSE_LEVELS` and, with a range,
    each ellipse's distance to its edge and the points outside it.

    Parameters
    ----------
    east, north : array_like
        Landing points about the pad [m] (flights that landed).
    rng : Range, optional
        The range's edge.

    Returns
    -------
    dict
        ``landed`` [-], ``drift_mean_m``, ``drift_max_m`` [m], ``ellipses`` (a list of
        :func:`landing_ellipse` dicts, each with ``edge_distance_m`` [m] when a range is given),
        ``range`` (its radius or polygon), ``outside_range_n`` [-].
    """
    e, n = np.asarray(east, float), np.asarray(north, float)
    out = {"landed": int(len(e))}
    if len(e) == 0:
        return out
    drift = np.hypot(e, n)
    out.update({"drift_mean_m": float(drift.mean()), "drift_max_m": float(drift.max()),
                "drift_p95_m": float(np.percentile(drift, 95))})
    out["ellipses"] = []
    for lv in ELLIPSE_LEVELS:
        el = landing_ellipse(e, n, lv) if len(e) > 2 else None
        if el is None:
            continue
        if rng is not None:
            el["edge_distance_m"] = float(edge_distance(ellipse_boundary(el), rng).min())
        out["ellipses"].append(el)
    if rng is not None:
        out["range"] = {"radius_m": rng.radius_m} if rng.radius_m is not None else {"polygon_m": [list(v) for v in rng.polygon_m]}
        d = edge_distance(np.column_stack([e, n]), rng)
        out["outside_range_n"] = int((d < 0).sum())
        out["edge_distance_min_m"] = float(d.min())
    return out
