import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "tasks"
PEG = TASKS / "peg_in_hole.yaml"
os.environ.setdefault("MPLBACKEND", "Agg")   # headless everywhere; matplotlib stays optional (plot extra)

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
