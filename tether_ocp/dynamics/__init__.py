"""Tether models behind one interface (:class:`~tether_ocp.dynamics.base.TetherDynamics`):
the paper's rigid line and its tether length profiles."""
