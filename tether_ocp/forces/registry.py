"""The forces a scenario can switch on, in one place, and how each is built on a body.

A body (:class:`Body`) is a mass with its own index (the suffix of its parameters:
``area1_m2``, ``cd2``, ...), area and coefficients. Each entry of :data:`FORCES` says when
the scenario's ``[forces]`` table switches the force on and builds it: a *shared* force
(gravity, the third bodies: the same field at every body's position, its parameters
declared once) once for all the bodies, a force on the body's own surface (radiation
pressure, drag) once for each body. Every body gets every active force, in the order of
:data:`FORCES`, so that a chain of bodies needs no wiring of its own.

Adding a force is its module in this wing and one line in :data:`FORCES` (with its key in
the scenario's schema, :mod:`tether_ocp.scenario.schema`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from tether_ocp.environment.atmosphere import atmosphere_model
from tether_ocp.environment.earth_orientation import EarthOrientation
from tether_ocp.environment.ephemeris import Ephemeris
from tether_ocp.environment.gravity_models import load_gravity_model
from tether_ocp.forces.base import Force
from tether_ocp.forces.drag import Drag
from tether_ocp.forces.geopotential import Geopotential
from tether_ocp.forces.point_mass import PointMassGravity
from tether_ocp.forces.srp import SolarRadiationPressure
from tether_ocp.forces.third_body import ThirdBodyGravity


@dataclass(frozen=True)
class Body:
    """A body the forces act on: its index (1, 2, ...: its parameters' suffix), mass (kg),
    area (m^2, for drag and radiation pressure), drag and reflectivity coefficients."""

    index: int
    mass_kg: float
    area_m2: float
    cd: float
    cr: float


@dataclass(frozen=True)
class Surroundings:
    """What the forces are built from: the scenario's ``[forces]`` table, and the Earth's
    orientation and the DE405 ephemeris if a force needs them (else None)."""

    table: Any
    orientation: EarthOrientation | None
    ephemeris: Ephemeris | None


@dataclass(frozen=True)
class ForceEntry:
    """One force of :data:`FORCES`: its name, whether the ``[forces]`` table switches it on,
    and its builder, ``build(surroundings, body)`` -> the forces (body None for a shared
    force, built once for every body)."""

    name: str
    active: Callable[[Any], bool]
    build: Callable[[Surroundings, Body | None], list[Force]]
    shared: bool


def _gravity(s: Surroundings, body: None) -> list[Force]:
    table = s.table
    if table.gravity == "point-mass":
        return [PointMassGravity()]
    return [Geopotential(load_gravity_model(table.gravity), table.degree, table.order,
                         s.orientation.inertial_to_earth_fixed)]


def _third_bodies(s: Surroundings, body: None) -> list[Force]:
    return [getattr(ThirdBodyGravity, name)(s.ephemeris) for name in s.table.third_body]


def _radiation_pressure(s: Surroundings, body: Body) -> list[Force]:
    return [SolarRadiationPressure(body.index, area_m2=body.area_m2, cr=body.cr,
                                   sun_position=s.ephemeris.sun,
                                   earth_axis=s.orientation.figure_axis)]


def _drag(s: Surroundings, body: Body) -> list[Force]:
    atmosphere = atmosphere_model(s.table.drag, earth_axis=s.orientation.figure_axis)
    return [Drag(body.index, area_m2=body.area_m2, cd=body.cd, atmosphere=atmosphere,
                 sun_position=s.ephemeris.sun if s.ephemeris else None,
                 earth_rotation=s.orientation.angular_velocity)]


FORCES: tuple[ForceEntry, ...] = (
    ForceEntry("gravity", lambda table: True, _gravity, shared=True),
    ForceEntry("third_body", lambda table: bool(table.third_body), _third_bodies, shared=True),
    ForceEntry("srp", lambda table: table.srp, _radiation_pressure, shared=False),
    ForceEntry("drag", lambda table: table.drag is not None, _drag, shared=False),
)
"""Every force, in the order each body sums them."""


def forces_on(surroundings: Surroundings, bodies: Sequence[Body]) -> list[list[Force]]:
    """The forces acting on each of ``bodies``: every active entry of :data:`FORCES`, a
    shared force the same object on all of them."""
    on_each: list[list[Force]] = [[] for _ in bodies]
    for entry in FORCES:
        if not entry.active(surroundings.table):
            continue
        if entry.shared:
            built = entry.build(surroundings, None)
            for forces in on_each:
                forces.extend(built)
        else:
            for forces, body in zip(on_each, bodies):
                forces.extend(entry.build(surroundings, body))
    return on_each
