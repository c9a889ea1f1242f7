"""Parameters of seed 001's conical soybean silo (001_6967025af02fcafe.txt), with and
without a central decompression tube.

Silo (seed §3.1): inner diameter 240 mm, height 520 mm (read as the total height from
the outlet plane to the rim), 45° cone to a 70 mm outlet, perspex walls; 13.7 kg of
soybeans.  Grains (§3.2, Table 1): 4-sphere clumps of 6.8 × 7.0 × 5.8 mm, Hertz-Mindlin,
ρ = 1200 kg/m³, ν = 0.25, G = 1.04 MPa, e = 0.4 (grain–grain) / 0.48 (grain–wall),
μ = 0.57 / 0.32, rolling friction μ_r = 0.01.

The seed gives no dimensions of the decompression tube.  Our reading of its Figs. 1, 5
and 11 (a central pipe reaching from just above the outlet to the silo top, fed from
the top, grains leaving it through square side holes): outer diameter 50 mm, bottom
end 40 mm above the outlet plane, 4 columns × 5 rows of 25 mm square holes, rows at
100, 180, …, 420 mm.  These are fields below, so they can be varied.

Symmetry sector: ``sector_deg`` = 90 (or 180) simulates one quarter (half) of the
axisymmetric silo between two frictionless planes through the axis (mirror planes:
no shear traction, no flow across them), with the same fraction of the grains and of
the pour rate; ``grain_mass_kg`` and ``pour_mass_rate_kg_s`` stay those of the whole
silo, and masses and flow rates are reported for the whole silo.  The error this
costs against the whole silo is measured in docs/soybean_silo.md.

Coarse-graining: ``coarse_grain_factor`` s scales the clump (all lengths × s) at fixed
material, so the grain count falls as s⁻³ at fixed total mass; see docs/soybean_silo.md
for the error this costs.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from silolib.constants import GRAVITY
from silolib.geometry.cylinder import SECTORS_DEG

from .base import ScenarioParams, param

SOLID_FRACTION_ESTIMATE = 0.60   # settled packing of near-spherical clumps (fit check only)
INLET_FILL_FRACTION = 0.20       # solid fraction the random placement reaches in a refilled inlet column
                                 # (tests/test_pouring.py measures 0.2-0.25 at s = 1 and 3)
INLET_FILL_FRACTION_SECTOR = 0.18   # the same in a sector's column, which keeps its clumps off the
                                    # mirror planes (measured 0.196 at s = 3, 0.247 at s = 2.5)
POUR_GAP_FRACTION = 0.05         # clearance between placed member spheres / member radius
CLUMP_VOLUME_OVER_BOX = 0.5318   # union volume / (a b c) of the 4-sphere soybean clump (MC, 6.8x7.0x5.8 mm)
DEFAULT_BAND_EDGES_MM = "20,60,100,160,240,320,400"   # 6 bands, centres 40, 80, 130, 200, 280, 360 mm
#: the paper's tube in grain sizes (our reading: 50 mm bore, 25 mm holes; the seed's grain is 7.0 mm
#: long): a tube passes the grains as the paper's does when it has no fewer grain sizes than these
PAPER_TUBE_BORE_OVER_GRAIN = 0.05 / 7.0e-3     # 7.1
PAPER_TUBE_HOLE_OVER_GRAIN = 0.025 / 7.0e-3    # 3.6
MIN_TUBE_BORE_OVER_GRAIN = 2.0                 # below 2 grain sizes the bore jams at once: refused
REST_KE_PER_GRAIN_J = 1e-7                     # at rest (defaults; docs/soybean_silo.md, "A static state at rest")
REST_MAX_SPEED_M_S = 0.02


@dataclass(frozen=True)
class SoybeanSiloParams(ScenarioParams):
    scenario = "soybean_silo"

    # --- silo (seed 001, §3.1) -----------------------------------------------------------
    silo_diameter_m: float = param(0.24, "m", "inner diameter of the cylinder", gt=0)
    silo_height_m: float = param(0.52, "m", "total height, outlet plane to rim", gt=0)
    outlet_diameter_m: float = param(0.07, "m", "outlet diameter", gt=0)
    hopper_angle_deg: float = param(45.0, "deg", "cone wall angle from the horizontal", gt=0, lt=90)
    pressure_band_edges_mm: str = param(DEFAULT_BAND_EDGES_MM, "mm",
                                        "edges of the wall-pressure height bands (comma-separated, from the outlet plane)")
    pressure_ring_height_m: float = param(0.01, "m", "height of the wall's pressure rings, counted up and down from "
                                          "the cone/cylinder transition (one ring edge lies on it; the band edges "
                                          "split rings too): the wall force is recorded per ring, bands are sums",
                                          gt=0, le=0.02)
    pressure_ring_top_m: float = param(0.52, "m", "height up to which the wall is split into pressure rings "
                                       "(must cover the bed)", gt=0)
    sector_deg: float = param(360.0, "deg", "simulated sector of the axisymmetric silo: 360 (whole), 180 "
                              "or 90 between frictionless mirror planes through the axis",
                              choices=SECTORS_DEG, legacy_value=360.0)
    # --- decompression tube (our choice; the seed gives no dimensions) -------------------
    tube: bool = param(False, "", "central decompression tube present")
    tube_diameter_m: float = param(0.05, "m", "tube diameter (thin wall)", gt=0)
    tube_outlet_clearance_m: float = param(0.04, "m", "height of the tube's open bottom end above the outlet plane", gt=0)
    tube_hole_size_m: float = param(0.025, "m", "side of the square holes", gt=0)
    tube_hole_rows: int = param(5, "1", "rows of holes", ge=0)
    tube_hole_columns: int = param(4, "1", "holes per row, equally spaced in angle", ge=0)
    tube_first_row_m: float = param(0.10, "m", "height of the lowest hole row's centre", gt=0)
    tube_row_spacing_m: float = param(0.08, "m", "vertical distance between hole rows", gt=0)
    # --- grains (seed 001, §3.2 and Table 1) ---------------------------------------------
    grain_length_m: float = param(6.8e-3, "m", "clump length a (before coarse-graining)", gt=0)
    grain_width_m: float = param(7.0e-3, "m", "clump width b", gt=0)
    grain_thickness_m: float = param(5.8e-3, "m", "clump thickness c (= member sphere diameter)", gt=0)
    coarse_grain_factor: float = param(1.0, "1", "clump size multiplier s (grain count ~ s^-3)", ge=1.0, le=5.0)
    grain_mass_kg: float = param(13.7, "kg", "total mass of grains filled in (whole silo; a sector holds "
                                 "its share)", gt=0)
    density_kg_m3: float = param(1200.0, "kg/m^3", "particle density", gt=0)
    poisson: float = param(0.25, "1", "Poisson's ratio", gt=-1, lt=0.5)
    shear_modulus_Pa: float = param(1.04e6, "Pa", "shear modulus G", gt=0)
    restitution_grain: float = param(0.4, "1", "grain-grain restitution", gt=0, le=1)
    restitution_wall: float = param(0.48, "1", "grain-wall restitution", gt=0, le=1)
    friction_grain: float = param(0.57, "1", "grain-grain sliding friction", ge=0)
    friction_wall: float = param(0.32, "1", "grain-wall sliding friction", ge=0)
    rolling_friction: float = param(0.01, "1", "rolling friction mu_r (YADE Mindlin eta: |M| <= eta R Fn)", ge=0)
    rolling_stiffness_overlap: float = param(0.005, "1", "overlap/radius at which the Hertz kn sets kr = 2.25 mu_r^2 kn R^2", gt=0, lt=0.1)
    wall_young_Pa: float = param(0.0, "Pa", "wall Young's modulus (0 = the grain's, see docs: YADE averages G)", ge=0)
    # --- filling ------------------------------------------------------------------------
    fill_mode: str = param("pour", "", "pour: clumps poured through a central inlet at a set mass rate "
                           "(seed 3.3: filled through the central orifice); lattice: a heap-shaped loose "
                           "lattice dropped at once", choices=("pour", "lattice"))
    pour_mass_rate_kg_s: float = param(1.0, "kg/s", "mass rate of the central pour (the seed gives none)", gt=0)
    pour_inlet_radius_m: float = param(0.065, "m", "radius of the inlet column on the axis (no tube, or "
                                       "pour_into_tube False)", gt=0)
    pour_drop_height_m: float = param(0.25, "m", "free fall above the inlet: clumps enter it at sqrt(2 g h)", ge=0)
    pour_inlet_clearance_m: float = param(0.06, "m", "height of the inlet column's bottom above the silo rim", gt=0)
    pour_into_tube: bool = param(True, "", "with the tube: pour into the tube's bore through a feed pipe "
                                 "above the rim (tubular filling, seed 3.3); False: the inlet column of "
                                 "pour_inlet_radius_m above the tube (the stream falls into and around it)")
    pour_batch_period_s: float = param(0.02, "s", "time between two pour batches (the inlet column is "
                                       "refilled every period)", gt=0, le=0.2)
    repose_angle_deg: float = param(25.0, "deg", "lattice fill: heap angle shaped on top of the lattice", ge=0, lt=60)
    # --- the static state before the opening: at rest ---------------------------------------
    rest_ke_per_grain_J: float = param(REST_KE_PER_GRAIN_J, "J", "at rest: mean kinetic energy per grain below this",
                                       gt=0)
    rest_max_speed_m_s: float = param(REST_MAX_SPEED_M_S, "m/s", "at rest: the fastest grain's speed below this", gt=0)
    rest_hold_s: float = param(0.2, "s", "the bed is at rest once both criteria have held this long without a break "
                               "(the settle then ends and the static window starts)", gt=0)
    # --- numerics -------------------------------------------------------------------------
    timestep_fraction: float = param(0.25, "1", "largest time step / Rayleigh step of the member sphere", gt=0, le=1)
    timestep_safety: float = param(0.5, "1", "time step / critical step sqrt(m/k) of the actual contact stiffnesses "
                                   "(YADE GlobalStiffnessTimeStepper, below the timestep_fraction cap)", gt=0, le=1,
                                   legacy_value=0.5)
    verlet_distance_over_radius: float = param(0.1, "1", "collider's Verlet distance (bounding-box margin) / member "
                                               "radius", gt=0, le=1, legacy_value=0.1)
    seed: int = param(1, "", "random seed of positions and orientations", ge=0)

    # ---- derived ---------------------------------------------------------------------------
    @property
    def hopper_height_m(self) -> float:
        return 0.5 * (self.silo_diameter_m - self.outlet_diameter_m) * math.tan(math.radians(self.hopper_angle_deg))

    @property
    def clump_dims_m(self) -> tuple:
        s = self.coarse_grain_factor
        return (self.grain_length_m * s, self.grain_width_m * s, self.grain_thickness_m * s)

    @property
    def clump_size_m(self) -> float:
        """Largest clump dimension [m] (after coarse-graining)."""
        return max(self.clump_dims_m)

    def clump_volume_estimate_m3(self) -> float:
        a, b, c = self.clump_dims_m
        return CLUMP_VOLUME_OVER_BOX * a * b * c

    @property
    def sector_fraction(self) -> float:
        """Share of the whole silo that is simulated: sector_deg / 360."""
        return self.sector_deg / 360.0

    def estimated_grain_count(self) -> int:
        """Clumps in the whole silo."""
        return int(round(self.grain_mass_kg / (self.density_kg_m3 * self.clump_volume_estimate_m3())))

    def estimated_simulated_grain_count(self) -> int:
        """Clumps in the simulated sector."""
        return int(round(self.sector_fraction * self.estimated_grain_count()))

    def silo_volume_m3(self) -> float:
        r0, r1, hh = 0.5 * self.outlet_diameter_m, 0.5 * self.silo_diameter_m, self.hopper_height_m
        return math.pi * hh / 3 * (r0 * r0 + r0 * r1 + r1 * r1) + math.pi * r1 * r1 * (self.silo_height_m - hh)

    @property
    def pour_speed_m_s(self) -> float:
        """Downward speed [m/s] of the clumps entering the inlet: free fall from pour_drop_height_m."""
        return math.sqrt(2.0 * GRAVITY * self.pour_drop_height_m)

    @property
    def tubular_filling(self) -> bool:
        return bool(self.tube and self.pour_into_tube)

    def pour_inlet_radius_used_m(self) -> float:
        """Radius [m] of the inlet column the clumps are placed in: the tube's bore (less
        a clearance) for tubular filling, else pour_inlet_radius_m."""
        if self.tubular_filling:
            return 0.5 * self.tube_diameter_m - POUR_GAP_FRACTION * 0.5 * self.grain_thickness_m * self.coarse_grain_factor
        return self.pour_inlet_radius_m

    def pour_capacity_kg_s(self) -> float:
        """Mass rate [kg/s] the inlet column can take: INLET_FILL_FRACTION · ρ · π r² ·
        (v0 + g T / 2), the column refilled every pour_batch_period_s T (whole-silo
        equivalent: a sector's column takes its share, at INLET_FILL_FRACTION_SECTOR)."""
        r = self.pour_inlet_radius_used_m()
        phi = INLET_FILL_FRACTION if self.sector_deg == 360.0 else INLET_FILL_FRACTION_SECTOR
        return phi * self.density_kg_m3 * math.pi * r * r * \
            (self.pour_speed_m_s + 0.5 * GRAVITY * self.pour_batch_period_s)

    def band_edges_m(self):
        from silolib.geometry.cylinder import parse_band_edges
        return parse_band_edges(self.pressure_band_edges_mm)

    def ring_edges_m(self):
        """Edges [m] of the wall's pressure rings as the mesh has them: every
        ``pressure_ring_height_m`` from the transition, and the band edges."""
        from silolib.geometry.cylinder import ring_edges
        grid = ring_edges(self.silo_height_m, self.hopper_height_m, self.pressure_ring_height_m,
                          top=self.pressure_ring_top_m)
        bands = self.band_edges_m()
        edges = np.unique(np.r_[grid, bands[bands < grid[-1]]])
        return edges[np.r_[True, np.diff(edges) > 1e-12]]

    def estimated_bed_top_m(self) -> float:
        """Height [m] of the flat bed surface that holds grain_mass_kg at the settled solid
        fraction SOLID_FRACTION_ESTIMATE (a fit check, not a measurement)."""
        from silolib.geometry.cylinder import silo_volume_below
        vol = self.grain_mass_kg / (self.density_kg_m3 * SOLID_FRACTION_ESTIMATE)
        hh = self.hopper_height_m
        cone = silo_volume_below(hh, self.silo_diameter_m, self.outlet_diameter_m, self.hopper_angle_deg)
        if vol <= cone:   # bisection in the cone
            lo, hi = 0.0, hh
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                if silo_volume_below(mid, self.silo_diameter_m, self.outlet_diameter_m, self.hopper_angle_deg) < vol:
                    lo = mid
                else:
                    hi = mid
            return 0.5 * (lo + hi)
        return hh + (vol - cone) / (math.pi * 0.25 * self.silo_diameter_m ** 2)

    @property
    def tube_bore_over_grain(self) -> float:
        """Tube diameter / largest clump dimension [1] (the paper's: 7.1)."""
        return self.tube_diameter_m / self.clump_size_m

    @property
    def tube_hole_over_grain(self) -> float:
        """Hole side / largest clump dimension [1] (the paper's: 3.6)."""
        return self.tube_hole_size_m / self.clump_size_m

    def tube_passable(self, slack: float = 0.02) -> bool:
        """The tube has no fewer grain sizes across its bore and its holes than the paper's
        (within ``slack``, relative): its contents can flow as the paper's do."""
        return (self.tube_bore_over_grain >= (1 - slack) * PAPER_TUBE_BORE_OVER_GRAIN
                and self.tube_hole_over_grain >= (1 - slack) * PAPER_TUBE_HOLE_OVER_GRAIN)

    # ---- cross-checks --------------------------------------------------------------------
    def check_consistency(self):
        if self.outlet_diameter_m >= self.silo_diameter_m:
            raise ValueError(f"outlet_diameter_m: {self.outlet_diameter_m} m must be smaller than "
                             f"silo_diameter_m {self.silo_diameter_m} m")
        if self.silo_height_m <= self.hopper_height_m:
            raise ValueError(f"silo_height_m: {self.silo_height_m} m must exceed the hopper height "
                             f"{self.hopper_height_m:.4g} m")
        if min(self.grain_length_m, self.grain_width_m) < self.grain_thickness_m:
            raise ValueError("grain_thickness_m: must not exceed grain_length_m and grain_width_m")
        try:
            edges = self.band_edges_m()
        except ValueError as e:
            raise ValueError(f"pressure_band_edges_mm: {e}") from None
        if edges[-1] > self.silo_height_m:
            raise ValueError(f"pressure_band_edges_mm: top edge {edges[-1]:.3f} m above silo_height_m "
                             f"{self.silo_height_m} m (a band edge outside the silo)")
        if self.pressure_ring_top_m > self.silo_height_m + 1e-12:
            raise ValueError(f"pressure_ring_top_m: {self.pressure_ring_top_m} m is above the rim "
                             f"(silo_height_m {self.silo_height_m} m)")
        if edges[-1] > self.pressure_ring_top_m + 1e-12:
            raise ValueError(f"pressure_band_edges_mm: top edge {edges[-1]:.3f} m above the rings' top "
                             f"pressure_ring_top_m {self.pressure_ring_top_m} m (bands are sums of rings)")
        d = self.clump_size_m
        if d >= 0.5 * self.outlet_diameter_m:
            raise ValueError(f"coarse_grain_factor: clump size {d:.4g} m is more than half the outlet "
                             f"(outlet_diameter_m {self.outlet_diameter_m} m); the outlet would clog")
        # grains fit: bulk volume at the settled solid fraction within the silo
        bulk = self.grain_mass_kg / (self.density_kg_m3 * SOLID_FRACTION_ESTIMATE)
        if bulk > self.silo_volume_m3():
            raise ValueError(f"grain_mass_kg: {self.grain_mass_kg} kg needs ≈{bulk * 1e3:.1f} L at solid "
                             f"fraction {SOLID_FRACTION_ESTIMATE}; the silo holds "
                             f"{self.silo_volume_m3() * 1e3:.1f} L")
        bed_top = self.estimated_bed_top_m()
        if self.pressure_ring_top_m < bed_top + d:
            raise ValueError(f"pressure_ring_top_m: the rings end at {self.pressure_ring_top_m:.4g} m, below the "
                             f"bed's estimated top {bed_top:.4g} m plus one clump ({d:.4g} m): they do not cover "
                             "the bed")
        if self.estimated_simulated_grain_count() < 20:
            raise ValueError(f"grain_mass_kg: only {self.estimated_simulated_grain_count()} clumps in the "
                             f"simulated {self.sector_deg:g} deg; need >= 20")
        if self.fill_mode == "pour":
            if self.pour_inlet_radius_m < 0.5 * d or self.pour_inlet_radius_m > 0.5 * self.silo_diameter_m - 0.5 * d:
                raise ValueError(f"pour_inlet_radius_m: {self.pour_inlet_radius_m} m must lie between half a clump "
                                 f"({0.5 * d:.4g} m) and the silo radius less half a clump")
            if self.pour_inlet_radius_used_m() < 0.5 * d:
                raise ValueError(f"pour_into_tube: the tube's bore ({self.tube_diameter_m} m) does not pass a clump "
                                 f"of {d:.4g} m")
            cap = self.pour_capacity_kg_s()
            if self.pour_mass_rate_kg_s > cap:
                raise ValueError(f"pour_mass_rate_kg_s: {self.pour_mass_rate_kg_s} kg/s exceeds what the inlet "
                                 f"column (radius {self.pour_inlet_radius_used_m():.4g} m, entry speed "
                                 f"{self.pour_speed_m_s:.3g} m/s) takes, ≈{cap:.3g} kg/s; raise "
                                 f"pour_drop_height_m or the inlet radius")
        if self.tube:
            # columns sit at 2 pi k / n: always symmetric about theta = 0 (and so for a half
            # silo); about theta = 90 deg only for an even n
            if self.sector_deg == 90.0 and self.tube_hole_columns % 2:
                raise ValueError(f"tube_hole_columns: {self.tube_hole_columns} hole columns are not symmetric "
                                 "about the mirror plane at 90 deg of a quarter sector (need an even number)")
            rt = 0.5 * self.tube_diameter_m
            if self.tube_diameter_m < MIN_TUBE_BORE_OVER_GRAIN * d:
                raise ValueError(f"tube_diameter_m: the bore {self.tube_diameter_m:.4g} m is smaller than "
                                 f"{MIN_TUBE_BORE_OVER_GRAIN:g} grain sizes ({MIN_TUBE_BORE_OVER_GRAIN:g} x "
                                 f"{d:.4g} m = {MIN_TUBE_BORE_OVER_GRAIN * d:.4g} m): it would jam at once")
            if self.tube_diameter_m >= self.silo_diameter_m - 2 * d:
                raise ValueError(f"tube_diameter_m: {self.tube_diameter_m} m leaves no room for grains "
                                 f"in a silo of {self.silo_diameter_m} m")
            zb = self.tube_outlet_clearance_m
            if zb >= self.silo_height_m:
                raise ValueError("tube_outlet_clearance_m: tube bottom above the silo top")
            r_cone = min(0.5 * self.outlet_diameter_m + zb / math.tan(math.radians(self.hopper_angle_deg)),
                         0.5 * self.silo_diameter_m)
            if r_cone - rt < d:
                raise ValueError(f"tube_outlet_clearance_m: at the tube bottom ({zb} m) the gap to the cone "
                                 f"wall is {r_cone - rt:.4g} m, less than one clump ({d:.4g} m)")
            if zb < d:
                raise ValueError(f"tube_outlet_clearance_m: {zb} m is less than one clump ({d:.4g} m)")
            if self.tube_hole_size_m <= d and self.tube_hole_rows * self.tube_hole_columns > 0:
                raise ValueError(f"tube_hole_size_m: {self.tube_hole_size_m} m holes do not pass a "
                                 f"clump of {d:.4g} m (coarse_grain_factor too large?)")
            if self.tube_hole_columns and self.tube_hole_columns * self.tube_hole_size_m >= 0.95 * math.pi * self.tube_diameter_m:
                raise ValueError("tube_hole_columns: the holes do not fit around the tube")
            if self.tube_hole_rows:
                top = self.tube_first_row_m + (self.tube_hole_rows - 1) * self.tube_row_spacing_m
                if self.tube_first_row_m - 1.5 * self.tube_hole_size_m < zb:
                    raise ValueError("tube_first_row_m: lowest hole row too close to the tube bottom")
                if top + 1.5 * self.tube_hole_size_m > self.silo_height_m:
                    raise ValueError(f"tube_hole_rows: highest row at {top:.3f} m too close to the tube top "
                                     f"(silo_height_m {self.silo_height_m} m)")
                if self.tube_hole_rows > 1 and self.tube_row_spacing_m <= self.tube_hole_size_m:
                    raise ValueError("tube_row_spacing_m: must exceed tube_hole_size_m")


# Physics overrides per level (they change state_id) and run lengths (they do not).
# Quick/smoke pour: 6.5 kg/s through the 130 mm inlet column over the axis (13.7 kg in 2.1 s; a
# slower pour costs ~150 CPU s per simulated second at s = 3), over the tube rather than into
# it: at s = 3 the tube's 50 mm bore takes ≈ 1 kg/s (14 s of filling) and its 25 mm holes pass
# 1.2 clumps (docs/soybean_silo.md).
# Verlet distance 0.3 member radius: halves the collider's time (12.7 % -> 7.1 % of the engine time),
# but the contact loop takes about as much back (no net saving measured); the headlines move by at
# most 7 %, about the noise of the contact order alone; two seeds differ by up to 44 % (the MFI)
# (sweep table, docs/soybean_silo.md).
# settle_time_s / lattice_settle_time_s are the LONGEST settles: the settle ends once the bed is at
# rest (rest_* parameters) for rest_hold_s; the static window (static_time_s) follows.
QUICK_POUR = dict(pour_mass_rate_kg_s=6.5, pour_into_tube=False, verlet_distance_over_radius=0.3)
#: the reference level's tube: the seed's tube scaled with the grains (x2: bore 100 mm, holes 50 mm, so
#: 7.1 and 3.6 grain sizes as the seed's 50 / 25 mm for 7 mm grains) -- a model choice; the hole rows
#: start higher (120 mm) to keep one hole of wall above the tube's bottom end
REFERENCE_TUBE = dict(tube_diameter_m=0.10, tube_hole_size_m=0.05, tube_first_row_m=0.12)
LEVELS = {
    # a few hundred coarse clumps in the cone: checks the pipeline, not the physics
    # (settled to rest: 0.8-1.2 s after the pour, measured; the settle may take up to 1.6 s)
    "smoke": dict(params=dict(QUICK_POUR, coarse_grain_factor=3.0, grain_mass_kg=0.8, tube_hole_size_m=0.03),
                  run=dict(settle_time_s=1.6, lattice_settle_time_s=1.6, static_time_s=0.05,
                           max_discharge_time_s=0.4, snapshot_period_s=0.1, record_period_s=0.005)),
    # full silo and mass, clumps x2.5 (≈5 k clumps), poured; discharge cut after its start-up.
    # Not x3: at x3 the 70 mm outlet (3.4 clump diameters) clogs within 0.1 s (docs/soybean_silo.md)
    # The whole silo: a half or quarter sector between mirror planes is 2.6x / 5.8x cheaper but its
    # outlet clogs at s = 2.5 and 2.0 (sweep table, docs/soybean_silo.md).
    # Its table runs the no-tube case only: at x2.5 the tube (bore 2.9 grain sizes, holes 1.4) cannot
    # pass the grains, so its rows are "not resolved at this level" (the reference level has them).
    # Its bed does not come to rest at timestep_safety 0.5 (the adaptive step heats the clumps at the
    # bottom, docs): the settle keeps its 0.3 s and the static rows say "not at rest".
    "quick": dict(params=dict(QUICK_POUR, coarse_grain_factor=2.5),
                  run=dict(settle_time_s=0.3, lattice_settle_time_s=0.6, static_time_s=0.1,
                           max_discharge_time_s=0.6, snapshot_period_s=0.05, record_period_s=0.005)),
    # reference: clumps x2 (≈9.7 k clumps, 39 k spheres), both cases filled through a 100 mm central
    # orifice at 3.8 kg/s (with the tube: into its bore; without: an inlet column of 48 mm radius), the
    # tube scaled with the grains, settled to rest, 0.2 s static, discharged until 2.7 kg are out (the
    # seed's mass -> funnel change at 390 mm, ≈ 2.6 kg) or 5 s; two seeds per case (its table).
    # timestep_safety 0.25: at 0.5 the adaptive step keeps the bottom clumps moving (1.2e-5 J each at
    # s = 4, for ever); at 0.25 they come to rest (1e-12 J in 0.8 s) -- docs, "Why the bed never rested".
    "reference": dict(params=dict(REFERENCE_TUBE, coarse_grain_factor=2.0, pour_mass_rate_kg_s=3.8,
                                  pour_inlet_radius_m=0.048, verlet_distance_over_radius=0.3, timestep_safety=0.25),
                      run=dict(settle_time_s=1.5, lattice_settle_time_s=1.5, static_time_s=0.2,
                               max_discharge_time_s=5.0, discharge_target_mass_kg=2.7,
                               snapshot_period_s=0.05, record_period_s=0.005)),
    # the seed's grains (≈78 k clumps, 312 k spheres), tubular filling at 1 kg/s: days on 2 cores (docs)
    "full": dict(params=dict(),
                 run=dict(settle_time_s=1.5, lattice_settle_time_s=1.5, static_time_s=0.2,
                          max_discharge_time_s=15.0, snapshot_period_s=0.25, record_period_s=0.005)),
}
