"""kdh_kb: knowledge-based grasp planning and grasp force computation for dextrous multi-finger hands.

Layers, lowest first; each imports only from the layers before it (checked by import-linter,
see ``[tool.importlinter]`` in pyproject.toml):
math -> models -> planning | optimization | motion | peg -> knowledge -> io -> documents
-> viz | batch -> cli | bench.
"""
__version__ = "0.1.0"


def __getattr__(name):
    """``kdh_kb.verify``: the MuJoCo check (kdh_kb.documents.verify.verify), imported on first use."""
    if name == "verify":
        from kdh_kb.documents.verify import verify
        return verify
    raise AttributeError(f"module 'kdh_kb' has no attribute {name!r}")
