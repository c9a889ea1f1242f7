"""The pre-check that lets the outflow scan and the guard's box loop skip a Python pass
over every grain (yade_scripts/common/scans.py): known answers on counted sequences."""
from yade_scripts.common.scans import MAX_SKIPPED_SCANS, ScanSkipper


def test_first_call_always_scans():
    s = ScanSkipper()
    assert not s.skip(0)


def test_skips_while_the_region_holds_only_the_bodies_left_there():
    s = ScanSkipper()
    assert not s.skip(3)
    s.scanned(3, 0)           # three static bodies (facets) in the region, no grain
    assert s.skip(3) and s.skip(2)


def test_one_more_body_in_the_region_forces_the_scan():
    s = ScanSkipper()
    s.skip(3)
    s.scanned(3, 0)
    assert not s.skip(4)      # a grain entered the region


def test_grains_found_by_the_last_scan_are_not_part_of_the_baseline():
    s = ScanSkipper()
    s.skip(5)
    s.scanned(5, 2)           # 2 grains and 3 other bodies in the region
    assert not s.skip(5)      # the same count: the two grains may still be there, scan again
    s.scanned(3, 0)           # they left
    assert s.skip(3)


def test_never_more_than_the_bound_skipped_in_a_row():
    s = ScanSkipper()
    s.skip(1)
    s.scanned(1, 0)
    skipped = [s.skip(1) for _ in range(3 * (MAX_SKIPPED_SCANS + 1))]
    # every (MAX + 1)-th call scans: a miscount delays a finding by at most MAX calls
    assert skipped == ([True] * MAX_SKIPPED_SCANS + [False]) * 3


def test_a_forgotten_baseline_scans_again():
    s = ScanSkipper()
    s.skip(1)
    s.scanned(1, 0)
    s.others = None           # the scene erased bodies of the region (Outflow does this)
    assert not s.skip(0)
