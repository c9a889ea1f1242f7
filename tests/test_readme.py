"""README is for users: no lab-notebook words, and every file or folder it names exists."""
import os
import re

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TEXT = open(os.path.join(REPO, "README.md")).read()
PLACEHOLDERS = ("NAME", "LEVEL", "<scenario>", "<study>", "<state_id>", "DIR", "OUT", "TABLE", "SCRIPT")


def _named_paths(text):
    for token in re.findall(r"`([^`\s]+)`", text):
        token = token.rstrip(".,;:")
        if "/" not in token or token.startswith(("-", "http")) or "=" in token:
            continue
        if any(p in token for p in PLACEHOLDERS) or "*" in token or "{" in token or "…" in token:
            continue
        yield token


def test_readme_has_no_session_history_or_internal_targets():
    for word in ("session", "YADE_NOTES", "target"):
        assert word.lower() not in TEXT.lower(), word


FLOORS = ("", "silolib", "analysis", "yade_scripts")   # names inside a floor's list are relative to it


def _exists(p):
    return any(os.path.exists(os.path.join(REPO, floor, p.split(":")[0])) for floor in FLOORS)


def test_every_path_the_readme_names_exists():
    missing = [p for p in _named_paths(TEXT) if not _exists(p)
               and not p.startswith(("../shared", "/usr/", "results/", "/time_series", "/fields"))]
    assert not missing, missing
    assert len(list(_named_paths(TEXT))) > 20        # the check sees the paths
