"""The compiled Hooke-Jeeves kernel ends every start on the bits of the numpy searches (vectorised and serial),
and the parallel search gives the same answer with either kernel."""
from __future__ import annotations

import numpy as np
import pytest

from kdh_kb.errors import KdhError
from kdh_kb.optimization import hooke_jeeves_kernel
from kdh_kb.optimization.hooke_jeeves import hooke_jeeves
from kdh_kb.optimization.hooke_jeeves_batch import MarginRows, hooke_jeeves_many, margin_function_exact, scaled_rows
from kdh_kb.optimization.parallel_search import check_kernel, close_pools, parallel_hooke_jeeves
from tests.test_parallel_search import peg_rows, random_rows

numba = pytest.importorskip("numba", reason="the compiled kernel is in the fast extra")


def same_ends(a, b):
    """Two batch results agree start by start, bit for bit."""
    return (np.array_equal(a.x, b.x) and np.array_equal(a.value, b.value) and a.reason == b.reason
            and np.array_equal(a.iterations, b.iterations) and np.array_equal(a.evaluations, b.evaluations)
            and np.array_equal(a.step, b.step))


@pytest.mark.parametrize("problem", ["peg", "random0", "random1"])
def test_every_start_ends_on_the_bits_of_the_numpy_and_the_serial_search(problem):
    A, b, s = peg_rows() if problem == "peg" else random_rows(int(problem[-1]))
    A_s, b_s = scaled_rows(A, b, s)
    R = 2000.0 if problem == "peg" else 5.0
    X0 = np.random.default_rng(7).uniform(-R, R, size=(24, A.shape[1]))
    kw = dict(step=R / 4, tol=1e-9 * R, max_iter=3000)
    compiled = hooke_jeeves_kernel.hooke_jeeves_compiled(A_s, b_s, X0, **kw)
    assert same_ends(compiled, hooke_jeeves_many(MarginRows(A_s, b_s), X0, **kw))
    f = margin_function_exact(A, b, s)
    for k in (0, 11, 23):
        one = hooke_jeeves(f, X0[k], **kw)
        assert np.array_equal(compiled.x[k], one.x) and compiled.value[k] == one.value
        assert (compiled.iterations[k], compiled.evaluations[k]) == (one.iterations, one.evaluations)


def test_a_budget_stop_a_step_per_coordinate_and_a_zero_budget_are_the_numpy_ones():
    A, b, s = random_rows(5)
    A_s, b_s = scaled_rows(A, b, s)
    X0 = np.random.default_rng(3).normal(scale=5.0, size=(12, 6))
    step = np.array([2.0, 0.5, 1.0, 0.25, 3.0, 1.5])
    for max_iter in (0, 7, 400):
        kw = dict(step=step, tol=1e-9, max_iter=max_iter, rho=0.6)
        compiled = hooke_jeeves_kernel.hooke_jeeves_compiled(A_s, b_s, X0, **kw)
        assert same_ends(compiled, hooke_jeeves_many(MarginRows(A_s, b_s), X0, **kw))
    assert compiled.reason.count("iteration budget spent") < 12
    assert hooke_jeeves_kernel.hooke_jeeves_compiled(A_s, b_s, X0, step=1.0, max_iter=7).reason == (
        ["iteration budget spent"] * 12)


def test_the_compiled_margin_has_the_bits_of_the_numpy_margin():
    """Each row's sum term by term, no fused multiply-add: the margins of many random points agree exactly."""
    from kdh_kb.optimization.hooke_jeeves_batch import margin_values
    from kdh_kb.optimization.hooke_jeeves_numba import margin

    A, b, s = random_rows(4, rows=50)
    A_s, b_s = scaled_rows(A, b, s)
    X = np.random.default_rng(2).normal(scale=1e3, size=(400, 6)) * np.random.default_rng(3).random((400, 1))
    assert np.array_equal([margin(A_s, b_s, x) for x in X], margin_values(A_s, b_s, X))
    assert margin(np.zeros((0, 6)), np.zeros(0), X[0]) == np.inf


def test_the_parallel_search_gives_the_same_answer_with_either_kernel():
    A, b, s = peg_rows()
    kw = dict(center=np.zeros(3), half_width=3000.0, starts=16, seed=5, max_iter=2000)
    numpy_one = parallel_hooke_jeeves(A, b, s, workers=1, **kw)
    for workers in (1, 2):
        compiled = parallel_hooke_jeeves(A, b, s, workers=workers, kernel="numba", **kw)
        assert compiled["kernel"] == "numba" and numpy_one["kernel"] == "numpy"
        assert np.array_equal(compiled["x"], numpy_one["x"]) and compiled["values"] == numpy_one["values"]
        assert compiled["evaluations"] == numpy_one["evaluations"]
    close_pools()


def test_an_unknown_kernel_or_a_missing_numba_is_said_in_words(monkeypatch):
    with pytest.raises(KdhError, match="kernel must be one of numpy, numba, got 'c'"):
        check_kernel("c")
    monkeypatch.setattr(hooke_jeeves_kernel, "available", lambda: False)
    with pytest.raises(KdhError, match=r'needs numba: pip install "kdh_kb\[fast\]"'):
        check_kernel("numba")
    assert check_kernel("numpy") == "numpy"


def test_optimize_with_the_compiled_kernel_gives_the_numpy_kernels_answer():
    from kdh_kb.io.taskfile import load_task
    from kdh_kb.optimization.optimize import optimize
    from kdh_kb.resources import find_task

    task = load_task(find_task("peg_in_hole"))
    kw = dict(solver="parallel-hooke-jeeves", starts=16, workers=1)
    numpy_answer = optimize(task.grasp, task.force_area.vertices, **kw)
    compiled = optimize(task.grasp, task.force_area.vertices, kernel="numba", **kw)
    assert compiled.details["kernel"] == "numba" and numpy_answer.details["kernel"] == "numpy"
    assert np.array_equal(compiled.lam, numpy_answer.lam) and compiled.value == numpy_answer.value
    assert compiled.success and compiled.status == numpy_answer.status
