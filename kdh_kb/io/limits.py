"""The stated limits of every input: what a task file, sweep spec or option may ask for.

Each limit bounds time or memory before any work starts, and every refusal names the limit it hit
(docs/task-files.md, "Limits").  They are far above what the bundled tasks use (in brackets).
"""
from __future__ import annotations

import os

MAX_SOURCE_BYTES = 4 * 2**20     # bytes read from one task file or sweep spec (a few KB)
MAX_DEPTH = 64                   # nesting of mappings and lists, aliases included (6)
MAX_NODES = 100_000              # YAML nodes after anchors and aliases are expanded (about 400)
MAX_MAGNITUDE = 1e100            # largest |number| (1.5e6); squares and cubes of it stay finite
MIN_MAGNITUDE = 1e-100           # smallest non-zero |number| (0.01); its reciprocal stays finite
MAX_INTEGER = 2**63 - 1          # largest |whole number| (a seed, a count); larger ones are written as floats
MAX_SWEEP_JOBS = 10_000          # jobs of one sweep (bases x grid points, or samples) (200)
MAX_SIMULATOR_STEPS = 1_000_000  # force simulator: depth steps x tolerance samples (9375)
MAX_DEPTH_STEPS = 100_000        # force simulator: commanded depths of one insertion (125)
MAX_MOTION_STEPS = 1_000_000     # motions: steps of all moves together (1150)
MAX_HJ_STARTS = 10_000           # parallel Hooke-Jeeves start points (8)
MAX_TIMEOUT = 1e6                # seconds per job (120)
MAX_SEED = 2**63 - 1             # random seeds are 0 .. MAX_SEED
EPS0_RTOL = 1e-9                 # planner.eps0 >= EPS0_RTOL * the largest f_max (0.01 vs 1e-5)


def max_workers():
    """Processes a command may start: the machine's cores (files and options are capped by it).

    Returns
    -------
    int
        ``os.cpu_count()``, at least 1.
    """
    return max(1, os.cpu_count() or 1)
