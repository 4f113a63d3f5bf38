"""Batch jobs: sweeps, worker processes or Dask, the results file, summaries.

Modules, each importing only those above it:

- ``base``: the batch's errors and the time-limit check (all a helper's launch needs);
- ``keys``: key paths into task data;
- ``jobs``: content hashes, job kinds, sweep expansion, job loading;
- ``checked``: each task section's schema check once per content, a document's JSON text in one pass;
- ``worker``: the helper process (``python -m kdh_kb.batch.worker``) and its parent's handle;
- ``chunks``: the size of a Dask chunk in seconds of work, and the chunk sealed for the trip;
- ``feeder``: the helpers of one Dask worker, fed from one queue by all its tasks at once;
- ``dask_backend``: chunks of jobs on a Dask cluster, through helpers kept by each Dask worker;
- ``backends``: serial, a local pool of helpers, and the Dask back-end;
- ``results``: the JSON-lines results file (lock, resume, records);
- ``summary``: statistics, thresholds, table, CSV, plot;
- ``run``: ``run_batch`` and its progress bar.

The names below are imported on first use, so that the helper process (``python -m
kdh_kb.batch.worker``) imports only what it needs, and only once.
"""
from __future__ import annotations

import importlib

HOMES = {
    # backends.py
    "LocalPool": "backends",
    "run_serial": "backends",
    # dask_backend.py
    "dask_client": "dask_backend",
    "run_dask": "dask_backend",
    # jobs.py
    "BatchError": "base",
    "BatchInterrupted": "base",
    "KIND_FUNCTIONS": "base",
    "canonical_json": "jobs",
    "check_options": "jobs",
    "expand_sweep": "jobs",
    "get_key": "keys",
    "job_hash": "jobs",
    "load_jobs": "jobs",
    "parameter_axes": "jobs",
    "random_points": "jobs",
    "read_yaml": "jobs",
    "resolve_kind": "jobs",
    "set_key": "keys",
    "task_job": "jobs",
    # results.py
    "ResultsFile": "results",
    "STATUSES": "results",
    "describe_skipped": "results",
    "iter_records": "results",
    "read_records": "results",
    "record_line": "results",
    "slim_record": "results",
    "strip_timing": "results",
    "streamed_slim": "results",
    "summary_records": "results",
    # run.py
    "Progress": "run",
    "run_batch": "run",
    # summary.py
    "binned_success": "summary",
    "default_figures": "summary",
    "format_table": "summary",
    "table_legend": "summary",
    "format_value": "summary",
    "plot_summary": "summary",
    "record_success": "summary",
    "summarize": "summary",
    "thresholds": "summary",
    "write_csv": "summary",
    # worker.py
    "BLAS_THREAD_VARS": "worker",
    "WorkerProcess": "worker",
    "execute_job": "worker",
}
__all__ = sorted(HOMES)



def __getattr__(name):
    home = HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'kdh_kb.batch' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"kdh_kb.batch.{home}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(HOMES))
