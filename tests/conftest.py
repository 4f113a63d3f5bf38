import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless everywhere

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "tasks"
PEG = TASKS / "peg_in_hole.yaml"
os.environ.setdefault("MPLBACKEND", "Agg")
