"""Axisymmetric silos: a cylindrical wall split into height bands on a conical hopper
with a circular outlet, flat discs/annuli (outlet lid, top lid), and a central vertical
tube with square holes (seed 001's decompression tube).

Coordinates: the silo axis is the z axis (x = y = 0), z up, z = 0 is the outlet plane.
All lengths in metres, angles in degrees.  Circles are regular polygons of
``n_segments`` sides (so areas and volumes are those of the polygonal prism/frustum;
the tests compare them with the exact circle formulas at the chord error).

Symmetry sectors: a silo whose geometry and loading are axisymmetric can be simulated
in a sector 0 ≤ θ ≤ S (S = 90° or 180°) between two mirror planes through the axis
(:func:`clip_to_sector`, :func:`mirror_planes`, :func:`in_sector`); every mesh here has
vertices at θ = 0 and at multiples of 15°, so clipping cuts no face.

Normals (right-hand rule) point into the granular domain: inwards (towards the axis)
on the silo wall, +z on the outlet lid, −z on the top lid.  The tube is a thin wall
with grains on both sides; its normals point outwards (into the annulus between tube
and silo wall, where the wall-pressure bands are measured).
"""
from __future__ import annotations

import math

import numpy as np

from .mesh import Mesh, quad


def _check_positive(**kw):
    for name, v in kw.items():
        if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name}: must be a finite number > 0, got {v!r}")


def _check_segments(n_segments):
    if not (isinstance(n_segments, (int, np.integer)) and n_segments >= 3):
        raise ValueError(f"n_segments: must be an integer >= 3, got {n_segments!r}")


def hopper_height(diameter: float, outlet_diameter: float, hopper_angle_deg: float) -> float:
    """Height [m] of a conical hopper from the outlet (diameter ``outlet_diameter``) to
    the cylinder (``diameter``); ``hopper_angle_deg`` is the wall angle from the
    horizontal (45° for seed 001, where it equals the half-angle from the vertical)."""
    _check_positive(diameter=diameter, outlet_diameter=outlet_diameter)
    if outlet_diameter >= diameter:
        raise ValueError(f"outlet_diameter: {outlet_diameter} m must be smaller than diameter {diameter} m")
    if not (0.0 < hopper_angle_deg < 90.0):
        raise ValueError(f"hopper_angle_deg: must be in (0, 90) degrees, got {hopper_angle_deg!r}")
    return 0.5 * (diameter - outlet_diameter) * math.tan(math.radians(hopper_angle_deg))


def silo_radius_at(z, diameter: float, outlet_diameter: float, hopper_angle_deg: float):
    """Inner radius [m] of the silo wall at height ``z`` [m] (array or scalar)."""
    hh = hopper_height(diameter, outlet_diameter, hopper_angle_deg)
    z = np.asarray(z, float)
    r0, r1 = 0.5 * outlet_diameter, 0.5 * diameter
    return np.where(z < hh, r0 + (r1 - r0) * np.clip(z, 0.0, None) / hh, r1)


def silo_volume_below(z, diameter: float, outlet_diameter: float, hopper_angle_deg: float) -> float:
    """Exact (circular) volume [m^3] of the silo between the outlet plane and height z."""
    hh = hopper_height(diameter, outlet_diameter, hopper_angle_deg)
    r0, r1 = 0.5 * outlet_diameter, 0.5 * diameter
    zc = min(max(z, 0.0), hh)
    rz = r0 + (r1 - r0) * zc / hh
    v = math.pi * zc / 3.0 * (r0 * r0 + r0 * rz + rz * rz)
    if z > hh:
        v += math.pi * r1 * r1 * (z - hh)
    return v


def _ring(radius: float, z: float, n: int, phase: float = 0.0) -> np.ndarray:
    th = phase + 2.0 * np.pi * np.arange(n) / n
    return np.c_[radius * np.cos(th), radius * np.sin(th), np.full(n, z)]


def disc(radius: float, z: float, group: str, *, inner_radius: float = 0.0,
         n_segments: int = 48, normal_up: bool = True) -> Mesh:
    """Flat disc (``inner_radius`` = 0) or annulus at height ``z`` [m], normal ±z.

    A disc is a fan of ``n_segments`` triangles around its centre; an annulus a band
    of 2 ``n_segments`` triangles.  ``normal_up`` selects +z (a floor / outlet lid)
    or −z (a lid above the grains).
    """
    _check_positive(radius=radius)
    _check_segments(n_segments)
    if not (0.0 <= inner_radius < radius):
        raise ValueError(f"inner_radius: must be in [0, radius={radius}) m, got {inner_radius!r}")
    outer = _ring(radius, z, n_segments)
    faces = []
    if inner_radius == 0.0:
        v = np.vstack([outer, [[0.0, 0.0, z]]])
        c = n_segments
        for i in range(n_segments):
            j = (i + 1) % n_segments
            faces.append([c, i, j])          # counter-clockwise seen from +z: normal +z
    else:
        v = np.vstack([outer, _ring(inner_radius, z, n_segments)])
        n = n_segments
        for i in range(n):
            j = (i + 1) % n
            faces += [[n + i, i, j], [n + i, j, n + j]]
    faces = np.array(faces, int)
    if not normal_up:
        faces = faces[:, ::-1]
    return Mesh(v, faces, {group: np.arange(len(faces))})


def parse_band_edges(text: str) -> np.ndarray:
    """Band edges [m] from a comma-separated string of heights in millimetres
    (``"20,60,100,160,240,320,400"``), strictly increasing and ≥ 0."""
    try:
        edges = np.array([float(s) for s in str(text).split(",") if s.strip()], float) * 1e-3
    except ValueError:
        raise ValueError(f"band_edges: expected comma-separated heights in mm, got {text!r}") from None
    if len(edges) < 2 or not np.all(np.isfinite(edges)) or edges[0] < 0 or np.any(np.diff(edges) <= 0):
        raise ValueError(f"band_edges: need >= 2 finite, increasing heights >= 0 mm, got {text!r}")
    return edges


def ring_edges(height: float, transition: float, ring_height: float, top: float | None = None) -> np.ndarray:
    """Edges [m] of the wall's pressure rings: every ``ring_height`` [m] up and down from
    the cone/cylinder ``transition`` [m] (so one edge lies exactly on it), from the outlet
    plane z = 0 to ``top`` [m] (default ``height``, the rim); the lowest and the highest
    ring are shorter where the grid does not meet 0 or ``top``.  Above ``top`` the wall
    carries no ring."""
    _check_positive(height=height, ring_height=ring_height)
    top = height if top is None else top
    if not (math.isfinite(top) and 0.0 < top <= height + 1e-12):
        raise ValueError(f"top: rings must end within (0, height={height}] m, got {top!r}")
    if not (math.isfinite(transition) and 0.0 <= transition <= height):
        raise ValueError(f"transition: must lie within [0, height={height}] m, got {transition!r}")
    k_lo = -int(math.floor(transition / ring_height + 1e-9))
    k_hi = int(math.floor((top - transition) / ring_height + 1e-9))
    grid = transition + ring_height * np.arange(k_lo, k_hi + 1)
    grid = grid[(grid > 1e-9) & (grid < top - 1e-9)]
    return np.unique(np.r_[0.0, grid, top])


def wall_area_between(z_lo, z_hi, diameter: float, outlet_diameter: float, hopper_angle_deg: float):
    """Lateral wall area [m^2] of the (circular) silo between heights ``z_lo`` and
    ``z_hi`` [m] (arrays broadcast; 0 where z_hi <= z_lo): the cone's frustum
    π (r_a + r_b) s (s its slant height) below the transition, π D Δz above.  The
    n-gon mesh has the same areas times one perimeter factor, so ratios of areas (the
    share of a ring inside a band) are exact for the mesh too."""
    hh = hopper_height(diameter, outlet_diameter, hopper_angle_deg)
    lo = np.asarray(z_lo, float)
    hi = np.asarray(z_hi, float)
    lo, hi = np.broadcast_arrays(np.clip(lo, 0.0, None), np.clip(hi, 0.0, None))
    hi = np.maximum(hi, lo)
    cone_lo, cone_hi = np.minimum(lo, hh), np.minimum(hi, hh)
    ra = silo_radius_at(cone_lo, diameter, outlet_diameter, hopper_angle_deg)
    rb = silo_radius_at(cone_hi, diameter, outlet_diameter, hopper_angle_deg)
    cone = math.pi * (ra + rb) * np.hypot(cone_hi - cone_lo, rb - ra)
    cyl = math.pi * diameter * (np.maximum(hi, hh) - np.maximum(lo, hh))
    out = cone + cyl
    return out if out.ndim else float(out)


def conical_silo(diameter: float, height: float, outlet_diameter: float,
                 hopper_angle_deg: float = 45.0, *, band_edges=None, ring_edges=None, n_segments: int = 48,
                 max_strip_height: float = 0.04, with_outlet_lid: bool = True,
                 with_top_lid: bool = False) -> Mesh:
    """Cylindrical silo of inner ``diameter`` on a conical hopper to a circular outlet.

    ``height`` [m] is the total height from the outlet plane (z = 0) to the top rim.
    Groups: ``hopper`` (cone faces), ``cylinder`` (vertical faces), ``wall`` (both),
    ``wall_band_<k>`` for k = 0 … len(band_edges) − 2 (faces whose mid-height lies in
    [band_edges[k], band_edges[k+1]) [m]; the mesh has rings at every band edge and at
    the cone/cylinder transition so a band's faces cover exactly its height interval),
    ``wall_ring_<k>`` for every row of faces between two consecutive vertex rings below
    the last of ``ring_edges`` (the rows are the pressure rings: their edges are
    ``ring_edges`` (:func:`ring_edges`) and the band edges, so any band layout made of
    these edges is a sum of whole rings; :func:`mesh_ring_edges` gives them),
    ``outlet_lid`` (disc at z = 0, normal +z) and ``top_lid`` (disc at z = height,
    normal −z) if asked.  With both lids the mesh is closed and
    :meth:`Mesh.enclosed_volume` is the silo volume.
    """
    _check_positive(diameter=diameter, height=height, outlet_diameter=outlet_diameter,
                    max_strip_height=max_strip_height)
    _check_segments(n_segments)
    hh = hopper_height(diameter, outlet_diameter, hopper_angle_deg)
    if height <= hh:
        raise ValueError(f"height: {height} m must exceed the hopper height {hh:.4g} m")
    edges = np.asarray([] if band_edges is None else band_edges, float)
    if len(edges) and (edges[0] < 0 or edges[-1] > height + 1e-12 or np.any(np.diff(edges) <= 0)):
        raise ValueError(f"band_edges: must increase within [0, height={height}] m, got {list(edges)}")
    rings = np.asarray([] if ring_edges is None else ring_edges, float)
    if len(rings) and (rings[0] < -1e-12 or rings[-1] > height + 1e-12 or np.any(np.diff(rings) <= 0)):
        raise ValueError(f"ring_edges: must increase within [0, height={height}] m, got {list(rings)}")
    # ring heights: ends, transition, band edges, pressure rings, and no strip taller than max_strip_height
    zs = set([0.0, hh, height] + [float(e) for e in edges] + [float(e) for e in rings])
    zs = np.array(sorted(zs))
    fine = [zs[0]]
    for za, zb in zip(zs[:-1], zs[1:]):
        k = max(1, int(math.ceil((zb - za) / max_strip_height - 1e-9)))
        fine += list(za + (zb - za) * np.arange(1, k + 1) / k)
    zs = np.array(fine)
    zs = zs[np.r_[True, np.diff(zs) > 1e-12]]
    radii = silo_radius_at(zs, diameter, outlet_diameter, hopper_angle_deg)
    n = n_segments
    verts = np.vstack([_ring(r, z, n) for r, z in zip(radii, zs)])
    faces, mids = [], []
    for k in range(len(zs) - 1):
        a, b = k * n, (k + 1) * n
        for i in range(n):
            j = (i + 1) % n
            # seen from the axis the ring runs clockwise: (a+i, b+i, b+j) gives inward normals
            faces += [[a + i, b + i, b + j], [a + i, b + j, a + j]]
            mids += [0.5 * (zs[k] + zs[k + 1])] * 2
    mids = np.array(mids)
    faces = np.array(faces, int)
    groups = {"hopper": np.nonzero(mids < hh)[0], "cylinder": np.nonzero(mids >= hh)[0],
              "wall": np.arange(len(faces))}
    for k in range(len(edges) - 1):
        groups[f"wall_band_{k}"] = np.nonzero((mids >= edges[k]) & (mids < edges[k + 1]))[0]
    if len(rings):
        row = np.repeat(np.arange(len(zs) - 1), 2 * n)
        for k in range(int(np.searchsorted(zs, rings[-1] - 1e-12))):
            groups[f"wall_ring_{k}"] = np.nonzero(row == k)[0]
    mesh = Mesh(verts, faces, groups)
    if with_outlet_lid:
        mesh = mesh + disc(0.5 * outlet_diameter, 0.0, "outlet_lid", n_segments=n, normal_up=True)
    if with_top_lid:
        mesh = mesh + disc(0.5 * diameter, height, "top_lid", n_segments=n, normal_up=False)
    return mesh


def mesh_ring_edges(mesh: Mesh) -> np.ndarray:
    """Edges [m] of the ``wall_ring_<k>`` rows of a :func:`conical_silo` mesh, from its
    vertices (len = number of rings + 1)."""
    k, zs = 0, []
    while f"wall_ring_{k}" in mesh.groups:
        z = mesh.vertices[mesh.faces[mesh.groups[f"wall_ring_{k}"]]][:, :, 2]
        if not zs:
            zs.append(float(z.min()))
        zs.append(float(z.max()))
        k += 1
    return np.array(zs)


def tube_hole_layout(z_bottom: float, z_top: float, hole_size: float, hole_rows: int,
                     first_row_z: float, row_spacing: float):
    """Centre heights [m] of the hole rows, checked to lie within the tube with a
    margin of half a hole plus one hole size of solid wall at each end."""
    if not (isinstance(hole_rows, (int, np.integer)) and hole_rows >= 0):
        raise ValueError(f"hole_rows: must be an integer >= 0, got {hole_rows!r}")
    zc = first_row_z + row_spacing * np.arange(hole_rows)
    if hole_rows:
        if hole_rows > 1 and row_spacing <= hole_size:
            raise ValueError(f"row_spacing: {row_spacing} m must exceed hole_size {hole_size} m "
                             "(holes of neighbouring rows would merge)")
        if zc[0] - 0.5 * hole_size < z_bottom + hole_size - 1e-12:
            raise ValueError(f"first_row_z: lowest hole row at {zc[0]:.4g} m is too close to the tube "
                             f"bottom {z_bottom:.4g} m (need one hole size of wall below it)")
        if zc[-1] + 0.5 * hole_size > z_top - hole_size + 1e-12:
            raise ValueError(f"hole_rows: highest hole row at {zc[-1]:.4g} m is too close to the tube "
                             f"top {z_top:.4g} m (need one hole size of wall above it)")
    return zc


def holed_tube(diameter: float, z_bottom: float, z_top: float, *, hole_size: float,
               hole_rows: int, hole_columns: int, first_row_z: float, row_spacing: float,
               n_segments: int = 24, max_strip_height: float = 0.04, group: str = "tube") -> Mesh:
    """Vertical tube on the axis (open at both ends) with square holes.

    ``hole_rows`` rows of ``hole_columns`` square holes of side ``hole_size`` [m]
    (arc length × height; the arc is approximated by the polygon's chords), the
    columns equally spaced in angle starting at 0 (the +x direction), rows at
    ``first_row_z + i · row_spacing`` [m].  The surface is a grid in (angle, z) whose
    lines include every hole edge, so a hole is exactly the missing cells.  Groups:
    ``group`` (all faces).  Normals point outwards (away from the axis).
    """
    _check_positive(diameter=diameter, hole_size=hole_size, max_strip_height=max_strip_height)
    _check_segments(n_segments)
    if not z_top > z_bottom:
        raise ValueError(f"z_top: {z_top} m must exceed z_bottom {z_bottom} m")
    if not (isinstance(hole_columns, (int, np.integer)) and hole_columns >= 0):
        raise ValueError(f"hole_columns: must be an integer >= 0, got {hole_columns!r}")
    r = 0.5 * diameter
    half_angle = 0.5 * hole_size / r
    if hole_columns and 2 * half_angle * hole_columns >= 2 * math.pi * 0.95:
        raise ValueError(f"hole_size: {hole_columns} holes of {hole_size} m do not fit around a tube "
                         f"of diameter {diameter} m")
    zc = tube_hole_layout(z_bottom, z_top, hole_size, hole_rows, first_row_z, row_spacing)
    col_th = 2 * math.pi * np.arange(hole_columns) / max(hole_columns, 1)
    # angular grid lines: uniform + hole edges (wrapped into [0, 2 pi))
    th = list(2 * math.pi * np.arange(n_segments) / n_segments)
    for c in col_th:
        th += [(c - half_angle) % (2 * math.pi), (c + half_angle) % (2 * math.pi)]
    th = np.unique(np.round(np.array(th), 12))
    # height grid lines: ends + hole edges, no strip taller than max_strip_height
    zl = sorted(set([z_bottom, z_top] + [float(z - 0.5 * hole_size) for z in zc]
                    + [float(z + 0.5 * hole_size) for z in zc]))
    fine = [zl[0]]
    for za, zb in zip(zl[:-1], zl[1:]):
        k = max(1, int(math.ceil((zb - za) / max_strip_height - 1e-9)))
        fine += list(za + (zb - za) * np.arange(1, k + 1) / k)
    zl = np.array(fine)
    na = len(th)
    verts = np.vstack([np.c_[r * np.cos(th), r * np.sin(th), np.full(na, z)] for z in zl])
    faces = []
    for k in range(len(zl) - 1):
        zm = 0.5 * (zl[k] + zl[k + 1])
        in_row = np.any(np.abs(zm - zc) < 0.5 * hole_size) if len(zc) else False
        for i in range(na):
            j = (i + 1) % na
            if in_row and hole_columns:
                ta, tb = th[i], th[j] if j else th[j] + 2 * math.pi
                tm = 0.5 * (ta + tb)
                dist = np.abs((tm - col_th + math.pi) % (2 * math.pi) - math.pi)
                if np.any(dist < half_angle):
                    continue
            a, b = k * na, (k + 1) * na
            # counter-clockwise ring seen from +z: (a+i, a+j, b+j) gives outward normals
            faces += [[a + i, a + j, b + j], [a + i, b + j, b + i]]
    faces = np.array(faces, int).reshape(-1, 3)
    return Mesh(verts, faces, {group: np.arange(len(faces))})


def tube_hole_chord(diameter: float, hole_size: float) -> float:
    """Chord [m] across one hole's arc (``hole_size`` long) on a tube of ``diameter``:
    the narrowest a hole cut by :func:`holed_tube` can be (more angular grid lines
    inside the hole bring its width towards ``hole_size``)."""
    r = 0.5 * diameter
    return 2 * r * math.sin(0.5 * hole_size / r)


SECTORS_DEG = (90.0, 180.0, 360.0)


def _check_sector(sector_deg):
    if sector_deg not in SECTORS_DEG:
        raise ValueError(f"sector_deg: must be one of {list(SECTORS_DEG)}, got {sector_deg!r}")


def _sector_normals(sector_deg: float):
    """Unit normals (2, 3) of the two mirror half-planes θ = 0 and θ = S, pointing into
    the sector (S ≤ 180°: the sector is where both n · p ≥ 0)."""
    s = math.radians(sector_deg)
    return np.array([[0.0, 1.0, 0.0], [math.sin(s), -math.cos(s), 0.0]])


def in_sector(points, sector_deg: float, margin: float = 0.0) -> np.ndarray:
    """Mask of points (N, 3) [m] inside the sector 0 ≤ θ ≤ ``sector_deg`` at distance ≥
    ``margin`` [m] from both mirror planes (all points for 360°)."""
    _check_sector(sector_deg)
    p = np.asarray(points, float).reshape(-1, 3)
    if sector_deg == 360.0:
        return np.ones(len(p), bool)
    n = _sector_normals(sector_deg)
    return np.all(p @ n.T >= margin, axis=1)


def clip_to_sector(mesh: Mesh, sector_deg: float) -> Mesh:
    """The faces of ``mesh`` whose centroid lies in the sector 0 ≤ θ ≤ ``sector_deg``
    (faces centred on the axis, as a disc's fan, by their own angle); the mesh itself
    for 360°.  Meant for the axisymmetric meshes of this module, whose vertex rings
    include θ = 0 and θ = ``sector_deg``."""
    _check_sector(sector_deg)
    if sector_deg == 360.0:
        return mesh
    c = mesh.centroids()
    th = np.degrees(np.arctan2(c[:, 1], c[:, 0])) % 360.0
    part = mesh.faces_where(th <= sector_deg + 1e-9)
    used = part.vertices[np.unique(part.faces)] if len(part.faces) else np.zeros((0, 3))
    if not np.all(in_sector(used, sector_deg, margin=-1e-9)):
        raise ValueError(f"sector_deg: the mesh has faces across the mirror planes of a {sector_deg:g} deg "
                         "sector (its rings need vertices at 0 deg and at the sector angle)")
    return part


def mirror_planes(sector_deg: float, radius: float, z_lo: float, z_hi: float,
                  group: str = "mirror") -> Mesh:
    """The two mirror half-planes θ = 0 and θ = ``sector_deg`` of a sector, each a
    rectangle from the axis out to ``radius`` [m] between ``z_lo`` and ``z_hi`` [m],
    normals into the sector.  Empty for 360°."""
    _check_sector(sector_deg)
    if sector_deg == 360.0:
        return Mesh.empty()
    _check_positive(radius=radius)
    if not z_hi > z_lo:
        raise ValueError(f"z_hi: {z_hi} m must exceed z_lo {z_lo} m")
    out = Mesh.empty()
    for th, nrm in zip((0.0, math.radians(sector_deg)), _sector_normals(sector_deg)):
        ex, ey = radius * math.cos(th), radius * math.sin(th)
        m = quad((0, 0, z_lo), (ex, ey, z_lo), (ex, ey, z_hi), (0, 0, z_hi), group)
        if np.dot(m.normals()[0], nrm) < 0:
            m = m.flipped()
        out = out + m
    return out


def point_in_silo(points, diameter: float, height: float, outlet_diameter: float,
                  hopper_angle_deg: float, margin: float = 0.0) -> np.ndarray:
    """Mask of points (N, 3) [m] inside the silo at distance ≥ ``margin`` [m] from its
    wall (radially, i.e. conservative on the cone by 1/cos(angle)) and z in
    [margin, height − margin]."""
    p = np.asarray(points, float).reshape(-1, 3)
    rho = np.hypot(p[:, 0], p[:, 1])
    rad = silo_radius_at(p[:, 2], diameter, outlet_diameter, hopper_angle_deg)
    hh = hopper_height(diameter, outlet_diameter, hopper_angle_deg)
    m_r = np.where(p[:, 2] < hh, margin / max(math.sin(math.radians(hopper_angle_deg)), 1e-9), margin)
    return (rho <= rad - m_r) & (p[:, 2] >= margin) & (p[:, 2] <= height - margin)
