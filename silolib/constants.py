"""Physical constants used by every floor (one definition each)."""

#: standard gravity [m/s^2] (every scene points it along -z)
GRAVITY = 9.81
