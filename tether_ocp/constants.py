"""Physical constants and conventions shared by the whole package (SI units)."""

GM_EARTH_M3_S2 = 3.986004415e14
"""Earth's gravitational parameter, m^3/s^2 (GGM01C)."""

R_EARTH_M = 6378136.3
"""Earth's reference radius, m (GGM01C); "altitude" is measured above it."""
