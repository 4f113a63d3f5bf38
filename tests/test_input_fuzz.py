"""Fuzzing the bundled task files and sweep specs: validate, grasp, plan and optimize run in-process through
``kdh_kb.cli.main.main``.  Never a traceback (an exception out of main fails the test), a refusal is exit 2
with one stderr line naming the file, and a file ``validate`` refuses is refused by every command."""
import contextlib
import copy
import io

import yaml
from conftest import TASKS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_input_numbers import leaves, numeric_leaves, replaced

from kdh_kb.cli.main import main
from kdh_kb.errors import TaskError
from kdh_kb.io.sweep import load_sweep_text
from kdh_kb.io.taskfile import load_yaml_with_lines

COMMANDS = ("validate", "grasp", "plan", "optimize")
REFUSED_TASKS = ["peg_in_hole", "four_finger_box", "peg_mixed_contacts", "bare_box_mixed", "peg_slippery",
                 "peg_in_hole_simulated"]
QUICK_TASKS = ["four_finger_box", "peg_mixed_contacts", "bare_box_mixed", "peg_slippery"]   # full runs stay short
TEXT = {name: (TASKS / f"{name}.yaml").read_text() for name in REFUSED_TASKS}
DATA = {name: load_yaml_with_lines(t)[0] for name, t in TEXT.items()}
FUZZ = settings(max_examples=60, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


NUMERIC = {name: [p for p, _ in numeric_leaves(d)] for name, d in DATA.items()}


def run(command, path):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([command, str(path)])
    return rc, err.getvalue()


def check_refused_everywhere(path):
    for command in COMMANDS:
        rc, err = run(command, path)
        assert rc == 2, (command, rc, err)
        assert err.strip().count("\n") == 0 and str(path) in err, (command, err)


BAD_NUMBER = st.sampled_from([float("nan"), float("inf"), float("-inf"), 10**400, -(10**401), 1e300])


@st.composite
def refused_text(draw):
    """Bytes of a bundled task mutated along one family that must be refused."""
    name = draw(st.sampled_from(REFUSED_TASKS))
    family = draw(st.sampled_from(["number", "byte", "utf16", "nesting", "alias", "tag", "keys"]))
    text = TEXT[name]
    if family == "number":            # a non-finite or overflowing number in any numeric field
        path = draw(st.sampled_from(NUMERIC[name]))
        return yaml.safe_dump(replaced(DATA[name], path, draw(BAD_NUMBER)), sort_keys=False).encode()
    if family == "byte":              # a NUL, a control character or an invalid UTF-8 byte anywhere
        pos = draw(st.integers(0, len(text)))
        bad = draw(st.sampled_from([b"\x00", b"\x07", b"\x1b", b"\xff", b"\xc3", b"\x80"]))
        return text[:pos].encode() + bad + text[pos:].encode()
    if family == "utf16":
        return text.encode(draw(st.sampled_from(["utf-16", "utf-16-le", "utf-16-be", "utf-32"])))
    if family == "nesting":
        depth = draw(st.integers(70, 1500))
        return (text + f"\nextra: {'[' * depth}{']' * depth}\n").encode()
    if family == "alias":
        return (text + draw(st.sampled_from(["\nextra: &a [1, *a]\n", "\nextra: &a {k: *a}\n",
                                             "\n" + _laughs()]))).encode()
    if family == "tag":
        line = draw(st.sampled_from([i for i, s in enumerate(text.splitlines()) if _numeric_value(s)]))
        lines = text.splitlines()
        key, _ = lines[line].split(":", 1)
        lines[line] = f"{key}: {draw(st.sampled_from(['!!float abc', '!!int 1:30', '!!int 1.5', '!!bool 2']))}"
        return "\n".join(lines).encode()
    # keys: integer and string unknown keys together, or a key that is not a name
    return (text + draw(st.sampled_from(["\n1: a\nzz: b\n", "\n7: 1\n'7': 2\n", "\nyes: 1\n", "\n1.5: x\n"]))).encode()


def _numeric_value(line):
    s = line.split("#")[0].strip()
    if ":" not in s or s.startswith("-") or "{" in s or "[" in s:
        return False
    value = s.split(":", 1)[1].strip()
    try:
        float(value)
    except ValueError:
        return False
    return True


def _laughs():
    return "l0: &l0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]\n" + "".join(
        f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 9)}]\n" for i in range(1, 9))


@FUZZ
@given(data=refused_text())
def test_malformed_task_files_are_refused_by_every_command(tmp_path_factory, data):
    p = tmp_path_factory.mktemp("fuzz") / "task.yaml"
    p.write_bytes(data)
    check_refused_everywhere(p)


SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-(10**30), 10**30), st.floats(allow_nan=True),
                    st.text(max_size=8), st.sampled_from(["1:30", "2024-01-01", "0x1f", "010", "1e6", ".nan"]))


@settings(max_examples=25, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(name=st.sampled_from(QUICK_TASKS), data=st.data())
def test_any_scalar_anywhere_is_a_verdict_or_a_refusal(tmp_path_factory, name, data):
    """A random scalar at a random place: every command ends 0, 1 or 2, never with a traceback; a file that
    validate refuses is refused by every command, and non-finite numbers are always refused."""
    d = load_yaml_with_lines((TASKS / f"{name}.yaml").read_text())[0]
    path = data.draw(st.sampled_from([p for p, _ in leaves(d)]))
    value = data.draw(SCALARS)
    text = yaml.safe_dump(replaced(d, path, value), sort_keys=False)
    p = tmp_path_factory.mktemp("fuzz") / "task.yaml"
    p.write_text(text)
    rc, err = run("validate", p)
    if isinstance(value, float) and value != value or value in (float("inf"), float("-inf")):
        assert rc == 2, err
    if rc == 2:
        check_refused_everywhere(p)
    else:
        assert rc == 0, err
        for command in COMMANDS[1:]:
            assert run(command, p)[0] in (0, 1, 2)


SWEEP = (TASKS / "sweep_peg_random.yaml").read_text()
SWEEP_DATA = load_yaml_with_lines(SWEEP)[0]


@FUZZ
@given(data=st.data())
def test_sweep_specs_with_non_finite_numbers_are_refused(data):
    spec = copy.deepcopy(SWEEP_DATA)
    spec["base"] = str(TASKS / "peg_in_hole.yaml")
    spec["options"] = {"solver": "lp"}
    where = data.draw(st.sampled_from([p for p, _ in numeric_leaves(spec)] + [("options", "tol"), ("timeout",)]))
    text = yaml.safe_dump(replaced(spec, where, data.draw(BAD_NUMBER)), sort_keys=False)
    try:
        load_sweep_text(text, "s.yaml")
    except TaskError as exc:
        assert exc.path == "s.yaml" and exc.line is not None, str(exc)
    else:
        raise AssertionError(f"accepted a sweep spec with a bad number at {where}")


@settings(max_examples=30, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(name=st.sampled_from(["sweep_peg_friction", "sweep_peg_random"]), data=st.data())
def test_corrupted_sweep_specs_are_refused_before_any_job(tmp_path_factory, name, data):
    text = (TASKS / f"{name}.yaml").read_text().replace("base: peg_in_hole.yaml", f"base: {TASKS / 'peg_in_hole.yaml'}")
    pos = data.draw(st.integers(0, len(text)))
    bad = data.draw(st.sampled_from([b"\x00", b"\x07", b"\xff", b"\xc3("]))
    raw = data.draw(st.sampled_from([text[:pos].encode() + bad + text[pos:].encode(), text.encode("utf-16"),
                                     (text + "\nextra: &a [*a]\n").encode(), (text + "\n" + _laughs()).encode()]))
    folder = tmp_path_factory.mktemp("fuzz")
    (folder / "s.yaml").write_bytes(raw)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(["batch", str(folder / "s.yaml"), "--out", str(folder / "r.jsonl"), "--jobs", "0", "--no-progress"])
    assert rc == 2 and err.getvalue().strip().count("\n") == 0, err.getvalue()
    assert not (folder / "r.jsonl").exists()
