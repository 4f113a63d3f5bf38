"""Rule 1's LP bounds on the one LP path (HighsLP): exact optima of the pyramid LPs, checked against an
independent solve with tight tolerances, and a plan's Rule 1 that never imports scipy.optimize."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT, TASKS
from scipy.optimize import linprog

from kdh_kb.io.taskfile import load_task
from kdh_kb.planning.rule1 import lambda_bounds, optimal_vertex, pyramid_rows, tightest_rows

BARE = ["bare_box_mixed", "bare_sphere_3pf", "bare_sphere_4pf", "bare_sphere_5pf", "bare_sphere_6pf",
        "four_finger_box", "peg_in_hole", "peg_mixed_contacts", "peg_slippery"]


def reference_bounds(A, b):
    """min and max of every lambda_j over A lambda >= b by scipy's linprog with tolerances 1e-10."""
    n = A.shape[1]
    tight = {"dual_feasibility_tolerance": 1e-10, "primal_feasibility_tolerance": 1e-10}
    out = np.zeros((n, 2))
    for j in range(n):
        for s, col in ((1.0, 0), (-1.0, 1)):
            res = linprog(s * np.eye(n)[j], A_ub=-A, b_ub=-b, bounds=(None, None), method="highs", options=tight)
            assert res.status == 0
            out[j, col] = res.x[j]
    return out


@pytest.mark.parametrize("name", BARE)
def test_lambda_bounds_are_the_exact_lp_optima(name):
    """To 1e-12 of f_max on every task (scipy's default tolerance left bare_sphere_6pf's lower bound of
    lambda_8 1.5e-4 mN inside the true one, so a sliver of applicable forces was cut)."""
    g = load_task(TASKS / f"{name}.yaml").grasp
    A, b = pyramid_rows(g)
    bounds = lambda_bounds(g)
    scale = max(c.f_max for c in g.contacts)
    np.testing.assert_allclose(bounds, reference_bounds(A, b), rtol=0, atol=1e-12 * scale)


def test_optimal_vertex_pivots_from_a_poor_vertex_to_the_optimum():
    """The unit square cut by x + y <= 1.5: min -x - 2y is at (0.5, 1); start at the vertex (1, 0)."""
    A = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0], [-1.0, -1.0]])
    b = np.array([0.0, 0.0, -1.0, -1.0, -1.5])
    c = np.array([-1.0, -2.0])
    start = [1, 2]                       # y >= 0 and x <= 1 active: the vertex (1, 0)
    np.testing.assert_allclose(np.linalg.solve(A[start], b[start]), [1.0, 0.0])
    np.testing.assert_allclose(optimal_vertex(A, b, c, start), [0.5, 1.0], atol=1e-15)
    assert optimal_vertex(A[:4][[0, 1]], b[:2], c, [0, 1]) is None           # x, y >= 0 only: unbounded
    assert optimal_vertex(A, b, c, [0, 2]) is None                           # parallel rows: not a vertex
    J = tightest_rows(A, b, np.array([0.5, 1.0]))
    assert sorted(J.tolist()) == [3, 4]


def test_lambda_bounds_of_a_plan_need_no_scipy_optimize():
    """In a fresh interpreter with scipy.optimize blocked, Rule 1 and a plan of a bare-contact task run."""
    code = f"""
import sys
from kdh_kb.io.taskfile import load_task
task = load_task({str(TASKS / 'bare_sphere_4pf.yaml')!r})
for name in [m for m in sys.modules if m == "scipy.optimize" or m.startswith("scipy.optimize.")]:
    del sys.modules[name]
class Block:
    def find_spec(self, name, path=None, target=None):
        if name == "scipy.optimize" or name.startswith("scipy.optimize."):
            raise ImportError("blocked: " + name)
sys.meta_path.insert(0, Block())
from kdh_kb.planning.rule1 import applicable_grasp_forces
Lam, info = applicable_grasp_forces(task.grasp, 5)
assert len(Lam) > 0
print("ok", len(Lam))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("ok")
