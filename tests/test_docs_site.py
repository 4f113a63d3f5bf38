"""The API reference (mkdocs + mkdocstrings, the docs extra) builds from the docstrings in strict mode."""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_api_reference_builds_strict_with_every_public_function(tmp_path):
    pytest.importorskip("mkdocs", reason="mkdocs is in the docs extra (pip install -e '.[docs]')")
    pytest.importorskip("mkdocstrings", reason="mkdocstrings is in the docs extra (pip install -e '.[docs]')")
    exe = shutil.which("mkdocs") or str(Path(sys.executable).with_name("mkdocs"))
    site = tmp_path / "site"
    run = subprocess.run([exe, "build", "--strict", "--site-dir", str(site)], cwd=ROOT, capture_output=True,
                         text=True)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert "WARNING" not in run.stderr, run.stderr[-3000:]
    html = (site / "reference" / "index.html").read_text()
    from kdh_kb import api
    for name in api.__all__:
        assert f'id="kdh_kb.api.{name}"' in html, name
