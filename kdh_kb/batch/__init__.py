"""Batch jobs: sweeps, worker processes or Dask, the results file, summaries.

Modules, each importing only those above it:

- ``jobs``: key paths into task data, content hashes, job kinds, sweep expansion, job loading;
- ``worker``: the helper process (``python -m kdh_kb.batch.worker``) and its parent's handle;
- ``backends``: serial, a local pool of helpers, Dask;
- ``results``: the JSON-lines results file (lock, resume, records);
- ``summary``: statistics, thresholds, table, CSV, plot;
- ``run``: ``run_batch`` and its progress bar.
"""
from kdh_kb.batch.backends import LocalPool, dask_client, run_dask, run_serial
from kdh_kb.batch.jobs import (
    KIND_FUNCTIONS,
    BatchError,
    BatchInterrupted,
    canonical_json,
    check_options,
    expand_sweep,
    get_key,
    job_hash,
    load_jobs,
    parameter_axes,
    random_points,
    read_yaml,
    resolve_kind,
    set_key,
    task_job,
)
from kdh_kb.batch.results import (
    STATUSES,
    ResultsFile,
    describe_skipped,
    iter_records,
    read_records,
    record_line,
    slim_record,
    strip_timing,
)
from kdh_kb.batch.run import Progress, run_batch
from kdh_kb.batch.summary import (
    binned_success,
    default_figures,
    format_table,
    format_value,
    plot_summary,
    record_success,
    summarize,
    thresholds,
    write_csv,
)
from kdh_kb.batch.worker import BLAS_THREAD_VARS, WorkerProcess, execute_job

__all__ = [
    "BLAS_THREAD_VARS", "KIND_FUNCTIONS", "STATUSES", "BatchError", "BatchInterrupted", "LocalPool", "Progress",
    "ResultsFile", "WorkerProcess", "binned_success", "canonical_json", "check_options", "dask_client",
    "default_figures", "describe_skipped", "execute_job", "expand_sweep", "format_table", "format_value", "get_key",
    "iter_records", "job_hash",
    "load_jobs", "parameter_axes", "plot_summary", "random_points", "read_records", "read_yaml", "record_line",
    "record_success", "resolve_kind", "run_batch", "run_dask", "run_serial", "set_key", "slim_record",
    "strip_timing", "summarize", "task_job", "thresholds", "write_csv",
]
