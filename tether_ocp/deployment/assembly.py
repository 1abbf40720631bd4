"""IPOPT's derivatives of the collocation NLP, assembled from one interval's.

Every mesh interval contributes the same constraints and objective term, a function of its
own few variables (its states, its two knots, t_f) and of constants (its place in the
mesh). CasADi would derive the whole NLP's Jacobian and Hessian of the Lagrangian from the
NLP's graph, which grows with the mesh: expanded to SX, building them costs as much as the
solve, and each refined mesh builds them again; unexpanded, evaluating them is several times
slower. Here each piece (a :class:`Block`) is differentiated once, as SX, and mapped over
its copies; the derivatives' nonzeros are scattered into the NLP's by a constant sparse
matrix (summing where copies share variables) and handed to ``nlpsol`` as its ``grad_f``,
``jac_g`` and ``hess_lag`` options (``benchmarks/deployment.py`` measures both ways).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class Block:
    """A piece of the NLP repeated over copies.

    Attributes
    ----------
    function : ``(z, part) -> (g, f)``, SX: the piece's constraints (m,) and objective
        term (scalar) of its variables z (nz,) and constants ``part``.
    index : (nz, copies) where each copy's z sits in the NLP's variables.
    parts : (len(part), copies) each copy's constants.
    """

    function: ca.Function
    index: np.ndarray
    parts: np.ndarray

    @property
    def copies(self) -> int:
        return self.index.shape[1]

    @property
    def rows(self) -> int:
        """Constraint rows of one copy."""
        return self.function.size1_out(0)


def _scatter(rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int],
             upper: bool) -> tuple[ca.Sparsity, ca.DM]:
    """The NLP-wide sparsity of blocks' nonzeros placed at (rows, cols) (each (nnz, copies):
    the global position of every copy's nonzero, in its pattern's order), and the 0/1
    matrix that sums the copies' nonzeros (stacked copy by copy) into it; ``upper`` keeps
    only the entries on or above the diagonal."""
    sources = rows.size
    rows, cols = rows.T.ravel(), cols.T.ravel()
    source = np.arange(sources)
    if upper:
        keep = rows <= cols
        rows, cols, source = rows[keep], cols[keep], source[keep]
    key = cols.astype(np.int64) * shape[0] + rows
    unique, target = np.unique(key, return_inverse=True)
    sparsity = ca.Sparsity.triplet(shape[0], shape[1], (unique % shape[0]).tolist(),
                                   (unique // shape[0]).tolist())
    summing = ca.DM.triplet(target.tolist(), source.tolist(), [1.0] * source.size,
                            unique.size, sources)
    return sparsity, summing


def _placed(sparsity: ca.Sparsity, summing: ca.DM, nonzeros: ca.MX) -> ca.MX:
    """The NLP-wide matrix of the copies' nonzeros."""
    return ca.MX(sparsity, ca.mtimes(summing, nonzeros))


def assemble(blocks: list[Block], variables: int, linear_objective: np.ndarray
             ) -> tuple[dict, dict[str, ca.Function]]:
    """The NLP of the blocks (their constraints stacked block by block, copy by copy; the
    objective c.x plus every copy's term) and its derivative Functions for ``nlpsol``.

    Returns
    -------
    nlp : ``{"x", "f", "g"}`` (MX).
    derivatives : ``{"grad_f", "jac_g", "hess_lag"}``, the options of ``nlpsol``.
    """
    x, p, lam_f = ca.MX.sym("x", variables), ca.MX.sym("p", 0), ca.MX.sym("lam_f")
    total_rows = sum(block.rows * block.copies for block in blocks)
    lam_g = ca.MX.sym("lam_g", total_rows)
    g, f, gradient = [], ca.dot(ca.DM(linear_objective), x), ca.DM(linear_objective)
    jacobian, hessian = ca.MX(total_rows, variables), ca.MX(variables, variables)
    offset = 0
    for block in blocks:
        fn, n = block.function, block.copies
        z, part = ca.SX.sym("z", fn.size1_in(0)), ca.SX.sym("part", fn.size1_in(1))
        g_z, f_z = fn(z, part)
        weights, weight_f = ca.SX.sym("lam_g", block.rows), ca.SX.sym("lam_f")
        first = ca.Function(f"{fn.name()}_first", [z, part],
                            [ca.jacobian(g_z, z), ca.gradient(f_z, z)])
        second = ca.Function(f"{fn.name()}_second", [z, part, weight_f, weights],
                             [ca.hessian(weight_f * f_z + ca.dot(weights, g_z), z)[0]])
        copies = ca.reshape(x[block.index.T.ravel().tolist()], block.index.shape[0], n)
        parts = ca.DM(block.parts)
        values, terms = fn.map(n)(copies, parts)
        weights_n = ca.reshape(lam_g[offset:offset + block.rows * n], block.rows, n)
        jac, grad = first.map(n)(copies, parts)
        hess = second.map(n)(copies, parts, lam_f, weights_n)
        g.append(ca.vec(values))
        f += ca.sum2(terms)
        r, c = (np.asarray(v) for v in first.sparsity_out(0).get_triplet())
        rows = offset + r[:, None] + block.rows * np.arange(n)[None, :]
        jacobian += _placed(*_scatter(rows, block.index[c], (total_rows, variables), False),
                            jac.nz[:])
        r, _ = (np.asarray(v) for v in first.sparsity_out(1).get_triplet())
        gradient += _placed(*_scatter(block.index[r], np.zeros((r.size, n), dtype=int),
                                         (variables, 1), False), grad.nz[:])
        r, c = (np.asarray(v) for v in second.sparsity_out(0).get_triplet())
        hessian += _placed(*_scatter(block.index[r], block.index[c], (variables, variables),
                                        True), hess.nz[:])
        offset += block.rows * n
    g = ca.vertcat(*g)
    return {"x": x, "f": f, "g": g}, {
        "grad_f": ca.Function("nlp_grad_f", [x, p], [f, gradient], ["x", "p"],
                              ["f", "grad_f_x"]),
        "jac_g": ca.Function("nlp_jac_g", [x, p], [g, jacobian], ["x", "p"],
                             ["g", "jac_g_x"]),
        "hess_lag": ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [ca.triu(hessian)],
                                ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]),
    }
