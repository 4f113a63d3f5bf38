"""Batch jobs of the real kinds: the friction sweep's threshold against an independent feasibility LP,
and plan / optimize documents from worker processes equal to the document functions run here."""
import copy

import numpy as np
import pytest
from conftest import TASKS
from scipy.optimize import linprog

from kdh_kb import batch
from kdh_kb.io.sweep import parse_key_path
from kdh_kb.io.taskfile import build_task

MU_KEY = "contacts[*].mu_t"


def holds(task):
    """Is there one lambda with f_k = f_p(w_k) + N lambda inside every PF contact's inscribed pyramid
    (|f_x|, |f_y| <= mu/sqrt(2) (-f_z)), under f_max and within the joint torque limits, for every
    force-area vertex w_k?  Written out here, row by row, independently of kdh_kb.optimization."""
    g = task.grasp
    F_p = g.manipulation_force(task.force_area.vertices)          # (K, m)
    rows, rhs = [], []                                             # rows @ f >= rhs
    for c, sl in zip(g.contacts, g.slices):
        assert c.model == "PF"
        mu = c.mu_t / np.sqrt(2.0)
        for a in ([0, 0, -1.0], [1, 0, -mu], [-1, 0, -mu], [0, 1, -mu], [0, -1, -mu], [0, 0, 1.0]):
            r = np.zeros(g.N.shape[0])
            r[sl] = a
            rows.append(r)
            rhs.append(-c.f_max if a == [0, 0, 1.0] else 0.0)
    for j in range(len(g.tau_min)):
        rows += [g.D[j], -g.D[j]]
        rhs += [g.tau_min[j], -g.tau_max[j]]
    H, h = np.array(rows), np.array(rhs)
    A = np.vstack([H @ g.N for _ in F_p])                          # (K r, ndim)
    b = np.concatenate([h - H @ f for f in F_p])
    res = linprog(np.zeros(g.ndim), A_ub=-A, b_ub=-b, bounds=[(None, None)] * g.ndim, method="highs")
    assert res.status in (0, 2), res.message
    return res.status == 0


def test_friction_sweep_threshold_matches_an_independent_lp(tmp_path):
    jobs, (spec,) = batch.load_jobs([TASKS / "sweep_peg_friction.yaml"])
    out = tmp_path / "fr.jsonl"
    counts = batch.run_batch(jobs, out, workers=2, progress=False)
    assert counts["ok"] == len(jobs) == 30
    records = batch.read_records(out)
    for r in records:       # every job's verdict is the independent feasibility of its task
        task = build_task(copy.deepcopy(jobs[r["index"]]["data"]), jobs[r["index"]]["path"])
        assert batch.record_success(r) == holds(task), r["params"]
    rows, _ = batch.summarize(records, [MU_KEY], ["value"])
    (t,) = batch.thresholds(rows, [MU_KEY], MU_KEY)
    # the critical friction coefficient by bisection on the independent LP
    base = jobs[0]["data"]

    def holds_at(mu):
        d = batch.set_key(copy.deepcopy(base), parse_key_path(MU_KEY), float(mu))
        return holds(build_task(d, jobs[0]["path"]))
    lo, hi = 0.02, 0.6
    assert not holds_at(lo) and holds_at(hi)
    while hi - lo > 1e-5:
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if holds_at(mid) else (mid, hi)
    grid = np.linspace(0.02, 0.6, 30)
    assert t["monotone"]
    assert t["smallest_success"] == pytest.approx(grid[grid >= hi][0])
    assert t["largest_failure"] == pytest.approx(grid[grid < lo][-1])
    # the margin changes sign at the threshold
    by_mu = {r[MU_KEY]: r["value"] for r in rows}
    assert by_mu[t["smallest_success"]] >= 0 > by_mu[t["largest_failure"]]


@pytest.mark.parametrize("kind", ["plan", "optimize"])
def test_worker_documents_equal_the_in_process_documents(tmp_path, kind):
    """Each worker process has its own CLIPS environment; its documents are those computed here."""
    spec = tmp_path / "s.yaml"
    spec.write_text(f"""sweep: s
base: {TASKS / 'peg_in_hole.yaml'}
kind: {kind}
parameters:
  - key: {MU_KEY}
    values: [0.1, 0.3]
""")
    jobs, _ = batch.load_jobs([spec])
    batch.run_batch(jobs, tmp_path / "w.jsonl", workers=2, progress=False)
    batch.run_batch(jobs, tmp_path / "s.jsonl", workers=0, progress=False)
    w = {r["hash"]: r for r in batch.read_records(tmp_path / "w.jsonl")}
    s = {r["hash"]: r for r in batch.read_records(tmp_path / "s.jsonl")}
    assert set(w) == set(s) == {j["hash"] for j in jobs}
    assert {r["status"] for r in w.values()} == {"ok"}
    assert sorted(r["result"]["success"] for r in w.values()) == [False, True]   # mu 0.1 fails, 0.3 holds
    for h in w:
        assert batch.strip_timing(w[h]) == batch.strip_timing(s[h])
        assert w[h]["worker"] != s[h]["worker"]
