"""Rule 1's outer bounds of lambda come from the planner's one LP path (conditional_bounds on HiGHS): equal to
an independent linprog of every coordinate's minimum and maximum on every bundled task, and a contact without
f_max is said to leave lambda unbounded."""
import numpy as np
import pytest
from conftest import TASKS
from scipy.optimize import linprog

from kdh_kb.errors import InfeasibleError
from kdh_kb.io.taskfile import load_task, load_task_text
from kdh_kb.planning.rule1 import lambda_bounds, pyramid_rows

TASK_FILES = sorted(p for p in TASKS.glob("*.yaml") if not p.name.startswith("sweep_"))


@pytest.mark.parametrize("path", TASK_FILES, ids=lambda p: p.stem)
def test_lambda_bounds_equal_linprog_of_every_coordinate(path):
    g = load_task(path).grasp
    A, b = pyramid_rows(g)
    ref = np.array([[linprog(sign * np.eye(g.ndim)[j], A_ub=-A, b_ub=-b, bounds=(None, None), method="highs").x[j]
                     for sign in (1.0, -1.0)] for j in range(g.ndim)]).reshape(g.ndim, 2)
    bounds = lambda_bounds(g)
    assert bounds.shape == (g.ndim, 2) and np.all(bounds[:, 0] <= bounds[:, 1])
    assert np.allclose(bounds, ref, rtol=0, atol=1e-9 * max(1.0, np.abs(ref).max()))


def test_lambda_bounds_say_a_contact_without_f_max_leaves_lambda_unbounded():
    text = (TASKS / "bare_box_mixed.yaml").read_text()
    for k in (", f_max: 20000", ", f_max: 15000", ", f_max: 10000"):
        text = text.replace(k, "")
    with pytest.raises(InfeasibleError, match=r"unbounded along lambda_\d \(a contact without f_max\)"):
        lambda_bounds(load_task_text(text).grasp)
