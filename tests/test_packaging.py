"""rules/ and tasks/ stay at the top level but must ship inside the package (a plain `pip install .`)."""
import subprocess
import sys
import zipfile

from conftest import ROOT


def test_plain_install_ships_and_finds_rules_and_tasks(tmp_path):
    wheels, target = tmp_path / "wheels", tmp_path / "site"
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(ROOT)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    wheel = next(wheels.glob("kdh_kb-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    assert "kdh_kb/tasks/peg_in_hole.yaml" in names
    assert "kdh_kb/py.typed" in names      # the typed layers say so to a type checker (PEP 561)
    for f in sorted(p.name for p in (ROOT / "tasks" / "hands").iterdir() if p.suffix in (".yaml", ".urdf", ".xml",
                                                                                           ".stl", ".py")):
        assert f"kdh_kb/tasks/hands/{f}" in names      # hands from files, their meshes and the mesh script
    for clp in sorted(p.name for p in (ROOT / "rules").glob("*.clp")):
        assert f"kdh_kb/rules/{clp}" in names
    # a non-editable install, used from outside the source tree, finds the bundled files
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target),
                        str(wheel)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    code = ("import kdh_kb.resources as R, sys; "
            "assert str(R.tasks_dir()).startswith(sys.argv[1]), R.tasks_dir(); "
            "assert (R.tasks_dir() / 'peg_in_hole.yaml').exists(); "
            "from kdh_kb.cli.main import main; sys.exit(main(['validate', 'peg_in_hole']))")
    r = subprocess.run([sys.executable, "-c", code, str(target)], capture_output=True, text=True, cwd=tmp_path,
                       env={"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"})
    assert r.returncode == 0, r.stdout + r.stderr
    assert "valid" in r.stdout
