"""Tests of silolib.pouring (no YADE): the inlet column of seed 001's central pour, the
random placement of soybean clumps in it, and the overlap bound of a pour's impact."""
import math

import numpy as np
import pytest

from silolib.params import params_for_level
from silolib.params.soybean_silo import INLET_FILL_FRACTION, INLET_FILL_FRACTION_SECTOR
from silolib.particles import bounding_radius, soybean_clump
from silolib.pouring import free_fall_speed, hertz_impact_overlap, inlet_column_height, place_clumps_in_column


@pytest.fixture(scope="module")
def clump_s3():
    return soybean_clump(6.8e-3 * 3, 7.0e-3 * 3, 5.8e-3 * 3, n_samples=100_000)


def member_distances(members):
    """All pairwise distances between the member spheres of different clumps."""
    m = np.asarray(members).reshape(len(members), -1, 3)
    k = m.shape[1]
    flat = m.reshape(-1, 3)
    d = np.linalg.norm(flat[:, None, :] - flat[None, :, :], axis=2)
    owner = np.repeat(np.arange(len(m)), k)
    return d[owner[:, None] != owner[None, :]]


def test_free_fall_and_column_height():
    assert free_fall_speed(0.25) == pytest.approx(math.sqrt(2 * 9.81 * 0.25))
    assert free_fall_speed(0.0) == 0.0
    # a batch entering at v falls v T + g T^2 / 2 in one period; plus one clump
    assert inlet_column_height(2.0, 0.02, 0.021) == pytest.approx(0.04 + 0.5 * 9.81 * 4e-4 + 0.021)
    with pytest.raises(ValueError, match="drop_height"):
        free_fall_speed(-1.0)
    with pytest.raises(ValueError, match="period"):
        inlet_column_height(2.0, 0.0, 0.02)


def test_inlet_placement_no_overlap_inside_column(clump_s3):
    tpl, r = clump_s3, float(clump_s3.radii[0])
    R_in, z0, z1, gap = 0.065, 0.58, 0.647, 0.05 * r
    c, rot, mem = place_clumps_in_column(300, R_in, z0, z1, tpl.relative_positions, r,
                                         np.random.default_rng(3), gap=gap)
    assert 0 < len(c) < 300                                   # the column fills up before 300
    assert mem.shape == (len(c), 4, 3) and rot.shape == (len(c), 3, 3)
    # members = centre + R offset; every member sphere wholly inside the column
    assert np.allclose(mem, c[:, None, :] + np.einsum("nij,kj->nki", rot, tpl.relative_positions))
    assert np.all(np.hypot(mem[..., 0], mem[..., 1]) + r <= R_in + 1e-12)
    assert np.all(mem[..., 2] - r >= z0 - 1e-12) and np.all(mem[..., 2] + r <= z1 + 1e-12)
    # no two member spheres of different clumps overlap (clearance gap)
    assert member_distances(mem).min() >= 2 * r + gap - 1e-12
    # the solid fraction a saturated column reaches is at least the one the parameter check assumes
    phi = len(c) * tpl.volume_m3 / (math.pi * R_in ** 2 * (z1 - z0))
    assert INLET_FILL_FRACTION <= phi < 0.4


def test_inlet_placement_avoids_obstacles_and_is_reproducible(clump_s3):
    tpl, r = clump_s3, float(clump_s3.radii[0])
    args = (40, 0.065, 0.58, 0.647, tpl.relative_positions, r)
    _, _, prev = place_clumps_in_column(*args, np.random.default_rng(1))
    prev = prev - np.array([0.0, 0.0, 0.04])                 # the previous batch, fallen 40 mm
    obs = np.c_[prev.reshape(-1, 3), np.full(prev.size // 3, r)]
    c, _, mem = place_clumps_in_column(*args, np.random.default_rng(2), obstacles=obs, gap=0.0)
    assert len(c) > 0
    d = np.linalg.norm(mem.reshape(-1, 3)[:, None, :] - obs[None, :, :3], axis=2)
    assert d.min() >= 2 * r - 1e-12
    c2, _, _ = place_clumps_in_column(*args, np.random.default_rng(2), obstacles=obs, gap=0.0)
    assert np.array_equal(c, c2)
    # a column taken up by an obstacle sphere larger than it admits nothing
    big = np.array([[0.0, 0.0, 0.61, 0.2]])
    assert len(place_clumps_in_column(*args, np.random.default_rng(2), obstacles=big)[0]) == 0
    assert len(place_clumps_in_column(0, *args[1:], np.random.default_rng(2))[0]) == 0


def test_tube_bore_passes_few_clumps(clump_s3):
    """Tubular filling at s = 3: the 50 mm bore holds a clump (bounding radius 10.5 mm) but
    a batch column takes only a handful: the bore's capacity is ~1 kg/s (params)."""
    tpl, r = clump_s3, float(clump_s3.radii[0])
    assert bounding_radius(tpl) == pytest.approx(0.5 * 7.0e-3 * 3, rel=1e-9)
    c, _, mem = place_clumps_in_column(50, 0.0246, 0.58, 0.647, tpl.relative_positions, r,
                                       np.random.default_rng(5))
    assert 1 <= len(c) <= 12
    assert np.all(np.hypot(mem[..., 0], mem[..., 1]) + r <= 0.0246 + 1e-12)
    with pytest.raises(ValueError, match="radius"):
        place_clumps_in_column(5, 0.01, 0.58, 0.647, tpl.relative_positions, r, np.random.default_rng(5))
    p = params_for_level("soybean_silo", "quick", {"tube": True, "pour_into_tube": True, "sector_deg": 360,
                                                   "pour_mass_rate_kg_s": 1.0})
    assert p.pour_inlet_radius_used_m() < p.tube_diameter_m / 2
    assert 0.8 < p.pour_capacity_kg_s() < 1.3
    with pytest.raises(ValueError, match="pour_mass_rate_kg_s"):
        params_for_level("soybean_silo", "quick", {"tube": True, "pour_into_tube": True})


def test_hertz_impact_overlap_against_integration():
    """Undamped Hertz impact m x'' = -4/3 E* sqrt(R*) x^1.5 from speed v: largest overlap."""
    m, R, E, v = 2.4e-3, 4.35e-3, 1.39e6, 4.0
    k = 4.0 / 3.0 * E * math.sqrt(R)
    x, u, dt = 0.0, v, 1e-7
    while u > 0:
        u -= k * x ** 1.5 / m * dt
        x += u * dt
    assert hertz_impact_overlap(v, m, R, E) == pytest.approx(x, rel=1e-3)
    assert hertz_impact_overlap(0.0, m, R, E) == 0.0


def test_inlet_placement_in_a_quarter_column(clump_s3):
    tpl, r = clump_s3, float(clump_s3.radii[0])
    R_in, z0, z1, gap = 0.065, 0.58, 0.647, 0.05 * r
    c, _, mem = place_clumps_in_column(300, R_in, z0, z1, tpl.relative_positions, r,
                                       np.random.default_rng(3), gap=gap, sector_deg=90.0)
    assert 0 < len(c) < 300
    # every member sphere in the quarter column, gap clear of both mirror planes
    assert np.all(mem[..., 0] >= r + gap - 1e-12) and np.all(mem[..., 1] >= r + gap - 1e-12)
    assert np.all(np.hypot(mem[..., 0], mem[..., 1]) + r <= R_in + 1e-12)
    assert member_distances(mem).min() >= 2 * r + gap - 1e-12
    # a saturated quarter column still reaches the solid fraction the parameter check assumes
    phi = len(c) * tpl.volume_m3 / (0.25 * math.pi * R_in ** 2 * (z1 - z0))
    assert INLET_FILL_FRACTION_SECTOR <= phi < 0.4
