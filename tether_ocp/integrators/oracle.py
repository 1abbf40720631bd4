"""The model's DAE as SUNDIALS sees it, compiled once per model: any grid, any tolerance.

CasADi makes an IDAS or CVODES integrator around an *oracle*, the DAE as a Function, and
compiles what it derives from it (the residual, its Jacobian) into that integrator, whose
output grid and tolerances are fixed when it is made: a new output step or rtol was a new
compilation (14-23 s for fig07). Here the oracle itself is compiled once per model, and an
integrator made around it for another grid or tolerance compiles nothing (4 ms for fig07):

* the residual on scaled variables y = x / s, zeta = T / T_unit, in a normalised time tau
  with t = t0 + h tau, taking the state scales s, the tension unit T_unit and the
  residual's unit as parameters (the last two carry rtol, see
  :func:`tether_ocp.integrators.integration._tension_unit`), and t0, h;
* the Jacobian of the Newton matrix, from the model's central-gravity twin
  (:meth:`tether_ocp.dynamics.rigid.TetherDynamics.central_equations`): an approximation that changes
  only how fast Newton's iteration converges. Measured on fig07 over 12 h at rtol 3e-13
  to 1e-11 against an exact Jacobian: the same number of Newton iterations per step
  (1.25), no convergence failure, tension errors 0.6-1.2x (each path is a different draw
  of IDAS's step sequence), and 4.9 ms of Jacobian evaluations instead of 13 ms;
* for derivatives through the integrator (:meth:`~tether_ocp.integrators.integration.Stepper.symbolic`),
  the exact forward derivative of the residual instead (from which CasADi also forms the
  Newton matrix).

For k forward sensitivities, :func:`variational_oracle`: the DAE and its k sensitivity
equations as one system, the k directional derivatives of the state (and of the tension)
as further states, and the right-hand side of all of them one Function (the exact forward
derivative of the residual along the k directions, sharing the nominal's work), whose
Newton matrix is block diagonal, each block the central-gravity twin's. CasADi's own
forward sensitivities (``nfwd``) integrate the same system with the same error test, but
evaluate the residual and its forward derivative apart and form every Newton matrix from
the forward derivative (three of them for 12 directions): on fig07 (12 h, four
directions) 0.21 s against 0.11 s here, the derivatives the same to 3e-9.

Compiled (:func:`tether_ocp.integrators.compiled.cached_library`) the oracle is an
external of a shared library holding the DAE and its ``jac_`` (``fwd1_``); in CasADi's
virtual machine the same SX Functions, the Jacobian attached as ``custom_jacobian``, so
that both take the same steps.
"""

from __future__ import annotations

import casadi as ca

from tether_ocp.integrators.compiled import (DERIVATIVE_FLAGS, PORTABLE_FLAGS, BuildInfo,
                                             cached_library, per_model)
from tether_ocp.dynamics.base import TetherDynamics

_NAMES_IN, _NAMES_OUT = ["t", "x", "z", "p", "u"], ["ode", "alg", "quad", "zero"]


def oracle(model: TetherDynamics, method: str, derivatives: bool = False
           ) -> tuple[ca.Function, BuildInfo]:
    """The DAE Function an integrator of ``method`` ("idas" or "cvodes") is made around:
    (tau, y, zeta, P, u) -> (ode, alg, quad, zero) with P = (p, s, T_unit, residual unit,
    t0, h) (see the module docstring). ``derivatives``: with the exact forward derivative
    (for derivatives through the integrator) rather than the approximate Newton matrix.
    Built (compiled, or loaded from the cache) once per model object."""
    return per_model(model, ("oracle", method, derivatives),
                     lambda: _build(model, method, derivatives))


def _build(model: TetherDynamics, method: str, derivatives: bool
           ) -> tuple[ca.Function, BuildInfo]:
    """The oracle (see :func:`oracle`), compiled or loaded from the cache."""
    name = f"tether_{method}" + ("_fwd" if derivatives else "")
    dae = _dae(model, method, name, central=False)
    if derivatives:
        companions = [dae.forward(1)]
    else:
        companions = [_newton_jacobian(dae, _dae(model, method, "central", central=True))]
    # the names say which derivatives the library holds (fwd1_, jac_)
    key = "\n".join(model.identity(function) for function in (dae, *companions))
    # the forward derivatives are arithmetic-bound like the Taylor loop: the host's fused
    # multiply-adds make fig07's four sensitivities 12 % cheaper
    flags = DERIVATIVE_FLAGS if derivatives else PORTABLE_FLAGS
    external, info = cached_library(name, key, lambda: [dae, *companions], flags)
    if external is None:  # the virtual machine: the same Functions
        external = dae if derivatives else _with_jacobian(dae, companions[0])
    return external, info


def variational_oracle(model: TetherDynamics, method: str, directions: int
                       ) -> tuple[ca.Function, BuildInfo]:
    """The DAE with its ``directions`` = k sensitivity equations (see the module docstring):
    (tau, Y, Z, Pk, u) -> (ode, alg, quad, zero) with Y = (y, s_1..s_k), Z = (zeta,
    dzeta_1..dzeta_k) (IDAS) and Pk = (P, dq_1..dq_k) (:func:`oracle`'s P), dq_d the seeds
    of the physical parameters (:func:`physical_indices`) of direction d;
    s_d' = (d/dy f) s_d + (d/dq f) dq_d, and for IDAS
    0 = (d/dy g) s_d + (d/dzeta g) dzeta_d + (d/dq g) dq_d. Built once per model object."""
    return per_model(model, ("variational", method, directions),
                     lambda: _build_variational(model, method, directions))


def _build_variational(model: TetherDynamics, method: str, directions: int
                       ) -> tuple[ca.Function, BuildInfo]:
    name = f"tether_{method}_variational{directions}"
    dae, central = (_dae(model, method, label, central=flag)
                    for label, flag in ((name, False), ("central", True)))
    k = directions
    tau, u = ca.SX.sym("tau"), ca.SX.sym("u", 0)
    y, z, P = (ca.SX.sym(label, dae.sparsity_in(i)) for label, i in (("y", 1), ("z", 2),
                                                                         ("P", 3)))
    physical = ca.vertcat(*[P[i] for i in physical_indices(model)])
    S, dZ, dP = (ca.SX.sym(label, v.numel(), k) for label, v in (("S", y), ("dZ", z),
                                                                ("dP", physical)))
    ode, alg = dae(tau, y, z, P, u)[:2]
    # one forward sweep along the k directions (the nominal values shared), seeding the
    # physical parameters only: the environment's ~370 data (ephemeris, Earth orientation)
    # are no study's variables, and their seeds made an evaluation on fig07 17 % longer
    # (13.3 against 11.4 us)
    tangents = [ca.jtimes(out, ca.vertcat(y, z, physical), ca.vertcat(S, dZ, dP))
                for out in (ode, alg)]
    Y, Z, Pk = ca.vertcat(y, ca.vec(S)), ca.vertcat(z, ca.vec(dZ)), ca.vertcat(P, ca.vec(dP))
    variational = ca.Function(name, [tau, Y, Z, Pk, u], [
        ca.vertcat(ode, ca.vec(tangents[0])), ca.vertcat(alg, ca.vec(tangents[1])),
        ca.SX(0, 1), ca.SX(0, 1)], _NAMES_IN, _NAMES_OUT)
    newton = _newton_jacobian(variational, central, copies=k + 1)
    key = "\n".join(model.identity(function) for function in (variational, newton))
    external, info = cached_library(name, key, lambda: [variational, newton], DERIVATIVE_FLAGS)
    if external is None:  # the virtual machine: the same Functions
        external = _with_jacobian(variational, newton)
    return external, info


def physical_indices(model: TetherDynamics) -> list[int]:
    """Where the physical parameters (masses, length, GM, areas, coefficients) are in p,
    the parameters a variational oracle's directions may seed."""
    names = model.params.names
    return [names.index(name) for name in model.params.physical_names]


def _dae(model: TetherDynamics, method: str, name: str, central: bool) -> ca.Function:
    """The scaled DAE (IDAS) or ODE (CVODES, and IDAS for a model without algebraic
    variables) of ``model`` or of its central-gravity twin."""
    n, algebraic = model.x.numel(), model.z.numel()
    scales = ca.SX.sym("scales", n)
    tension_unit, residual_unit, t0, h = (ca.SX.sym(name) for name in
                                          ("tension_unit", "residual_unit", "t0", "h"))
    tau, y, u = ca.SX.sym("tau"), ca.SX.sym("y", n), ca.SX.sym("u", 0)
    zeta = ca.SX.sym("zeta", algebraic)
    P = ca.vertcat(model.params.symbol, scales, tension_unit, residual_unit, t0, h)
    old = ca.vertcat(model.t, model.x, model.z)
    new = ca.vertcat(t0 + h * tau, scales * y, tension_unit * zeta)
    xdot, alg, ode = model.central_equations() if central else (model.xdot, model.alg,
                                                                 model.ode_expr)
    if method == "idas" and algebraic:
        # one substitution for both: the accelerations they share stay shared (two
        # substitutions would copy them, doubling the residual)
        xdot, alg = ca.substitute([xdot, alg], [old], [new])
        outputs, z = [h * xdot / scales, alg / residual_unit], zeta
    else:
        ode = ca.substitute(ode, old[:1 + n], new[:1 + n])
        outputs, z = [h * ode / scales, ca.SX(0, 1)], ca.SX(0, 1)
    return ca.Function(name, [tau, y, z, P, u], [*outputs, ca.SX(0, 1), ca.SX(0, 1)],
                       _NAMES_IN, _NAMES_OUT)


def _newton_jacobian(dae: ca.Function, central: ca.Function, copies: int = 1) -> ca.Function:
    """``jac_<name>`` of ``dae`` in CasADi's form (the inputs, the outputs, then every output's block
    with respect to every input), the central twin's derivatives in the blocks SUNDIALS's
    Newton matrix takes (ode and alg with respect to x and z), structural zeros elsewhere.

    ``copies`` = k + 1 for a :func:`variational_oracle`: the twin at the leading state and
    parameters, its blocks repeated down the diagonal (the sensitivity equations' own
    Jacobian is the state's; their coupling to the state through second derivatives only
    slows Newton's convergence, as CasADi's ``second_order_correction`` off does)."""
    inputs = [ca.SX.sym(name, dae.sparsity_in(i)) for i, name in enumerate(_NAMES_IN)]
    outputs = [ca.SX.sym(f"out_{name}", ca.Sparsity(dae.numel_out(i), 1))
               for i, name in enumerate(_NAMES_OUT)]
    leading = [value[:central.numel_in(i)] for i, value in enumerate(inputs)]
    values = central(*leading)
    blocks, names = [], []
    for i, out in enumerate(_NAMES_OUT):
        for j, arg in enumerate(_NAMES_IN):
            newton = i < 2 and arg in ("x", "z")
            blocks.append(ca.diagcat(*[ca.jacobian(values[i], leading[j])] * copies) if newton
                          else ca.SX(dae.numel_out(i), dae.numel_in(j)))
            names.append(f"jac_{out}_{arg}")
    return ca.Function(f"jac_{dae.name()}", inputs + outputs, blocks,
                       _NAMES_IN + [f"out_{name}" for name in _NAMES_OUT], names)


def _with_jacobian(dae: ca.Function, jacobian: ca.Function) -> ca.Function:
    """An MX oracle calling ``dae``, whose derivatives CasADi takes from ``jacobian`` (the
    virtual machine's counterpart of the compiled external; a custom Jacobian on the SX
    oracle itself would be ignored, its derivatives formed from its expression)."""
    inputs = [ca.MX.sym(name, dae.sparsity_in(i)) for i, name in enumerate(_NAMES_IN)]
    inner = ca.Function(dae.name(), inputs, dae(*inputs), _NAMES_IN, _NAMES_OUT,
                        {"custom_jacobian": jacobian, "jac_penalty": 0})
    return ca.Function(f"{dae.name()}_oracle", inputs, inner(*inputs), _NAMES_IN, _NAMES_OUT)
