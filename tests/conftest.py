import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "tasks"
PEG = TASKS / "peg_in_hole.yaml"
os.environ.setdefault("MPLBACKEND", "Agg")   # headless everywhere; matplotlib stays optional (plot extra)

try:
    from hypothesis import settings
except ImportError:       # the test extra brings it; without it the property tests fail at their import
    pass
else:
    # every run draws the same examples (a fresh clone's run is this run); HYPOTHESIS_PROFILE=explore draws anew
    settings.register_profile("repeatable", derandomize=True)
    settings.register_profile("explore", derandomize=False)
    settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))

# The team's JSON contract checker lives in shared/, beside the repository (in CI's fresh clone too).
CONTRACT_CHECKER = next((p for p in (ROOT.parent / "shared" / "contract" / "check_contract.py",
                                     Path("/work/shared/contract/check_contract.py")) if p.exists()), None)


def contract_checker():
    """The shared checker as a module (``.check(doc, command) -> list of breaches``); skips, saying why,
    where shared/ is not beside the repository."""
    import importlib.util

    import pytest

    if CONTRACT_CHECKER is None:
        pytest.skip("the shared contract checker (../shared/contract/check_contract.py) is not beside the repo")
    spec = importlib.util.spec_from_file_location("check_contract", CONTRACT_CHECKER)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# Two PF fingers squeezing a sphere along x against a 900 mN push: the planner's closed-form fixture.
TWO_FINGERS = """
task: two_finger_squeeze
units: {length: mm, force: mN, moment: mN*mm, angle: deg}
object: {shape: sphere, radius: 20, position: [0, 0, 0]}
contacts:
  - {model: PF, point: [20, 0, 0], mu_t: 0.5, f_max: 1000}
  - {model: PF, point: [-20, 0, 0], mu_t: 0.5, f_max: 1000}
force_area:
  vertices:
    - [900, 0, 0, 0, 0, 0]
    - [0, 0, 0, 0, 0, 0]
planner: {grid: 201}
"""
