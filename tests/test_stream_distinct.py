"""The stream works on the bitwise-distinct wrenches of W: every vertex is bit for bit its distinct row, the map
follows W when it changes (in place, by one ulp, in its last row along a motion), and no vertex whose wrench
differs from its distinct row's can pass unchecked."""
import dataclasses

import numpy as np
import pytest
from conftest import PEG
from hypothesis import given, settings
from hypothesis import strategies as st

from kdh_kb.io.taskfile import load_task
from kdh_kb.optimization.check import EQ_RTOL
from kdh_kb.optimization.optimize import optimize
from kdh_kb.optimization.result import LazyOptResult
from kdh_kb.optimization.stream import DistinctRows, MarginStream, distinct_rows
from tests.test_stream_kernel import KERNEL_PARAMS


def row_bytes(W):
    W = np.ascontiguousarray(W, dtype=float)
    return [W[i].tobytes() for i in range(len(W))]


def assert_is_the_map_of(rows, W):
    """W_d[inv] is W bit for bit, first is each distinct row's first occurrence, the distinct rows differ."""
    keys, keys_d = row_bytes(W), row_bytes(rows.W_d)
    assert [keys_d[i] for i in rows.inv] == keys
    assert [keys.index(k) for k in keys_d] == rows.first.tolist()
    assert len(set(keys_d)) == len(keys_d) == len(set(keys))


VALUES = [0.0, -0.0, 1.0, np.nextafter(1.0, 2.0), -320.0, 550.0]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(1, 7), st.lists(st.tuples(st.integers(0, 6), st.integers(0, 2),
                                                                st.sampled_from(VALUES)), max_size=4)),
                min_size=1, max_size=6),
       st.integers(0, 2 ** 32 - 1))
def test_the_kept_map_is_the_fresh_map_after_every_change(changes, seed):
    """W drawn from a few values (0.0 and -0.0, 1 and its next float), then changed row by row, in place or as
    a new array, or replaced by another shape: after every update the kept map is a fresh map of W."""
    rng = np.random.default_rng(seed)
    rows, W = DistinctRows(), None
    for n_rows, edits in changes:
        if W is None or n_rows != len(W):
            W = rng.choice(VALUES, size=(n_rows, 3))
        else:
            W = W if rng.integers(2) else W.copy()           # changed in place, or a new array
        for i, j, value in edits:
            W[i % len(W), j] = value
        rows.update(W)
        assert_is_the_map_of(rows, W)
        fresh = distinct_rows(W)
        assert np.array_equal(rows.first, fresh[1]) and np.array_equal(rows.inv, fresh[2])


def test_the_motion_s_last_row_is_placed_alone():
    """W = [the force area; the move's wrench at t], the last row new at every step: the area's distinct rows are
    kept, one row is placed; the same bytes keep everything."""
    area = load_task(PEG).force_area.vertices
    rows = DistinctRows()
    assert rows.update(np.vstack([area, [1.0, 0, 0, 0, 0, 0]])) == 0
    for t in (2.0, 3.0, 550.0):
        W = np.vstack([area, [t, 0, 0, 0, 0, 0]])
        assert rows.update(W) == 8 and len(rows.first) == (8 if t == 550.0 else 9)
        assert_is_the_map_of(rows, W)
        assert rows.update(W.copy()) == len(rows.first)


def peg():
    task = load_task(PEG)
    return task.grasp, task.force_area.vertices.copy()


def assert_as_optimize(r, g, W):
    ref = optimize(g, W.copy())
    assert (r.success, r.status) == (ref.success, ref.status)
    assert np.abs(r.lam - ref.lam).max() <= 1e-9 * max(1.0, np.abs(ref.lam).max())
    assert [(e["row"], e["vertex"]) for e in r.binding] == [(e["row"], e["vertex"]) for e in ref.binding]
    return ref


def unbalanced(g, W, F):
    """|G f_k + w_k| of every vertex, relative to EQ_RTOL max|f_k|."""
    return (np.abs(F @ g.G.T + W).max(axis=1) / (EQ_RTOL * np.abs(F).max(axis=1))).max()


def test_a_wrench_changed_in_place_is_seen():
    """The peg's vertex 33 is a copy of vertex 32; the same W array changed in place between steps: 1.2 times
    the load (feasible, another lambda), then 100 times (infeasible at that vertex): each step is optimize()'s
    answer for the changed W, and its forces balance the changed wrench."""
    g, W = peg()
    stream = MarginStream(g)
    first = stream.solve(g, W)
    for scale, feasible in ((1.2, True), (100.0, False)):
        W[33] = scale * W[32]
        r = stream.solve(g, W)
        ref = assert_as_optimize(r, g, W)
        assert ref.success == feasible and len(stream.wrenches.first) == 9
        assert stream.wrenches.inv[33] != stream.wrenches.inv[32]
        assert unbalanced(g, W, r.F) <= 1.0
    assert first.success and not np.allclose(first.lam, optimize(g, W).lam)


def test_a_one_ulp_neighbour_is_a_vertex_of_its_own():
    """Vertex 33's f_x moved by one ulp: a ninth distinct wrench, whose forces are its own (they balance it, not
    vertex 32's wrench), and the answer is optimize()'s."""
    g, W = peg()
    stream = MarginStream(g)
    stream.solve(g, W)
    W[33, 0] = np.nextafter(W[33, 0], np.inf)
    r = stream.solve(g, W)
    assert_as_optimize(r, g, W)
    rows = stream.wrenches
    assert len(rows.first) == 9 and 33 in rows.first
    assert rows.W_d[rows.inv[33]].tobytes() == W[33].tobytes() != W[32].tobytes()
    assert unbalanced(g, W, r.F) <= 1.0


@pytest.mark.parametrize("kernel", KERNEL_PARAMS)
def test_a_changed_vertex_never_passes_on_its_old_wrench_s_check(kernel):
    """A solver that answers the last W's optimum after vertex 33's wrench was changed in place to 100 times
    vertex 32's: had the stream kept the old map, vertex 33 would carry vertex 32's forces and pass; it is its
    own distinct row, its forces break the pyramids, and the answer fails the check at vertex 33."""
    g, W = peg()
    stream = MarginStream(g, kernel=kernel)
    stream.solve(g, W)
    good = stream.solve(g, W)                         # from the active sets: the solver's lambda as it is
    last = stream.solver.last
    stream.solver.solve = lambda A, b, s: dataclasses.replace(last)
    W[33] = 100.0 * W[32]
    r = stream.solve(g, W)
    assert np.array_equal(r.lam, good.lam)
    assert not isinstance(r, LazyOptResult) and not r.success and r.status == "failed check"
    assert "the worst: vertex 33" in r.message


@pytest.mark.parametrize("kernel", KERNEL_PARAMS)
def test_every_vertex_carries_its_distinct_wrench_s_forces_bit_for_bit(kernel):
    """The forces and torques the stream returns for every vertex are its distinct row's (the product's copy of
    f_k is f_k's bits; the compiled kernel's copy too), and they are f_p(w_k) + N lambda recomputed for each
    vertex on its own."""
    g, W = peg()
    stream = MarginStream(g, kernel=kernel)
    r = stream.solve(g, W)
    first, inv = stream.wrenches.first, stream.wrenches.inv
    assert np.array_equal(r.F, r.F[first][inv]) and np.array_equal(r.tau, r.tau[first][inv])
    assert kernel == "numba" or np.array_equal(r.F, stream.F_d[inv])
    assert r.F.shape == (64, g.m) and r.tau.shape == (64, g.D.shape[0])
    assert np.allclose(r.F, g.manipulation_force(W) + r.lam @ g.N.T, rtol=0, atol=1e-12 * np.abs(r.F).max())
    assert np.allclose(r.tau, r.F @ g.D.T, rtol=0, atol=1e-12 * np.abs(r.tau).max())


def test_a_step_grasp_with_other_limits_is_refused_never_checked_against_the_first_grasps_rows():
    """The rows and bounds are the first grasp's: a step grasp whose friction, force limits or torque limits
    differ is refused (the first grasp's rows once passed forces that the step's own rows reject)."""
    from kdh_kb.errors import GraspError

    task = load_task(PEG)
    g, W = task.grasp, task.force_area.vertices
    stream = MarginStream(g)
    assert stream.solve(g, W).success
    for change in (dict(mu_t=0.2), dict(f_max=6000.0)):
        g2 = dataclasses.replace(g, contacts=[dataclasses.replace(c, **change) for c in g.contacts])
        assert not optimize(g2, W).success             # the step's own rows reject the first grasp's forces
        with pytest.raises(GraspError, match="limits changed"):
            stream.solve(g2, W)
    g3 = dataclasses.replace(g)
    g3.tau_max = np.asarray(g.tau_max) * 0.5
    with pytest.raises(GraspError, match="limits changed"):
        stream.solve(g3, W)
    assert stream.solve(g, W).success                  # the stream's own grasp still goes through


def test_a_wrench_array_refused_at_conversion_leaves_no_stale_map():
    """A W that cannot be taken as float (a complex W under warnings-as-errors) is refused before the map
    changes, so the next call cannot take it for the W seen last and reuse that W's forces."""
    import warnings

    task = load_task(PEG)
    g, W0 = task.grasp, task.force_area.vertices
    stream = MarginStream(g)
    stream.solve(g, W0)
    Wc = (3.0 * W0).astype(complex)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for _ in range(2):
            with pytest.raises(Warning):
                stream.solve(g, Wc)
    r = stream.solve(g, 3.0 * W0)
    assert np.abs(r.F @ g.G.T + 3.0 * W0).max() <= EQ_RTOL * np.abs(r.F).max()
