"""The assembled gradient and constraint vector are dense: nlpsol copies a user function's
output nonzeros into IPOPT's arrays in order, so a structural hole (a variable no block
touches, e.g. the implicit transcription's unused last midpoint slot) would shift the later
entries (the free final time) into the wrong slots and leave garbage behind."""

from __future__ import annotations

import casadi as ca
import numpy as np

from groundstation.trajopt import sparse_nlp
from groundstation.trajopt.sparse_nlp import Block


def test_gradient_with_an_untouched_variable_reaches_the_right_entries() -> None:
    # w = [a, (untouched, fixed at 0), b]; minimize (a - 2)^2 + (b - 1)^2 s.t. a + b = 3
    z = ca.SX.sym("z", 2)
    c = ca.SX.sym("c", 0)
    fn = ca.Function("blk", [z, c], [z[0] + z[1], (z[0] - 2) ** 2 + (z[1] - 1) ** 2])
    block = Block("pair", fn, np.array([[0, 2]]), np.zeros((1, 0)), np.array([[0]]))
    nlp = sparse_nlp.assemble(3, 1, [block], [sparse_nlp.derive(fn, True)])
    assert nlp.grad_f.sparsity_out(1).is_dense()
    assert nlp.jac_g.sparsity_out(0).is_dense()
    solver = ca.nlpsol(
        "s", "ipopt", {"x": nlp.w, "f": nlp.f, "g": nlp.g},
        {"grad_f": nlp.grad_f, "jac_g": nlp.jac_g, "hess_lag": nlp.hess_lag,
         "print_time": False, "ipopt": {"print_level": 0, "sb": "yes"}},
    )  # fmt: skip
    sol = solver(x0=[0, 0, 0], lbx=[-10, 0, -10], ubx=[10, 0, 10], lbg=3, ubg=3)
    assert solver.stats()["success"]
    assert np.allclose(np.asarray(sol["x"]).ravel(), [2.0, 0.0, 1.0], atol=1e-7)
    # the gradient at a point, entry by entry
    _, grad = nlp.grad_f(ca.DM([1.0, 0.0, 4.0]), ca.DM(0, 1))
    assert np.allclose(np.asarray(grad).ravel(), [-2.0, 0.0, 6.0])
