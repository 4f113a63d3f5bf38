"""Job kinds for the batch tests (imported by the helper processes through PYTHONPATH; no tests here).

``mixed_document`` is the grasp document except for two friction values chosen by the sweep:
mu_t = 0.5 raises, mu_t = 0.7 sleeps far past any test's time limit, mu_t = 0.9 kills its process.
"""
import os
import time

from kdh_kb.documents.grasp import grasp_document


def mixed_document(task):
    mu = task.grasp.contacts[0].mu_t
    if mu == 0.5:
        raise ValueError("mu_t 0.5 is refused on purpose")
    if mu == 0.7:
        time.sleep(60)
    if mu == 0.9:
        os._exit(3)
    return grasp_document(task)


def sleepy_document(task, seconds=0.05):
    time.sleep(seconds)
    return {"mu": task.grasp.contacts[0].mu_t, "success": task.grasp.contacts[0].mu_t >= 0.3}


def env_document(task):
    return {"blas_threads": [os.environ.get(v) for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                                                         "MKL_NUM_THREADS")]}


def noisy_document(task):
    print("chatter on stdout")                  # what a library or CLIPS might print
    os.write(1, b"raw chatter on fd 1\n")
    return {"quiet": True}


def touch_document(task, path):
    """Creates the file ``path``: the consent tests check that it never exists without --allow-code."""
    with open(path, "w") as fh:
        fh.write("ran\n")
    return {"touched": path}


def marked_document(task, folder, seconds=60.0):
    """Leaves a file named after this helper's PID in ``folder`` (so a test knows the job is running),
    then sleeps."""
    from pathlib import Path

    Path(folder, str(os.getpid())).write_text("running\n")
    time.sleep(seconds)
    return {"slept": seconds}


def malloc_env_document(task):
    return {v: os.environ.get(v) for v in ("MALLOC_TRIM_THRESHOLD_", "MALLOC_MMAP_THRESHOLD_")}


def refault_document(task, megabytes=64):
    """Minor page faults of filling a fresh ``megabytes`` MB array, after one of the same size was filled
    and freed in this process (what a job's big temporaries cost the next job).  numpy's transparent huge
    pages are turned off here, so that each 4 kB page mapped afresh is one fault."""
    import resource

    import numpy as np
    from numpy._core import multiarray

    multiarray._set_madvise_hugepage(False)
    n = megabytes * (1 << 20) // 8
    np.ones(n).sum()
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    np.ones(n).sum()
    return {"faults": resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before, "pages": n * 8 // 4096}
