"""BufferedFunction: CasADi Functions on NumPy arrays, without DM conversions."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from tether_ocp.integrators.buffered import BufferedFunction


def test_same_numbers_as_a_casadi_call_in_column_order():
    """A (3 x 4) result and a matrix input keep CasADi's column-major layout."""
    a, b = ca.SX.sym("a", 3, 2), ca.SX.sym("b", 2, 4)
    f = ca.Function("f", [a, b], [ca.mtimes(a, b), ca.sum1(a)], ["a", "b"], ["ab", "s"])
    rng = np.random.default_rng(1)
    A, B = rng.normal(size=(3, 2)), rng.normal(size=(2, 4))
    product, column_sums = BufferedFunction(f, ["a", "b"], ["ab", "s"])({"a": A, "b": B})
    assert product.shape == (3, 4) and column_sums.shape == (1, 2)
    np.testing.assert_array_equal(product, np.asarray(f(A, B)[0]))
    np.testing.assert_array_equal(column_sums, np.asarray(f(A, B)[1]))


def test_an_integrator_reports_its_steps_and_failures():
    x = ca.SX.sym("x")
    decay = ca.integrator("decay", "cvodes", {"x": x, "ode": -x}, 0.0, [1.0, 2.0],
                          {"reltol": 1e-10, "abstol": 1e-12})
    run = BufferedFunction(decay, ["x0"], ["xf"])
    (xf,) = run({"x0": 2.0})
    np.testing.assert_allclose(xf.ravel(), 2.0 * np.exp([-1.0, -2.0]), rtol=1e-8)
    assert run.stats()["nsteps"] > 10
    stiff = ca.integrator("stiff", "cvodes", {"x": x, "ode": -1e6 * x ** 3}, 0.0, [1.0],
                          {"max_num_steps": 5})
    with pytest.raises(RuntimeError, match="CV_TOO_MUCH_WORK"):
        BufferedFunction(stiff, ["x0"], ["xf"])({"x0": 1.0})


def test_a_sparse_output_is_refused_by_name():
    x = ca.SX.sym("x", 2)
    f = ca.Function("f", [x], [ca.diag(x)], ["x"], ["d"])
    with pytest.raises(ValueError, match="f: d not dense"):
        BufferedFunction(f, ["x"], ["d"])
