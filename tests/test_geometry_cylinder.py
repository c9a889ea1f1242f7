"""Tests of silolib.geometry.cylinder (no YADE): seed 001's conical silo (D = 240 mm,
H = 520 mm, 45° cone to a 70 mm outlet), height bands, discs, the decompression tube
with square holes and the symmetry sectors (the pour inlet: tests/test_pouring.py)."""
import math

import numpy as np
import pytest

from silolib.geometry import Mesh
from silolib.geometry.cylinder import (clip_to_sector, conical_silo, disc, holed_tube, hopper_height, in_sector,
                                       mesh_ring_edges, mirror_planes, parse_band_edges, point_in_silo, ring_edges,
                                       silo_radius_at, silo_volume_below, tube_hole_chord, wall_area_between)
from silolib.params import params_for_level
from silolib.particles import random_rotations

D, H, DO, ANGLE = 0.24, 0.52, 0.07, 45.0
EDGES = parse_band_edges("20,60,100,160,240,320,400")
N = 96


def polygon_factor(n):
    """Area of a regular n-gon / area of its circumscribed circle."""
    return n * math.sin(2 * math.pi / n) / (2 * math.pi)


def perimeter_factor(n):
    return n * math.sin(math.pi / n) / math.pi


@pytest.fixture(scope="module")
def silo():
    return conical_silo(D, H, DO, ANGLE, band_edges=EDGES, n_segments=N, with_top_lid=True)


def test_hopper_height_45deg():
    assert hopper_height(D, DO, ANGLE) == pytest.approx(0.085, rel=1e-12)


def test_enclosed_volume_matches_cylinder_plus_frustum(silo):
    hh = 0.085
    exact = math.pi * hh / 3 * (0.035 ** 2 + 0.035 * 0.12 + 0.12 ** 2) + math.pi * 0.12 ** 2 * (H - hh)
    assert silo_volume_below(H, D, DO, ANGLE) == pytest.approx(exact, rel=1e-12)
    # polygonal prism/frustum: every cross-section is the n-gon inscribed in the circle
    assert silo.enclosed_volume() == pytest.approx(exact * polygon_factor(N), rel=1e-9)
    assert silo.enclosed_volume() == pytest.approx(exact, rel=2e-3)


def test_wall_areas_match_formulas(silo):
    hh = 0.085
    slant = math.hypot(hh, 0.12 - 0.035)
    cone = math.pi * (0.12 + 0.035) * slant
    cyl = math.pi * D * (H - hh)
    # n-gon faces: perimeter factor (the cone's faces are trapezoids of the n-gon frustum,
    # slant height of the faces a bit shorter than the circle's: use a loose tolerance)
    assert silo.area("cylinder") == pytest.approx(cyl * perimeter_factor(N), rel=1e-9)
    assert silo.area("hopper") == pytest.approx(cone, rel=2e-3)
    assert silo.area("outlet_lid") == pytest.approx(math.pi * 0.035 ** 2 * polygon_factor(N), rel=1e-9)
    assert silo.area("top_lid") == pytest.approx(math.pi * 0.12 ** 2 * polygon_factor(N), rel=1e-9)


def test_outlet_size(silo):
    v = silo.vertices[silo.faces[silo.groups["outlet_lid"]]].reshape(-1, 3)
    assert np.allclose(v[:, 2], 0.0)
    assert np.hypot(v[:, 0], v[:, 1]).max() == pytest.approx(DO / 2, rel=1e-12)
    # the wall's lowest ring is the outlet rim
    w = silo.vertices[silo.faces[silo.groups["wall"]]].reshape(-1, 3)
    low = w[np.isclose(w[:, 2], 0.0)]
    assert np.allclose(np.hypot(low[:, 0], low[:, 1]), DO / 2)


def test_normals_point_inwards(silo):
    n, c = silo.normals(), silo.centroids()
    wall = silo.groups["wall"]
    radial = np.einsum("ij,ij->i", n[wall, :2], c[wall, :2])
    assert np.all(radial < 0)                               # towards the axis
    hop = silo.groups["hopper"]
    assert np.all(n[hop, 2] > 0)                            # cone faces look up and in
    assert np.allclose(n[hop, 2], math.cos(math.radians(ANGLE)), atol=0.01)
    assert np.allclose(n[silo.groups["cylinder"], 2], 0.0, atol=1e-12)
    assert np.all(n[silo.groups["outlet_lid"], 2] > 0.999)
    assert np.all(n[silo.groups["top_lid"], 2] < -0.999)
    # the same test must fail for a flipped mesh
    assert np.all(np.einsum("ij,ij->i", silo.flipped().normals()[wall, :2], c[wall, :2]) > 0)


def test_six_bands_cover_their_heights_exactly(silo):
    bands = [f"wall_band_{k}" for k in range(6)]
    assert all(b in silo.groups for b in bands) and "wall_band_6" not in silo.groups
    for k, b in enumerate(bands):
        z = silo.vertices[silo.faces[silo.groups[b]]][:, :, 2]
        assert z.min() == pytest.approx(EDGES[k], abs=1e-12)
        assert z.max() == pytest.approx(EDGES[k + 1], abs=1e-12)
        # area = lateral area of the polygonal wall between the edges
        lo, hi = EDGES[k], EDGES[k + 1]
        exact = 0.0
        for za, zb in ((lo, min(hi, 0.085)), (max(lo, 0.085), hi)):
            if zb > za:
                ra, rb = silo_radius_at([za, zb], D, DO, ANGLE)
                exact += math.pi * (ra + rb) * math.hypot(zb - za, rb - ra)
        assert silo.area(b) == pytest.approx(exact, rel=2e-3)
    # bands are disjoint; band 1 (60-100 mm) contains the cone/cylinder transition
    all_idx = np.concatenate([silo.groups[b] for b in bands])
    assert len(all_idx) == len(np.unique(all_idx))
    assert np.intersect1d(silo.groups["wall_band_1"], silo.groups["hopper"]).size > 0
    assert np.intersect1d(silo.groups["wall_band_1"], silo.groups["cylinder"]).size > 0


def test_disc_and_annulus():
    d = disc(0.1, 0.3, "lid", n_segments=64, normal_up=False)
    assert d.area() == pytest.approx(math.pi * 0.01 * polygon_factor(64), rel=1e-12)
    assert np.all(d.normals()[:, 2] < -0.999)
    a = disc(0.1, 0.0, "ring", inner_radius=0.04, n_segments=64)
    assert a.area() == pytest.approx(math.pi * (0.01 - 0.0016) * polygon_factor(64), rel=1e-12)
    assert np.all(a.normals()[:, 2] > 0.999)
    with pytest.raises(ValueError, match="inner_radius"):
        disc(0.1, 0.0, "x", inner_radius=0.1)


TUBE = dict(hole_size=0.025, hole_rows=5, hole_columns=4, first_row_z=0.10, row_spacing=0.08)


def test_tube_square_holes():
    dt, zb, zt = 0.05, 0.04, H
    t = holed_tube(dt, zb, zt, **TUBE, n_segments=24)
    full = holed_tube(dt, zb, zt, **dict(TUBE, hole_rows=0), n_segments=24)
    n_holes = 5 * 4
    # solid tube: lateral area of the 24-gon prism (with the hole-edge grid lines inserted
    # the polygon has more vertices: between the 24-gon and the circle)
    assert math.pi * dt * (zt - zb) * perimeter_factor(24) <= full.area() <= math.pi * dt * (zt - zb)
    hole = (full.area() - t.area()) / n_holes
    s = TUBE["hole_size"]
    assert tube_hole_chord(dt, s) * s - 1e-12 <= hole <= s * s + 1e-12
    assert hole == pytest.approx(s * s, rel=0.03)
    # holes: no face centre inside a hole window
    c = t.centroids()
    th = np.arctan2(c[:, 1], c[:, 0])
    for zc in 0.10 + 0.08 * np.arange(5):
        for col in range(4):
            dth = np.abs((th - col * math.pi / 2 + math.pi) % (2 * math.pi) - math.pi)
            inside = (np.abs(c[:, 2] - zc) < s / 2) & (dth * dt / 2 < s / 2 * 0.999)
            assert not inside.any()
    # outward normals (into the annulus)
    assert np.all(np.einsum("ij,ij->i", t.normals()[:, :2], c[:, :2]) > 0)


def test_tube_inside_silo_with_clearance():
    p = params_for_level("soybean_silo", "full", {"tube": True})
    t = holed_tube(p.tube_diameter_m, p.tube_outlet_clearance_m, p.silo_height_m,
                   hole_size=p.tube_hole_size_m, hole_rows=p.tube_hole_rows,
                   hole_columns=p.tube_hole_columns, first_row_z=p.tube_first_row_m,
                   row_spacing=p.tube_row_spacing_m)
    v = t.vertices[np.unique(t.faces)]
    rho = np.hypot(v[:, 0], v[:, 1])
    wall = silo_radius_at(v[:, 2], p.silo_diameter_m, p.outlet_diameter_m, p.hopper_angle_deg)
    assert np.all(rho < wall - p.clump_size_m)                  # room for grains everywhere
    assert v[:, 2].min() == pytest.approx(p.tube_outlet_clearance_m)
    assert v[:, 2].max() == pytest.approx(p.silo_height_m)
    assert np.all(point_in_silo(v, p.silo_diameter_m, p.silo_height_m + 1e-9, p.outlet_diameter_m,
                                p.hopper_angle_deg, margin=0.0))
    # the tube does not reach into the outlet: gap to the cone wall at its bottom end
    r_cone = silo_radius_at(p.tube_outlet_clearance_m, p.silo_diameter_m, p.outlet_diameter_m, p.hopper_angle_deg)
    assert r_cone - p.tube_diameter_m / 2 == pytest.approx(0.05, abs=1e-12)


def test_tube_bad_layouts():
    with pytest.raises(ValueError, match="first_row_z"):
        holed_tube(0.05, 0.04, 0.52, **dict(TUBE, first_row_z=0.05))
    with pytest.raises(ValueError, match="hole_rows"):
        holed_tube(0.05, 0.04, 0.52, **dict(TUBE, hole_rows=7))
    with pytest.raises(ValueError, match="row_spacing"):
        holed_tube(0.05, 0.04, 0.52, **dict(TUBE, row_spacing=0.02))
    with pytest.raises(ValueError, match="hole_size"):
        holed_tube(0.05, 0.04, 0.52, **dict(TUBE, hole_size=0.04, first_row_z=0.12))


def test_bad_silo_input():
    with pytest.raises(ValueError, match="outlet_diameter"):
        conical_silo(0.24, 0.52, 0.24)
    with pytest.raises(ValueError, match="height"):
        conical_silo(0.24, 0.05, 0.07)
    with pytest.raises(ValueError, match="diameter"):
        conical_silo(float("nan"), 0.52, 0.07)
    with pytest.raises(ValueError, match="band_edges"):
        parse_band_edges("60,20")
    with pytest.raises(ValueError, match="band_edges"):
        conical_silo(0.24, 0.52, 0.07, band_edges=[0.0, 0.6])


def test_point_in_silo_margins():
    pts = np.array([[0, 0, 0.2], [0.119, 0, 0.2], [0.0, 0.0, 0.6], [0.05, 0, 0.01], [0.04, 0, 0.02]])
    m = point_in_silo(pts, D, H, DO, ANGLE, margin=0.005)
    # (0.04, 0, 0.02): cone radius 0.055 m there, margin 0.005 / sin 45° = 0.0071 m -> inside
    assert m.tolist() == [True, False, False, False, True]
    assert isinstance(Mesh.empty(), Mesh)


def test_random_rotations_are_rotations():
    R = random_rotations(200, np.random.default_rng(0))
    assert np.allclose(np.einsum("nij,nkj->nik", R, R), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(R), 1.0)
    # uniform on SO(3): the rotated z axis has mean ~ 0
    assert np.abs(R[:, :, 2].mean(0)).max() < 0.15


# ---------------------------------------------------------------------------------------------
# symmetry sectors: a quarter or a half of the silo between mirror planes
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("sector", [90.0, 180.0])
def test_sector_clip_keeps_the_share_of_every_group(silo, sector):
    tube = holed_tube(0.05, 0.04, H, hole_size=0.025, hole_rows=5, hole_columns=4, first_row_z=0.1,
                      row_spacing=0.08)
    share = sector / 360.0
    for mesh in (silo + disc(0.5 * DO, 0.0, "outlet_lid", n_segments=N), tube):
        part = clip_to_sector(mesh, sector)
        for g in mesh.groups:
            assert part.area(g) == pytest.approx(share * mesh.area(g), rel=1e-9), g
        # every kept face lies in the sector, none is cut
        assert np.all(in_sector(part.vertices[np.unique(part.faces)], sector, margin=-1e-12))
    # every band keeps faces (its share of the area is checked above)
    part = clip_to_sector(silo, sector)
    assert all(len(part.groups[g]) for g in silo.groups)
    assert clip_to_sector(silo, 360.0) is silo
    # a mesh without vertices on the mirror planes (a 10-gon has none at 90 deg) is refused
    with pytest.raises(ValueError, match="across the mirror planes"):
        clip_to_sector(conical_silo(D, H, DO, ANGLE, n_segments=10), 90.0)


def test_mirror_planes_bound_the_sector():
    for sector in (90.0, 180.0):
        m = mirror_planes(sector, 0.13, -0.05, 0.6)
        assert m.area() == pytest.approx(2 * 0.13 * 0.65)
        n, c = m.normals(), m.centroids()
        # normals point into the sector: a point just inside, seen from each face, is in front
        inside = np.array([[0.05, 0.05, 0.2]]) if sector == 90.0 else np.array([[-0.05, 0.05, 0.2]])
        assert np.all(np.einsum("ij,ij->i", inside - c, n) > 0)
        assert in_sector(inside, sector).all()
    assert len(mirror_planes(360.0, 0.13, 0.0, 1.0).faces) == 0
    pts = np.array([[0.01, 0.01, 0.0], [-0.01, 0.01, 0.0], [0.01, -0.01, 0.0], [0.01, 0.004, 0.0]])
    assert in_sector(pts, 90.0).tolist() == [True, False, False, True]
    assert in_sector(pts, 90.0, margin=0.005).tolist() == [True, False, False, False]
    assert in_sector(pts, 180.0).tolist() == [True, True, False, True]
    assert in_sector(pts, 360.0).all()
    with pytest.raises(ValueError, match="sector_deg"):
        in_sector(pts, 45.0)
    with pytest.raises(ValueError, match="sector_deg"):
        clip_to_sector(Mesh.empty(), 120.0)




# ---- the wall's pressure rings ---------------------------------------------------------------
def test_ring_edges_are_anchored_at_the_transition():
    e = ring_edges(H, 0.085, 0.01)
    assert e[0] == 0.0 and e[-1] == H
    assert np.any(np.isclose(e, 0.085, atol=1e-15))                 # one edge exactly on the transition
    inner = e[1:-1]
    assert np.allclose((inner - 0.085) / 0.01, np.round((inner - 0.085) / 0.01), atol=1e-9)   # on the grid
    assert np.all(np.diff(e) <= 0.01 + 1e-12)
    assert np.diff(e)[0] == pytest.approx(0.005) and np.diff(e)[-1] == pytest.approx(0.005)  # 0-5, 515-520 mm
    assert ring_edges(H, 0.085, 0.02, top=0.4)[-1] == 0.4
    for bad in (dict(ring_height=0.0), dict(ring_height=-0.01), dict(top=0.6), dict(top=0.0)):
        kw = dict(height=H, transition=0.085, ring_height=0.01)
        kw.update(bad)
        with pytest.raises(ValueError, match=next(iter(bad))):
            ring_edges(**kw)


def test_ring_groups_tile_the_wall_below_their_top():
    e = ring_edges(H, 0.085, 0.01, top=0.45)
    m = conical_silo(D, H, DO, ANGLE, band_edges=EDGES, ring_edges=e, n_segments=N)
    got = mesh_ring_edges(m)
    # the rows' edges: the ring grid and the band edges (60 and 100 mm split a 10 mm ring each)
    assert np.allclose(got, np.unique(np.r_[e, EDGES[EDGES < 0.45]]), atol=1e-12)
    rings = [m.groups[f"wall_ring_{k}"] for k in range(len(got) - 1)]
    allr = np.concatenate(rings)
    assert len(allr) == len(np.unique(allr))                         # disjoint
    below = m.faces_where(np.isin(np.arange(len(m.faces)), allr))
    zmax = m.vertices[m.faces[allr]][:, :, 2].max()
    assert zmax == pytest.approx(0.45)                               # nothing above the rings' top
    # their areas: the wall between 0 and 0.45 m (n-gon: the perimeter factor on the cylinder)
    exact = wall_area_between(0.0, 0.45, D, DO, ANGLE)
    assert below.area() == pytest.approx(exact, rel=2e-3)
    # every band is a sum of whole rings
    for k in range(len(EDGES) - 1):
        band = set(m.groups[f"wall_band_{k}"].tolist())
        members = [r for r in rings if set(r.tolist()) <= band]
        assert sum(len(r) for r in members) == len(band)


def test_wall_area_between_matches_the_frustum_and_cylinder_formulas():
    slant = math.hypot(0.085, 0.12 - 0.035)
    assert wall_area_between(0.0, 0.085, D, DO, ANGLE) == pytest.approx(math.pi * (0.12 + 0.035) * slant, rel=1e-12)
    assert wall_area_between(0.1, 0.3, D, DO, ANGLE) == pytest.approx(math.pi * D * 0.2, rel=1e-12)
    # across the transition: the two parts add up; reversed or empty intervals give 0
    assert wall_area_between(0.05, 0.1, D, DO, ANGLE) == pytest.approx(
        wall_area_between(0.05, 0.085, D, DO, ANGLE) + wall_area_between(0.085, 0.1, D, DO, ANGLE), rel=1e-12)
    assert wall_area_between(0.2, 0.1, D, DO, ANGLE) == 0.0
    assert np.allclose(wall_area_between([0.0, 0.1], [0.085, 0.3], D, DO, ANGLE),
                       [math.pi * 0.155 * slant, math.pi * D * 0.2])
