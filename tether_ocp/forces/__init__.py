"""Force models: pure builders of symbolic accelerations that add up.

Every force implements :class:`Force`: it declares its parameters once and builds
its acceleration (m/s^2) on one satellite from that satellite's position r (m),
velocity v (m/s), the time t (s since the scenario epoch) and the parameter
symbols. Builders use only casadi operations, so the same code evaluates on SX
(derivatives), MX or plain numbers.
"""

from tether_ocp.forces.base import Force
from tether_ocp.forces.drag import DEFAULT_AREA_M2, DEFAULT_CD, Drag
from tether_ocp.forces.geopotential import Geopotential, gravity_acceleration
from tether_ocp.forces.point_mass import PointMassGravity
from tether_ocp.forces.srp import DEFAULT_CR, SolarRadiationPressure, shadow_factor
from tether_ocp.forces.third_body import ThirdBodyGravity

__all__ = [
    "DEFAULT_AREA_M2",
    "DEFAULT_CD",
    "DEFAULT_CR",
    "Drag",
    "Force",
    "Geopotential",
    "PointMassGravity",
    "SolarRadiationPressure",
    "ThirdBodyGravity",
    "gravity_acceleration",
    "shadow_factor",
]
