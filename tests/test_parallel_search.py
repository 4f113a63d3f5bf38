"""Section 8's parallel search: the vectorised multi-start Hooke-Jeeves follows the serial search start by
start, and the parallel back-ends give the same answer for the same seed whatever the number of workers."""
from __future__ import annotations

import pickle

import numpy as np
import pytest

from kdh_kb.io.taskfile import load_task
from kdh_kb.optimization import hooke_jeeves_kernel, parallel_dask, parallel_search
from kdh_kb.optimization.constraints import constraint_system, lambda_system, robust_rhs, row_scales
from kdh_kb.optimization.hooke_jeeves import hooke_jeeves
from kdh_kb.optimization.hooke_jeeves_batch import (
    MarginRows,
    hooke_jeeves_many,
    margin_function_exact,
    margin_values,
    scaled_rows,
)
from kdh_kb.optimization.lp import margin_lp
from kdh_kb.optimization.parallel_search import close_pools, parallel_hooke_jeeves, region_starts, regions
from kdh_kb.resources import find_task


def peg_rows():
    task = load_task(find_task("peg_in_hole"))
    cs = constraint_system(task.grasp)
    A, B = lambda_system(task.grasp, task.force_area.vertices, cs)
    b, _ = robust_rhs(B)
    return A, b, row_scales(A, b, "geometric", cs.H)


def in_process_client(distributed, workers, threads):
    """A Dask client of a cluster in this process (a free port for its dashboard: none would still take 8787)."""
    return distributed.Client(n_workers=workers, threads_per_worker=threads, processes=False,
                              dashboard_address="127.0.0.1:0")


def random_rows(seed, ndim=6, rows=40):
    """A random max-min problem with a bounded optimum: rows whose normals surround the origin."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(rows, ndim))
    return A, rng.normal(size=rows) - 3.0, np.linalg.norm(A, axis=1)


@pytest.mark.parametrize("problem", ["peg", "random0", "random1"])
@pytest.mark.parametrize("kept_buffers", [False, True])
def test_every_start_follows_the_serial_search(problem, kept_buffers):
    A, b, s = peg_rows() if problem == "peg" else random_rows(int(problem[-1]))
    A_s, b_s = scaled_rows(A, b, s)
    rng = np.random.default_rng(7)
    R = 2000.0 if problem == "peg" else 5.0
    X0 = rng.uniform(-R, R, size=(24, A.shape[1]))
    step, tol, max_iter = R / 4, 1e-9 * R, 3000
    F = MarginRows(A_s, b_s) if kept_buffers else (lambda X: margin_values(A_s, b_s, X))
    many = hooke_jeeves_many(F, X0, step=step, tol=tol, max_iter=max_iter)
    f = margin_function_exact(A, b, s)
    for k, x0 in enumerate(X0):
        one = hooke_jeeves(f, x0, step=step, tol=tol, max_iter=max_iter)
        assert np.allclose(many.x[k], one.x, rtol=0, atol=1e-12 * R)
        assert abs(many.value[k] - one.value) <= 1e-12 * max(1.0, abs(one.value))
        assert (many.iterations[k], many.evaluations[k], many.reason[k]) == (one.iterations, one.evaluations,
                                                                             one.reason)


def test_a_budget_stop_is_the_serial_one():
    A, b, s = random_rows(3)
    A_s, b_s = scaled_rows(A, b, s)
    X0 = np.random.default_rng(1).normal(scale=5.0, size=(10, 6))
    many = hooke_jeeves_many(lambda X: margin_values(A_s, b_s, X), X0, step=1.0, tol=1e-12, max_iter=7)
    f = margin_function_exact(A, b, s)
    for k, x0 in enumerate(X0):
        one = hooke_jeeves(f, x0, step=1.0, tol=1e-12, max_iter=7)
        assert (many.iterations[k], many.reason[k]) == (one.iterations, one.reason) == (one.iterations,
                                                                                        "iteration budget spent")
        assert np.array_equal(many.x[k], one.x)


def test_a_step_per_coordinate_and_a_zero_budget_are_the_serial_ones():
    A, b, s = random_rows(5)
    A_s, b_s = scaled_rows(A, b, s)
    X0 = np.random.default_rng(3).normal(scale=5.0, size=(12, 6))
    step = np.array([2.0, 0.5, 1.0, 0.25, 3.0, 1.5])
    f = margin_function_exact(A, b, s)
    for max_iter in (0, 400):
        many = hooke_jeeves_many(MarginRows(A_s, b_s), X0, step=step, tol=1e-9, max_iter=max_iter)
        for k, x0 in enumerate(X0):
            one = hooke_jeeves(f, x0, step=step, tol=1e-9, max_iter=max_iter)
            assert np.array_equal(many.x[k], one.x) and many.value[k] == one.value
            assert (many.iterations[k], many.evaluations[k], many.reason[k], many.step[k]) == (
                one.iterations, one.evaluations, one.reason, one.step)


def test_the_kept_buffer_margin_has_the_bits_of_the_reference_for_every_batch_size():
    A, b, s = random_rows(4)
    A_s, b_s = scaled_rows(A, b, s)
    F = MarginRows(A_s, b_s)
    X = np.random.default_rng(2).normal(scale=4.0, size=(50, 6))
    for k in (50, 1, 7, 50, 2):                      # a smaller batch after a larger one reuses the buffers
        assert np.array_equal(F(X[:k]), margin_values(A_s, b_s, X[:k]))
    again = pickle.loads(pickle.dumps(F))
    assert np.array_equal(again(X), margin_values(A_s, b_s, X)) and again._acc.shape[0] == 50
    assert len(pickle.dumps(F)) == len(pickle.dumps(MarginRows(A_s, b_s)))   # the scratch is not shipped
    assert np.all(MarginRows(np.zeros((0, 6)), np.zeros(0))(X[:3]) == np.inf)


def test_the_batch_margin_is_the_lp_margin_at_its_optimum():
    A, b, s = peg_rows()
    lam, value = margin_lp(A, b, s).solve()[1][:-1], margin_lp(A, b, s).solve()[1][-1]
    A_s, b_s = scaled_rows(A, b, s)
    assert margin_values(A_s, b_s, lam[None, :])[0] == pytest.approx(value, rel=1e-9)


def test_same_answer_for_every_backend_and_worker_count(monkeypatch):
    A, b, s = peg_rows()
    kw = dict(center=np.zeros(3), half_width=3000.0, starts=16, seed=5, max_iter=2000)
    one = parallel_hooke_jeeves(A, b, s, workers=1, **kw)
    two = parallel_hooke_jeeves(A, b, s, workers=2, **kw)
    close_pools()
    assert one["backend"] == "serial" and two["backend"] == "processes"
    assert np.array_equal(one["x"], two["x"]) and one["value"] == two["value"]
    assert one["values"] == two["values"] and one["evaluations"] == two["evaluations"]
    distributed = pytest.importorskip("distributed", reason="Dask is in the dask extra")
    with in_process_client(distributed, 1, 2) as client:
        inline = parallel_hooke_jeeves(A, b, s, client=client, **kw)
        monkeypatch.setattr(parallel_dask, "SCATTER_BYTES", 0)     # the rows sent ahead to every worker
        scattered = parallel_hooke_jeeves(A, b, s, client=client, **kw)
    for dask in (inline, scattered):
        assert dask["backend"] == "dask"
        assert np.array_equal(one["x"], dask["x"]) and one["values"] == dask["values"]


def test_the_starts_of_a_smaller_search_are_among_those_of_a_larger_one():
    cells = regions(np.zeros(6), 5.0, 6)
    few, many = region_starts(cells, 32, seed=3), region_starts(cells, 256, seed=3)
    assert all(np.array_equal(X, Y[:len(X)]) for X, Y in zip(few, many))
    assert not np.array_equal(few[0], region_starts(cells, 32, seed=4)[0])
    for (lo, hi), X in zip(cells, many):
        assert np.all((X >= lo) & (X <= hi))


def test_the_best_value_never_falls_as_the_starts_grow():
    A, b, s = random_rows(2)
    kw = dict(center=np.zeros(6), half_width=5.0, seed=3, workers=1, max_iter=300)
    runs = [parallel_hooke_jeeves(A, b, s, starts=n, **kw) for n in (16, 48, 96)]
    for small, large in zip(runs, runs[1:]):
        assert all(v_large >= v_small for v_small, v_large in zip(small["values"], large["values"]))
        assert large["value"] >= small["value"]


def test_starts_stopped_by_the_budget_are_counted():
    A, b, s = random_rows(1)
    kw = dict(center=np.zeros(6), half_width=5.0, starts=32, seed=0, workers=1)
    assert parallel_hooke_jeeves(A, b, s, max_iter=3, **kw)["budget_spent"] == 32
    A, b, s = peg_rows()
    out = parallel_hooke_jeeves(A, b, s, center=np.zeros(3), half_width=3000.0, starts=16, seed=0, workers=1)
    assert out["budget_spent"] == 0 and out["starts"] == 16


def test_stalled_starts_and_the_gap_are_counted_against_the_exact_optimum():
    A, b, s = random_rows(2)
    opt = margin_lp(A, b, s).solve()[1][-1]
    out = parallel_hooke_jeeves(A, b, s, center=np.zeros(6), half_width=5.0, starts=32, seed=0, optimum=opt)
    A_s, b_s = scaled_rows(A, b, s)
    assert out["gap"] == pytest.approx(opt - out["value"]) and out["gap"] >= -1e-9
    assert out["value"] == pytest.approx(margin_values(A_s, b_s, out["x"][None, :])[0], rel=1e-12)
    assert 0 <= out["stalled"] <= out["starts"] == 32


def test_a_small_search_with_no_worker_count_stays_in_this_process(monkeypatch):
    A, b, s = peg_rows()
    kw = dict(center=np.zeros(3), half_width=3000.0, starts=16, seed=5, max_iter=2000)
    assert parallel_search.search_size(16, scaled_rows(A, b, s)[0].shape) < parallel_search.IN_PROCESS_BELOW
    here = parallel_hooke_jeeves(A, b, s, **kw)
    kept_pool = parallel_hooke_jeeves(A, b, s, pool=parallel_search.process_pool(2), **kw)
    asked = parallel_hooke_jeeves(A, b, s, workers=2, **kw)
    one_worker = parallel_hooke_jeeves(A, b, s, workers=1, pool=parallel_search.process_pool(1), **kw)
    monkeypatch.setattr(parallel_search, "IN_PROCESS_BELOW", 16 * 36 * 3)      # the same search, no longer small
    large = parallel_hooke_jeeves(A, b, s, pool=parallel_search.process_pool(2), **kw)
    close_pools()
    assert (here["backend"], here["workers"]) == ("serial", 1) and kept_pool["backend"] == "serial"
    assert (asked["backend"], asked["workers"]) == ("processes", 2)
    assert (one_worker["backend"], one_worker["workers"]) == ("processes", 1)     # a pool and a count: used
    assert (large["backend"], large["workers"]) == ("processes", 2)          # the kept pool's size
    for other in (kept_pool, asked, one_worker, large):
        assert np.array_equal(other["x"], here["x"]) and other["values"] == here["values"]


class _LostActor:
    """The handle of an actor whose worker no longer holds it (restarted at the same address): the worker
    answers every call with an error; through the scheduler's relay the call fails as a lost connection does."""

    key = "ChunkSearcher-no-longer-held"

    class _Call:
        def result(self):
            raise OSError("the worker holding the actor is gone")

    def search(self, *args):
        return self._Call()

    search_on_loop = search


@pytest.mark.parametrize("direct", [True, False])
def test_a_chunk_whose_actor_is_lost_is_searched_again_as_a_task(monkeypatch, direct):
    distributed = pytest.importorskip("distributed", reason="Dask is in the dask extra")
    A, b, s = peg_rows()
    kw = dict(center=np.zeros(3), half_width=3000.0, starts=16, seed=5, max_iter=2000)
    one = parallel_hooke_jeeves(A, b, s, workers=1, **kw)
    with in_process_client(distributed, 2, 1) as client:
        kept = parallel_hooke_jeeves(A, b, s, client=client, **kw)
        first = sorted(client.scheduler_info()["workers"])[0]
        assert parallel_dask.goes_direct(client, first)                           # an in-process worker
        assert type(parallel_dask._ACTORS[(client.id, first)]).__name__ == "Actor"     # made once, kept
        monkeypatch.setitem(parallel_dask._ACTORS, (client.id, first), _LostActor())
        if not direct:                                                            # through the scheduler
            monkeypatch.setattr(parallel_dask, "goes_direct", lambda client, address: False)
        again = parallel_hooke_jeeves(A, b, s, client=client, **kw)
        assert (client.id, first) not in parallel_dask._ACTORS                    # dropped: made anew next time
        anew = parallel_hooke_jeeves(A, b, s, client=client, **kw)
        assert type(parallel_dask._ACTORS[(client.id, first)]).__name__ == "Actor"
    for dask in (kept, again, anew):
        assert dask["backend"] == "dask" and dask["workers"] == 2
        assert np.array_equal(one["x"], dask["x"]) and one["values"] == dask["values"]


def test_small_chunks_are_searched_on_the_workers_loop_large_ones_in_the_actors_thread(monkeypatch):
    import threading

    distributed = pytest.importorskip("distributed", reason="Dask is in the dask extra")
    A, b, s = peg_rows()
    kw = dict(center=np.zeros(3), half_width=3000.0, starts=16, seed=5, max_iter=2000)
    one = parallel_hooke_jeeves(A, b, s, workers=1, **kw)
    where = []
    search = parallel_dask.ChunkSearcher.search
    monkeypatch.setattr(parallel_dask.ChunkSearcher, "search",       # in-process workers: the spy runs there
                        lambda self, payload: where.append(threading.current_thread().name) or search(self, payload))
    with in_process_client(distributed, 2, 1) as client:
        small = parallel_hooke_jeeves(A, b, s, client=client, **kw)
        on_loop, where[:] = list(where), []
        monkeypatch.setattr(parallel_dask, "ON_LOOP_BELOW", 0)                 # the same chunks, no longer small
        large = parallel_hooke_jeeves(A, b, s, client=client, **kw)
    assert len(on_loop) == len(where) == 2
    assert not any("Actor" in name for name in on_loop) and all("Actor" in name for name in where)
    for dask in (small, large):
        assert np.array_equal(one["x"], dask["x"]) and one["values"] == dask["values"]


def test_worker_processes_called_directly_and_through_the_scheduler_give_the_serial_answer(monkeypatch):
    pytest.importorskip("distributed", reason="Dask is in the dask extra")
    from kdh_kb.batch.backends import dask_client

    A, b, s = peg_rows()
    kw = dict(center=np.zeros(3), half_width=3000.0, starts=16, seed=5, max_iter=2000)
    one = parallel_hooke_jeeves(A, b, s, workers=1, **kw)
    client, cluster = dask_client(local=2)                # worker processes on loopback: messages over TCP
    try:
        workers = sorted(client.scheduler_info()["workers"])
        assert all(w.startswith("tcp://127.") and parallel_dask.goes_direct(client, w) for w in workers)
        direct = parallel_hooke_jeeves(A, b, s, client=client, **kw)
        kept = dict(parallel_dask._ACTORS)
        monkeypatch.setattr(parallel_dask, "goes_direct", lambda client, address: False)
        relayed = parallel_hooke_jeeves(A, b, s, client=client, **kw)
        assert all(parallel_dask._ACTORS[(client.id, w)] is kept[(client.id, w)] for w in workers)   # none lost
    finally:
        client.close()
        cluster.close()
    for dask in (direct, relayed):
        assert dask["backend"] == "dask" and dask["workers"] == 2
        assert np.array_equal(one["x"], dask["x"]) and one["values"] == dask["values"]


def test_an_error_in_the_search_on_a_worker_comes_back_to_the_caller():
    distributed = pytest.importorskip("distributed", reason="Dask is in the dask extra")
    A, b, s = peg_rows()
    with in_process_client(distributed, 1, 1) as client:
        with pytest.raises(ValueError, match="initial step must be positive"):     # raised on the worker
            parallel_hooke_jeeves(A, b, s, client=client, center=np.zeros(3), half_width=3000.0, starts=4,
                                  step=-1.0)


def test_per_vertex_searches_handed_out_whole_to_the_pool_give_the_answers_of_this_process(monkeypatch):
    from kdh_kb.optimization import direct_search
    from kdh_kb.optimization.optimize import optimize

    task = load_task(find_task("peg_in_hole"))
    g, W = task.grasp, task.force_area.vertices[::8]            # 8 vertices: 8 searches
    kw = dict(solver="parallel-hooke-jeeves", mode="per-vertex", starts=8, max_iter=2000)
    here = optimize(g, W, workers=1, **kw)
    handed_out = []
    solve_vertices = direct_search.solve_vertices
    monkeypatch.setattr(direct_search, "solve_vertices", lambda p, s: handed_out.append(len(p["B"])) or
                        solve_vertices(p, s))
    pooled = optimize(g, W, workers=2, **kw)
    close_pools()
    assert handed_out == [8]                                    # the pool searched them, not this process
    assert np.array_equal(here.lam, pooled.lam) and np.array_equal(here.vertex_values, pooled.vertex_values)
    assert (here.success, here.status, here.iterations) == (pooled.success, pooled.status, pooled.iterations)
    assert here.lam.shape == (8, 3) and len(set(map(tuple, here.lam))) > 1      # one lambda per vertex
    def cannot_pickle(obj):
        handed_out.append("pickled")
        raise TypeError("cannot pickle 'MjModel' object")

    monkeypatch.setattr(pickle, "dumps", cannot_pickle)        # a grasp that cannot be sent: searched here
    kept_here = optimize(g, W, workers=2, **kw)
    close_pools()
    assert handed_out == [8, 8, "pickled"] and np.array_equal(kept_here.lam, here.lam)


@pytest.mark.parametrize("rho, step, words", [(1.0, 0.5, "rho must lie in"), (0.0, 0.5, "rho must lie in"),
                                              (0.5, [0.5, 0.0], "initial step must be positive")])
def test_the_serial_search_and_both_kernels_refuse_a_bad_rho_or_step_in_the_same_words(rho, step, words):
    A_s, b_s = scaled_rows(*random_rows(0))
    X0 = np.zeros((3, A_s.shape[1]))
    step = step if np.isscalar(step) else np.resize(step, A_s.shape[1])
    with pytest.raises(ValueError, match=words):
        hooke_jeeves(lambda x: margin_values(A_s, b_s, x[None])[0], X0[0], step=step, rho=rho)
    with pytest.raises(ValueError, match=words):
        hooke_jeeves_many(MarginRows(A_s, b_s), X0, step=step, rho=rho)
    with pytest.raises(ValueError, match=words):
        hooke_jeeves_kernel.hooke_jeeves_compiled(A_s, b_s, X0, step=step, rho=rho)
