"""Batch jobs: sweeps, worker processes or Dask, the results file, summaries."""
