"""Force models: pure builders of symbolic accelerations that add up.

Every force implements :class:`Force`: it declares its parameters once and builds
its acceleration (m/s^2) on one satellite from that satellite's position r (m),
velocity v (m/s), the time t (s since the scenario epoch) and the parameter
symbols. Builders use only casadi operations, so the same code evaluates on SX
(derivatives), MX or plain numbers.
"""

from tether_ocp.forces.base import Force
from tether_ocp.forces.point_mass import PointMassGravity

__all__ = ["Force", "PointMassGravity"]
