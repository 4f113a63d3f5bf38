"""Malformed task files and sweep specs: one located line, exit 2, never a traceback, a hang or unbounded memory."""
import os
import subprocess
import sys
import textwrap
import tracemalloc

import pytest
import yaml
from conftest import PEG, TASKS

from kdh_kb.cli.main import main
from kdh_kb.errors import TaskError
from kdh_kb.io import limits
from kdh_kb.io.taskfile import load_task, load_task_text, load_yaml_with_lines

PEG_TEXT = PEG.read_text()


def refused(capsys, path, *needles, line=None, key=None, command="validate"):
    """``kdh-plan COMMAND path`` exits 2 with one stderr line naming the file (and line, key, needles)."""
    assert main([command, str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert str(path) in err, err
    if line is not None:
        assert f"{path}:{line}:" in err, err
    if key is not None:
        assert f"at '{key}'" in err, err
    for n in needles:
        assert n in err, err
    return err


def peg_with(tmp_path, old, new, name="t.yaml"):
    assert old in PEG_TEXT
    p = tmp_path / name
    p.write_text(PEG_TEXT.replace(old, new, 1))
    return p


def line_of_text(text, needle):
    return next(i for i, s in enumerate(text.splitlines(), 1) if needle in s)


RADIUS_LINE = line_of_text(PEG_TEXT, "radius: 12.5")


# ------------------------------------------------------------------------------------------------
# encodings
def test_binary_file_is_refused_with_its_line(tmp_path, capsys):
    p = tmp_path / "bin.yaml"
    p.write_bytes(b"task: x\n\xff\xfe\x00\x01 binary")
    refused(capsys, p, "NUL byte", line=2)


def test_latin1_byte_is_refused_with_line_column_and_key(tmp_path, capsys):
    p = tmp_path / "l1.yaml"
    p.write_bytes(PEG_TEXT.replace("name: peg", "name: p\xe9g").encode("latin-1"))
    refused(capsys, p, "not UTF-8", "0xe9", line=line_of_text(PEG_TEXT, "name: peg"), key="object.name")


@pytest.mark.parametrize("codec, needle", [("utf-16", "UTF-16 text"), ("utf-32", "UTF-32 text"),
                                           ("utf-16-le", "NUL byte")])
def test_utf16_and_utf32_are_refused(tmp_path, capsys, codec, needle):
    p = tmp_path / "u.yaml"
    p.write_bytes(PEG_TEXT.encode(codec))
    refused(capsys, p, needle, line=1)


def test_utf8_byte_order_mark_is_accepted(tmp_path):
    p = tmp_path / "bom.yaml"
    p.write_bytes(b"\xef\xbb\xbf" + PEG_TEXT.encode())
    assert load_task(p).name == "peg_in_hole"


@pytest.mark.parametrize("char", ["\x00", "\x07", "\x1b"])
def test_nul_and_control_characters_name_line_and_key(tmp_path, capsys, char):
    p = peg_with(tmp_path, "radius: 12.5", f"radius: 12{char}.5")
    refused(capsys, p, line=RADIUS_LINE, key="object.radius")


# ------------------------------------------------------------------------------------------------
# files that are not regular files: refused before a byte is read (a subprocess: the old reader blocked
# on a FIFO and read /dev/zero until memory ran out)
def _validate_in_subprocess(path):
    def limit_memory():
        import resource
        resource.setrlimit(resource.RLIMIT_AS, (2 * 2**30, 2 * 2**30))
    return subprocess.run([sys.executable, "-m", "kdh_kb.cli.main", "validate", str(path)], capture_output=True,
                          text=True, timeout=120, preexec_fn=limit_memory)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this system")
def test_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "task.yaml"
    os.mkfifo(fifo)
    r = _validate_in_subprocess(fifo)
    assert r.returncode == 2 and "FIFO" in r.stderr and "Traceback" not in r.stderr, r.stderr


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="no /dev/zero")
def test_device_is_refused(capsys):
    r = _validate_in_subprocess("/dev/zero")
    assert r.returncode == 2 and "device" in r.stderr and "Traceback" not in r.stderr, r.stderr
    refused(capsys, "/dev/zero", "not a regular file")


def test_directory_and_oversized_file_are_refused(tmp_path, capsys):
    refused(capsys, tmp_path, "a directory")
    big = tmp_path / "big.yaml"
    big.write_text("#" * (limits.MAX_SOURCE_BYTES + 10))
    refused(capsys, big, f"larger than {limits.MAX_SOURCE_BYTES} bytes")


# ------------------------------------------------------------------------------------------------
# structure: nesting, aliases, tags, keys
def test_deep_nesting_is_refused_not_a_recursion_error(tmp_path, capsys):
    p = peg_with(tmp_path, "description: Peg", "description: " + "[" * 1000 + "]" * 1000 + "\nnote: Peg")
    refused(capsys, p, f"deeper than {limits.MAX_DEPTH} levels", line=line_of_text(PEG_TEXT, "description:"))


def test_nesting_through_aliases_is_bounded(tmp_path, capsys):
    chain = "a0: &a0 " + "[" * 40 + "]" * 40 + "\n"
    chain += "".join(f"a{i}: &a{i} " + "[" * 40 + f"*a{i - 1}" + "]" * 40 + "\n" for i in range(1, 30))
    p = tmp_path / "chain.yaml"
    p.write_text(chain)
    refused(capsys, p, "deeper than")


def test_recursive_alias_is_refused(tmp_path, capsys):
    p = tmp_path / "rec.yaml"
    p.write_text(PEG_TEXT + "\nextra: &a [1, *a]\n")
    refused(capsys, p, "recursive alias", key="extra[1]", line=len(PEG_TEXT.splitlines()) + 2)


LAUGHS = "a: &a [lol,lol,lol,lol,lol,lol,lol,lol,lol]\n" + "".join(
    f"{c}: &{c} [{', '.join(['*' + p] * 9)}]\n" for p, c in zip("abcdefgh", "bcdefghi"))


def test_billion_laughs_is_refused_under_100_mb(tmp_path, capsys):
    assert len(LAUGHS.encode()) < 400     # a few hundred bytes that expand to 9^9 strings
    p = tmp_path / "laughs.yaml"
    p.write_text(LAUGHS)
    tracemalloc.start()
    try:
        with pytest.raises(TaskError, match=f"YAML nodes, more than {limits.MAX_NODES}"):
            load_task(p)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 100 * 2**20, peak
    refused(capsys, p, "anchors and aliases")


@pytest.mark.parametrize("value, needle", [
    ("!!float abc", "does not fit 'abc'"), ("!!int abc", "does not fit 'abc'"), ("!!int 1:30", "does not fit"),
    ("!!bool maybe", "does not fit"), ("!!timestamp 2024-01-01", "not allowed"), ("!!binary aGk=", "not allowed"),
    ("!!python/object:os.system x", "not allowed"), ("!!str {a: 1}", "not allowed here"),
])
def test_tags_that_do_not_fit_their_value_are_refused(tmp_path, capsys, value, needle):
    p = peg_with(tmp_path, "radius: 12.5", f"radius: {value}")
    refused(capsys, p, needle, line=RADIUS_LINE, key="object.radius")


def test_a_tag_that_fits_is_read():
    t = load_task_text(PEG_TEXT.replace("radius: 12.5", "radius: !!float 12"))
    assert t.object.radius == 12.0 and isinstance(t.object.radius, float)


def test_mixed_integer_and_string_unknown_keys(tmp_path, capsys):
    p = tmp_path / "mixed.yaml"
    p.write_text(PEG_TEXT + "\n1: a\nfoo: b\n")
    refused(capsys, p, "unknown key(s) [1, 'foo']")


@pytest.mark.parametrize("key, needle", [("yes", "reads as bool"), ("1.5", "reads as float"), ("~", "NoneType"),
                                         ("[1, 2]", "plain scalars")])
def test_keys_are_names_or_whole_numbers(tmp_path, capsys, key, needle):
    p = tmp_path / "k.yaml"
    p.write_text(PEG_TEXT + f"\n? {key}\n: 1\n")
    refused(capsys, p, needle)


def test_integer_and_string_spellings_of_one_key_are_duplicates():
    with pytest.raises(TaskError, match="duplicate key '1'"):
        load_yaml_with_lines('m:\n  1: a\n  "1": b\n', "d.yaml")


# ------------------------------------------------------------------------------------------------
# YAML 1.1 surprises
def test_base_60_number_is_a_string_not_90(tmp_path, capsys):
    data, _ = load_yaml_with_lines("r: 1:30\nt: 12:30:00\n")
    assert data == {"r": "1:30", "t": "12:30:00"}
    p = peg_with(tmp_path, "radius: 12.5", "radius: 1:30")
    refused(capsys, p, "'1:30' is not of type 'number'", line=RADIUS_LINE, key="object.radius")


def test_date_is_a_string_not_a_timestamp():
    t = load_task_text(PEG_TEXT.replace("task: peg_in_hole", "task: 2024-01-01"))
    assert t.name == "2024-01-01"


MERGE_TASK = textwrap.dedent("""\
    task: m
    object: {shape: sphere, radius: 20, position: [0, 0, 0]}
    defaults: &pf {model: PF, mu_t: 0.5, f_max: 100}
    contacts:
      - {<<: *pf, u: [0, 0]}
      - {<<: *pf, u: [120, 0], mu_t: 0.4}
      - <<: [{mu_t: 0.3}, *pf]
        u: [240, 0]
    force_area: {vertices: [[0, 0, -1, 0, 0, 0]]}
    """)


def test_merge_key_is_supported_with_the_standard_precedence():
    data, lines = load_yaml_with_lines(MERGE_TASK, "m.yaml")
    c = data["contacts"]
    assert c[0] == {"model": "PF", "mu_t": 0.5, "f_max": 100, "u": [0, 0]}
    assert c[1]["mu_t"] == 0.4                      # the mapping's own key wins
    assert c[2]["mu_t"] == 0.3 and c[2]["f_max"] == 100   # earlier merged mappings win over later ones
    assert lines[("contacts", 1, "mu_t")] == 6
    data.pop("defaults")
    t = load_task_text(yaml.safe_dump(data))
    assert [x.mu_t for x in t.grasp.contacts] == [0.5, 0.4, 0.3]


def test_duplicate_keys_are_still_refused_beside_merges():
    with pytest.raises(TaskError, match="duplicate key 'mu_t'"):
        load_yaml_with_lines("d: &d {a: 1}\nm: {<<: *d, mu_t: 1, mu_t: 2}\n", "d.yaml")
    with pytest.raises(TaskError, match="duplicate key '<<'"):
        load_yaml_with_lines("d: &d {a: 1}\nm: {<<: *d, <<: *d}\n", "d.yaml")
    with pytest.raises(TaskError, match="takes a mapping"):
        load_yaml_with_lines("m: {<<: 3}\n", "d.yaml")


# ------------------------------------------------------------------------------------------------
class _OldLoader(yaml.SafeLoader):
    """The reader the bundled files were written for: SafeLoader plus YAML 1.2 floats such as 1e6."""


_OldLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    __import__("re").compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                 |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                 |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                 |[-+]?\.(?:inf|Inf|INF)
                 |\.(?:nan|NaN|NAN))$""", __import__("re").X),
    list("-+0123456789."),
)


@pytest.mark.parametrize("path", sorted(TASKS.glob("*.yaml")), ids=lambda p: p.name)
def test_bundled_files_read_exactly_as_before(path):
    text = path.read_text()
    data, _ = load_yaml_with_lines(text, str(path))
    old = yaml.load(text, _OldLoader)
    assert data == old and repr(data) == repr(old)     # same values and the same types (int vs float)
