"""When a Python scan over every grain can be skipped: a cheap count of the bodies in the
region the scan acts on (made in C++ by the caller) against the count the last scan
left there.  YADE-free, so that it is tested without a scene."""
from __future__ import annotations

#: the largest number of calls in a row a pre-checked scan may be skipped: a miscount of
#: the pre-check (another body leaving the region as a grain enters it) delays a finding
#: by at most this many calls
MAX_SKIPPED_SCANS = 4


class ScanSkipper:
    """The cheap pre-check of a Python scan over the grains that only acts on grains in a
    region (below the outlet plane; outside the guard's box): the scan is needed only
    when the region holds more bodies than it held besides the grains the last scan
    found there (static facets, clump members).  Bodies are counted in C++.  A scan is
    never skipped more than :data:`MAX_SKIPPED_SCANS` times in a row, so a miscount
    (another body leaving the region in the same interval as a grain enters it) delays
    a finding by a bounded number of calls, and the baseline is refreshed."""

    def __init__(self):
        self.others = None    # bodies in the region that were not tracked grains at the last scan
        self.skipped = 0

    def skip(self, in_region: int) -> bool:
        if self.others is not None and in_region <= self.others and self.skipped < MAX_SKIPPED_SCANS:
            self.skipped += 1
            return True
        self.skipped = 0
        return False

    def scanned(self, in_region: int, grains_in_region: int):
        self.others = in_region - grains_in_region
