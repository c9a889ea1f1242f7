"""Rectangular silos: slot silos (quasi-2D / 2D, with flat, wedge-hopper or multi-outlet
bottoms) and a square box whose walls are split into separately movable panels.

Coordinates: x across the width, y through the depth, z up; z = 0 is the outlet
plane.  All lengths in metres, angles in degrees.
"""
from __future__ import annotations

import math

import numpy as np

from .mesh import Mesh, extrude_profile_y, polygon_ring, quad


def _check_positive(**kw):
    for name, v in kw.items():
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name}: must be a finite number > 0, got {v!r}")


def slot_bottom_profile(width: float, outlet_width: float, hopper_angle_deg: float,
                        n_outlets: int = 1):
    """Bottom of a slot silo as polylines in the x–z plane, and the outlet gaps.

    The width is divided into ``n_outlets`` equal cells; each cell has a centred
    outlet of width ``outlet_width`` and, for ``hopper_angle_deg`` > 0 (measured from
    the horizontal; 0 = flat bottom), two inclined hopper walls rising from the
    outlet edges to the cell's borders.  Returns ``(polylines, gaps, hopper_height)``
    where each polyline is a list of (x, z) points running in +x and ``gaps`` is a
    list of (x_left, x_right) outlet intervals at z = 0.
    """
    _check_positive(width=width, outlet_width=outlet_width)
    if not (isinstance(n_outlets, int) and n_outlets >= 1):
        raise ValueError(f"n_outlets: must be an integer >= 1, got {n_outlets!r}")
    if not (0.0 <= hopper_angle_deg < 90.0):
        raise ValueError(f"hopper_angle_deg: must be in [0, 90) degrees, got {hopper_angle_deg!r}")
    cell = width / n_outlets
    if outlet_width >= cell:
        raise ValueError(f"outlet_width: {outlet_width} m must be smaller than the width "
                         f"available per outlet ({cell} m)")
    slope = math.tan(math.radians(hopper_angle_deg))
    hopper_height = 0.5 * (cell - outlet_width) * slope
    pts = [(0.0, hopper_height)]
    polylines, gaps = [], []
    for i in range(n_outlets):
        xc = (i + 0.5) * cell
        xl, xr = xc - 0.5 * outlet_width, xc + 0.5 * outlet_width
        pts.append((xl, 0.0))
        polylines.append(pts)
        gaps.append((xl, xr))
        pts = [(xr, 0.0), ((i + 1) * cell, hopper_height)]
    polylines.append(pts)
    # drop zero-length segments (flat bottom: the hopper rise is vertical by 0)
    clean = []
    for line in polylines:
        out = [line[0]]
        for p in line[1:]:
            if math.dist(p, out[-1]) > 1e-12:
                out.append(p)
        clean.append(out)
    return clean, gaps, hopper_height


def _split_at_x(line, cuts):
    """Insert points into an x-increasing polyline at every x in ``cuts``."""
    out = [line[0]]
    for (xa, za), (xb, zb) in zip(line[:-1], line[1:]):
        for c in cuts:
            if xa + 1e-12 < c < xb - 1e-12:
                out.append((c, za + (zb - za) * (c - xa) / (xb - xa)))
        out.append((xb, zb))
    return out


def slot_silo(width: float, depth: float, height: float, outlet_width: float,
              hopper_angle_deg: float = 0.0, n_outlets: int = 1,
              n_bottom_segments: int = 10, n_wall_bands: int = 1,
              with_front_back: bool = True, with_top: bool = False) -> Mesh:
    """A rectangular silo, uniform in depth (y), with slot outlets through the whole depth.

    Parameters
    ----------
    width, depth, height : float
        Inner dimensions [m]; ``height`` counts from the outlet plane z = 0.
    outlet_width : float
        Width of each slot outlet [m].
    hopper_angle_deg : float
        Hopper wall angle from the horizontal [deg]; 0 gives a flat bottom.
    n_outlets : int
        Number of outlets (each centred in an equal share of the width).
    n_bottom_segments : int
        The bottom (all faces below the hopper top, flat or inclined) is split into
        this many equal intervals of x; groups ``bottom_segment_0`` … from the left.
    n_wall_bands : int
        The vertical side walls are split into this many equal height bands,
        groups ``wall_band_0`` (lowest) …
    with_front_back : bool
        Add front (y = 0) and back (y = depth) walls (groups ``front``, ``back``).

    Groups: ``wall_left``, ``wall_right``, ``bottom``, ``bottom_segment_i``,
    ``wall_band_i``, ``front``, ``back``, ``outlet_lid_j`` and ``outlet_lid`` (the
    removable lids closing the outlets), ``top`` if ``with_top`` (closes the mesh).
    """
    _check_positive(width=width, depth=depth, height=height)
    polylines, gaps, h_hop = slot_bottom_profile(width, outlet_width, hopper_angle_deg, n_outlets)
    if h_hop >= height:
        raise ValueError(f"height: {height} m must exceed the hopper height {h_hop:.4g} m")
    seg_edges = np.linspace(0.0, width, n_bottom_segments + 1)
    mesh = Mesh.empty()
    # bottom: every polyline split at segment boundaries, each piece in its segment
    for line in polylines:
        line = _split_at_x(line, seg_edges[1:-1])
        for a, b in zip(line[:-1], line[1:]):
            xm = 0.5 * (a[0] + b[0])
            k = min(int(np.searchsorted(seg_edges, xm, side="right") - 1), n_bottom_segments - 1)
            piece = extrude_profile_y([a, b], 0.0, depth, ["bottom"])
            mesh = mesh + piece.with_group(f"bottom_segment_{k}")
    # side walls, in height bands from the hopper top upwards
    z_edges = np.linspace(h_hop, height, n_wall_bands + 1)
    for k in range(n_wall_bands):
        za, zb = z_edges[k], z_edges[k + 1]
        mesh = mesh + extrude_profile_y([(0.0, zb), (0.0, za)], 0.0, depth, ["wall_left"]).with_group(f"wall_band_{k}")
        mesh = mesh + extrude_profile_y([(width, za), (width, zb)], 0.0, depth, ["wall_right"]).with_group(f"wall_band_{k}")
    mesh = mesh + _lids_and_faces(polylines, gaps, width, depth, height, with_front_back)
    if with_top:
        mesh = mesh + extrude_profile_y([(width, height), (0.0, height)], 0.0, depth, ["top"])
    return mesh


def _planar_polygon_y(outline_xz, y: float, group: str) -> Mesh:
    """Fan triangulation of a convex polygon (x, z points, counter-clockwise) at y, normal +y."""
    pts = np.array([(x, y, z) for x, z in outline_xz])
    c = pts.mean(axis=0)
    verts = np.vstack([c, pts])
    n = len(pts)
    faces = [[0, 1 + (i + 1) % n, 1 + i] for i in range(n)]
    return Mesh(verts, faces, {group: np.arange(n)})


def _lids_and_faces(polylines, gaps, width: float, depth: float, height: float, with_front_back: bool) -> Mesh:
    """The outlet lids (``outlet_lid_j`` and ``outlet_lid`` at z = 0 over each gap) and, if
    asked, the ``front``/``back`` planes cut to the bottom's outline up to ``height``."""
    mesh = Mesh.empty()
    for j, (xl, xr) in enumerate(gaps):
        lid = extrude_profile_y([(xl, 0.0), (xr, 0.0)], 0.0, depth, [f"outlet_lid_{j}"])
        mesh = mesh + lid.with_group("outlet_lid")
    if with_front_back:
        outline = [(0.0, height)]
        for line in polylines:
            outline += [p for p in line if math.dist(p, outline[-1]) > 1e-12]
        outline.append((width, height))
        mesh = mesh + _planar_polygon_y(outline, 0.0, "front") + _planar_polygon_y(outline, depth, "back").flipped()
    return mesh


def paneled_box(width: float, height: float, orifice_diameter: float,
                panels_per_wall: int = 2, n_orifice_segments: int = 32,
                with_top: bool = False) -> Mesh:
    """Square box (side ``width``, wall height ``height``) with a circular bottom orifice.

    Each of the four walls is split into ``panels_per_wall`` panels stacked one on top
    of the other (as in seed 003).  Groups: ``panel_<wall>_<k>`` with wall in
    ``xmin, xmax, ymin, ymax`` and k = 0 (lowest) …; ``wall_<wall>``; ``bottom``
    (the plate around the orifice); ``outlet_lid`` (the polygon closing the orifice,
    inscribed in the circle of ``orifice_diameter``); ``top`` if ``with_top``.
    The box spans x, y in [-width/2, width/2] and z in [0, height].
    """
    _check_positive(width=width, height=height, orifice_diameter=orifice_diameter)
    if orifice_diameter >= width:
        raise ValueError(f"orifice_diameter: {orifice_diameter} m must be smaller than the box width {width} m")
    h = 0.5 * width
    zs = np.linspace(0.0, height, panels_per_wall + 1)
    mesh = Mesh.empty()
    for k in range(panels_per_wall):
        za, zb = zs[k], zs[k + 1]
        walls = {
            "xmin": quad((-h, -h, za), (-h, h, za), (-h, h, zb), (-h, -h, zb), "wall_xmin"),
            "xmax": quad((h, h, za), (h, -h, za), (h, -h, zb), (h, h, zb), "wall_xmax"),
            "ymin": quad((h, -h, za), (-h, -h, za), (-h, -h, zb), (h, -h, zb), "wall_ymin"),
            "ymax": quad((-h, h, za), (h, h, za), (h, h, zb), (-h, h, zb), "wall_ymax"),
        }
        for name, q in walls.items():
            mesh = mesh + q.with_group(f"panel_{name}_{k}")
    # bottom plate: ring between the square outline and the orifice circle, both
    # sampled at the same n angles (counter-clockwise seen from +z); n is a multiple
    # of 4 and the angles start at a corner, so the four corners are vertices and
    # consecutive outer points always lie on one edge.
    if n_orifice_segments < 8 or n_orifice_segments % 4:
        raise ValueError(f"n_orifice_segments: must be a multiple of 4 and >= 8, got {n_orifice_segments!r}")
    n = n_orifice_segments
    ang = 2 * np.pi * np.arange(n) / n + np.pi / 4
    r = 0.5 * orifice_diameter
    circle = np.c_[r * np.cos(ang), r * np.sin(ang), np.zeros(n)]
    # project the directions onto the square (max-norm) to get the outer ring
    d = np.c_[np.cos(ang), np.sin(ang)]
    s = h / np.max(np.abs(d), axis=1)
    square = np.c_[d * s[:, None], np.zeros(n)]
    ring = polygon_ring(square, circle, "bottom")
    mesh = mesh + ring
    lid_v = np.vstack([[0.0, 0.0, 0.0], circle])
    lid_f = [[0, 1 + i, 1 + (i + 1) % n] for i in range(n)]
    mesh = mesh + Mesh(lid_v, lid_f, {"outlet_lid": np.arange(n)})
    if with_top:
        mesh = mesh + quad((-h, -h, height), (-h, h, height), (h, h, height), (h, -h, height), "top")
    return mesh


# ---- equal-length bottom segments (silo_bottoms_2d) ----------------------------------

def slot_bottom_height(x, width: float, outlet_width: float, hopper_angle_deg: float,
                       n_outlets: int = 1):
    """Height [m] of the slot-silo bottom of :func:`slot_bottom_profile` at ``x`` [m]
    (0 over the outlets)."""
    polylines, _, _ = slot_bottom_profile(width, outlet_width, hopper_angle_deg, n_outlets)
    return profile_height(x, polylines)


def _split_polyline_at_arclength(line, s0: float, cuts):
    """Pieces of polyline ``line`` (arc length starting at ``s0``) split at the arc
    lengths ``cuts``; returns ``[(s_mid, [(x, z), ...]), ...]``."""
    pieces = []
    cur = [line[0]]
    s = s0
    for a, b in zip(line[:-1], line[1:]):
        seg = math.dist(a, b)
        inner = [c for c in cuts if s + 1e-12 < c < s + seg - 1e-12]
        for c in inner:
            f = (c - s) / seg
            p = (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]))
            cur.append(p)
            pieces.append(cur)
            cur = [p]
        cur.append(b)
        s += seg
        if any(abs(c - s) <= 1e-12 for c in cuts) and b is not line[-1]:
            pieces.append(cur)   # a cut exactly at a vertex
            cur = [b]
    pieces.append(cur)
    return pieces


def _equal_length_bottom_segments(mesh: Mesh, polylines, depth: float, n_segments: int):
    """``mesh`` plus the bottom ``polylines`` extruded over ``depth``, cut into
    ``n_segments`` groups ``bottom_segment_k`` of equal wall length (numbered from the
    left, zero-length polylines of outlet gaps skipped; the arc length of a piece's middle
    decides its segment).  Returns ``(mesh, segment_lengths)`` [m]."""
    lengths = [sum(math.dist(a, b) for a, b in zip(l[:-1], l[1:])) for l in polylines]
    seg_len = float(sum(lengths)) / n_segments
    cuts = [k * seg_len for k in range(1, n_segments)]
    s0 = 0.0
    for line, ln in zip(polylines, lengths):
        if ln <= 1e-12:
            continue
        for piece in _split_polyline_at_arclength(line, s0, cuts):
            pl = sum(math.dist(a, b) for a, b in zip(piece[:-1], piece[1:]))
            k = min(int((s0 + 0.5 * pl) / seg_len), n_segments - 1)
            s0 += pl
            for a, b in zip(piece[:-1], piece[1:]):
                m = extrude_profile_y([a, b], 0.0, depth, ["bottom"])
                mesh = mesh + m.with_group(f"bottom_segment_{k}")
    return mesh, np.full(n_segments, seg_len)


def slot_silo_wall_segments(width: float, depth: float, height: float, outlet_width: float,
                            hopper_angle_deg: float = 0.0, n_outlets: int = 1,
                            n_segments: int = 10, with_front_back: bool = False):
    """:func:`slot_silo` whose bottom groups ``bottom_segment_k`` are ``n_segments``
    pieces of **equal wall length** along the bottom (outlet gaps skipped), numbered
    from the left, instead of equal x intervals (which put whole segments inside an
    outlet gap).  Seed 002's Fig. 2: 10 segments, 5 on each side of a single outlet.

    Returns ``(mesh, segment_lengths)``; ``segment_lengths`` [m] (in the x–z plane)
    are all equal to (bottom wall length) / ``n_segments``.  The other groups are
    those of :func:`slot_silo`.
    """
    if not (isinstance(n_segments, int) and n_segments >= 1):
        raise ValueError(f"n_segments: must be an integer >= 1, got {n_segments!r}")
    base = slot_silo(width, depth, height, outlet_width, hopper_angle_deg, n_outlets,
                     n_bottom_segments=1, n_wall_bands=1, with_front_back=with_front_back)
    keep = [g for g in base.groups if g not in ("bottom",) and not g.startswith("bottom_segment")]
    mesh = base.subset(keep)
    mesh = Mesh(mesh.vertices, mesh.faces, {k: v for k, v in mesh.groups.items()
                                            if k not in ("bottom",) and not k.startswith("bottom_segment")})
    polylines, _, _ = slot_bottom_profile(width, outlet_width, hopper_angle_deg, n_outlets)
    return _equal_length_bottom_segments(mesh, polylines, depth, n_segments)


def vibrating_panel_box(width: float, height: float, orifice_diameter: float,
                        panels_per_wall: int = 2, overhang: float = 0.0,
                        n_orifice_segments: int = 32, extension_height: float = 0.0,
                        with_top: bool = False) -> Mesh:
    """:func:`paneled_box` whose panels can move normal to themselves without opening gaps.

    Each panel is a rectangle extended by ``overhang`` [m] beyond the box edges on both
    sides in its own plane, and the bottom plate extends ``overhang`` beyond the walls,
    so a panel displaced by less than ``overhang`` (inward or outward) still closes the
    corners and the bottom edge (seed 003's panels slide past each other).  With
    ``extension_height`` > 0 a fixed square chute (group ``fill_extension``) continues
    the walls from ``height`` to ``height + extension_height`` for pouring.  ``with_top``
    closes the box with a fixed lid (group ``top``, normal −z) at the top of the walls
    (or of the chute), so that grains launched by strongly vibrating walls stay inside.

    Groups as :func:`paneled_box`: ``panel_<xmin|xmax|ymin|ymax>_<k>`` (k = 0 lowest),
    ``wall_<wall>``, ``bottom`` (plate, outer half-width ``width/2 + overhang``),
    ``outlet_lid``; plus ``fill_extension`` if requested.  Normals point inwards.
    """
    _check_positive(width=width, height=height, orifice_diameter=orifice_diameter)
    if not (isinstance(panels_per_wall, int) and panels_per_wall >= 1):
        raise ValueError(f"panels_per_wall: must be an integer >= 1, got {panels_per_wall!r}")
    if not (math.isfinite(overhang) and 0.0 <= overhang < width):
        raise ValueError(f"overhang: must be in [0, width) m, got {overhang!r}")
    if orifice_diameter >= width:
        raise ValueError(f"orifice_diameter: {orifice_diameter} m must be smaller than the box width {width} m")
    h, e = 0.5 * width, overhang
    g = h + e
    plate = paneled_box(2 * g, height, orifice_diameter, panels_per_wall=1,
                        n_orifice_segments=n_orifice_segments).subset(["bottom", "outlet_lid"])
    mesh = Mesh.empty() + plate
    zs = np.linspace(0.0, height, panels_per_wall + 1)

    def walls(za, zb):
        return {
            "xmin": quad((-h, -g, za), (-h, g, za), (-h, g, zb), (-h, -g, zb), "wall_xmin"),
            "xmax": quad((h, g, za), (h, -g, za), (h, -g, zb), (h, g, zb), "wall_xmax"),
            "ymin": quad((g, -h, za), (-g, -h, za), (-g, -h, zb), (g, -h, zb), "wall_ymin"),
            "ymax": quad((-g, h, za), (g, h, za), (g, h, zb), (-g, h, zb), "wall_ymax"),
        }

    for k in range(panels_per_wall):
        for name, q in walls(zs[k], zs[k + 1]).items():
            mesh = mesh + q.with_group(f"panel_{name}_{k}")
    if extension_height > 0:
        ext = Mesh.empty()
        for q in walls(height, height + extension_height).values():
            ext = ext + q
        ext = Mesh(ext.vertices, ext.faces, {})
        mesh = mesh + ext.with_group("fill_extension")
    if with_top:
        zt = height + max(extension_height, 0.0)
        mesh = mesh + quad((-g, -g, zt), (-g, g, zt), (g, g, zt), (g, -g, zt), "top")
    return mesh


# ---- silo_bottoms_2d: the Λ-roof reading of the double bottom, and bottoms of any profile ---

def lambda_roof_bottom_profile(width: float, outlet_width: float, roof_base_width: float = 0.0,
                               roof_angle_deg: float = 45.0):
    """A flat floor (z = 0) with two slot outlets, each centred in its half of the width,
    and a Λ roof standing on the floor between them (seed 002's double bottom read as a
    flat plate with two openings under a 45° roof).

    The roof's base, ``roof_base_width`` [m] wide (0 = the whole floor between the
    outlets' inner edges), is centred at x = width/2; its two faces rise at
    ``roof_angle_deg`` from the horizontal to the apex.  Returns ``(polylines, gaps,
    roof_height)`` as :func:`slot_bottom_profile` (polylines in +x, gaps the outlet
    intervals at z = 0, roof_height the apex height [m]).  A roof wider than the floor
    between the outlets would close an outlet, one wider than the silo would leave it:
    both are refused.
    """
    _check_positive(width=width, outlet_width=outlet_width)
    if not (0.0 < roof_angle_deg < 90.0):
        raise ValueError(f"roof_angle_deg: must be in (0, 90) degrees, got {roof_angle_deg!r}")
    if not (math.isfinite(roof_base_width) and roof_base_width >= 0):
        raise ValueError(f"roof_base_width: must be a finite number >= 0, got {roof_base_width!r}")
    cell = 0.5 * width
    if outlet_width >= cell:
        raise ValueError(f"outlet_width: {outlet_width} m must be smaller than the width available per outlet "
                         f"({cell} m)")
    xl0, xr0 = 0.5 * cell - 0.5 * outlet_width, 0.5 * cell + 0.5 * outlet_width
    xl1, xr1 = 1.5 * cell - 0.5 * outlet_width, 1.5 * cell + 0.5 * outlet_width
    gap = xl1 - xr0
    base = gap if roof_base_width == 0 else float(roof_base_width)
    if base >= width:
        raise ValueError(f"roof_base_width: a roof {base} m wide leaves the silo ({width} m wide)")
    if base > gap * (1 + 1e-12):
        raise ValueError(f"roof_base_width: a roof {base} m wide closes an outlet (the floor between the outlets "
                         f"is {gap:.6g} m)")
    xc = 0.5 * width
    h = 0.5 * base * math.tan(math.radians(roof_angle_deg))
    middle = [(xr0, 0.0), (xc - 0.5 * base, 0.0), (xc, h), (xc + 0.5 * base, 0.0), (xl1, 0.0)]
    clean = [middle[0]]
    for q in middle[1:]:
        if math.dist(q, clean[-1]) > 1e-12:
            clean.append(q)
    polylines = [[(0.0, 0.0), (xl0, 0.0)], clean, [(xr1, 0.0), (width, 0.0)]]
    return polylines, [(xl0, xr0), (xl1, xr1)], h


def profile_height(x, polylines):
    """Height [m] of a bottom given as ``polylines`` (x-increasing, as
    :func:`slot_bottom_profile` returns them) at ``x`` [m]; 0 over the gaps."""
    x = np.asarray(x, float)
    z = np.zeros_like(x)
    for line in polylines:
        xs = np.array([p[0] for p in line])
        zs = np.array([p[1] for p in line])
        if len(xs) < 2:
            continue
        sel = (x >= xs[0]) & (x <= xs[-1])
        z[sel] = np.interp(x[sel], xs, zs)
    return z


def profile_max_slope_deg(polylines) -> float:
    """Steepest face of a bottom profile, from the horizontal [deg]."""
    out = 0.0
    for line in polylines:
        for (xa, za), (xb, zb) in zip(line[:-1], line[1:]):
            out = max(out, math.degrees(math.atan2(abs(zb - za), abs(xb - xa))))
    return out


def profile_wall_length(polylines) -> float:
    """Total length [m] of the bottom wall in the x–z plane (outlet gaps excluded)."""
    return float(sum(math.dist(a, b) for line in polylines for a, b in zip(line[:-1], line[1:])))


def segments_at_outlets(polylines, n_segments: int) -> list:
    """Indices of the ``n_segments`` equal-length bottom segments (numbered along the
    wall from the left, gaps skipped: :func:`slot_silo_from_profile`) that touch an
    outlet edge: one segment when an edge lies inside it, two when it lies on a
    boundary between segments."""
    if not (isinstance(n_segments, int) and n_segments >= 1):
        raise ValueError(f"n_segments: must be an integer >= 1, got {n_segments!r}")
    lengths = [sum(math.dist(a, b) for a, b in zip(l[:-1], l[1:])) for l in polylines]
    seg_len = sum(lengths) / n_segments
    out = set()
    s = 0.0
    for ln in lengths[:-1]:           # an outlet after every polyline but the last
        s += ln
        x = s / seg_len
        if abs(x - round(x)) < 1e-9:
            out.update({int(round(x)) - 1, int(round(x))})
        else:
            out.add(min(int(math.floor(x)), n_segments - 1))
    return sorted(k for k in out if 0 <= k < n_segments)


def outlet_wall_angles_deg(polylines) -> list:
    """Per outlet, the angles [deg] from the horizontal of the bottom walls at its left
    and right edges, each rising away from the outlet (0 for a flat floor, > 0 for a
    wall going up; a Λ roof's face next to an outlet counts as rising)."""
    out = []
    for left, right in zip(polylines[:-1], polylines[1:]):
        (xa, za), (xb, zb) = left[-2], left[-1]
        (xc, zc), (xd, zd) = right[0], right[1]
        out.append((math.degrees(math.atan2(za - zb, xb - xa)), math.degrees(math.atan2(zd - zc, xd - xc))))
    return out


def slot_silo_from_profile(width: float, depth: float, height: float, polylines, gaps,
                           n_segments: int = 10, with_front_back: bool = False):
    """A slot silo (uniform in depth y) whose bottom is any profile: ``polylines`` (x–z
    points running in +x, from x = 0 to x = width) with the outlet ``gaps`` between
    them (as :func:`slot_bottom_profile` and :func:`lambda_roof_bottom_profile` return).

    The side walls run from the profile's end heights up to ``height``.  Groups as
    :func:`slot_silo_wall_segments`: ``wall_left``, ``wall_right``, ``wall_band_0``,
    ``bottom`` and ``bottom_segment_k`` (``n_segments`` pieces of equal wall length,
    numbered from the left, gaps skipped), ``outlet_lid_j`` and ``outlet_lid``, and
    ``front``/``back`` if asked.  Returns ``(mesh, segment_lengths)``.
    """
    _check_positive(width=width, depth=depth, height=height)
    if not (isinstance(n_segments, int) and n_segments >= 1):
        raise ValueError(f"n_segments: must be an integer >= 1, got {n_segments!r}")
    if len(polylines) != len(gaps) + 1:
        raise ValueError(f"gaps: {len(gaps)} outlets need {len(gaps) + 1} bottom polylines, got {len(polylines)}")
    if abs(polylines[0][0][0]) > 1e-12 or abs(polylines[-1][-1][0] - width) > 1e-12:
        raise ValueError("polylines: the bottom must run from x = 0 to x = width")
    top = max(z for line in polylines for _, z in line)
    if top >= height:
        raise ValueError(f"height: {height} m must exceed the highest point of the bottom {top:.4g} m")
    mesh = Mesh.empty()
    z_left, z_right = polylines[0][0][1], polylines[-1][-1][1]
    left = extrude_profile_y([(0.0, height), (0.0, z_left)], 0.0, depth, ["wall_left"])
    right = extrude_profile_y([(width, z_right), (width, height)], 0.0, depth, ["wall_right"])
    mesh = mesh + left.with_group("wall_band_0") + right.with_group("wall_band_0")
    mesh = mesh + _lids_and_faces(polylines, gaps, width, depth, height, with_front_back)
    return _equal_length_bottom_segments(mesh, polylines, depth, n_segments)
