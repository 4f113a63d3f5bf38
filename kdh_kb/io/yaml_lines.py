"""YAML read safely, with the line of every key: the one reader of task files, sweep specs and batch inputs.

Whatever the bytes, reading ends in data or in one TaskError naming file, line and (where one is known)
key path: never a traceback, never a hang, never unbounded memory.

- only regular files are read (a FIFO, a device such as /dev/zero or a directory is refused before a
  byte is read), at most ``limits.MAX_SOURCE_BYTES``; the text must be UTF-8 (UTF-16/32, binary files,
  NUL bytes and control characters are refused with their line and column);
- ``yaml.SafeLoader`` with YAML 1.2 readings where YAML 1.1 surprises: ``1e6`` is a number,
  ``1:30`` (base 60) and ``2024-01-01`` (a timestamp) are the strings they look like;
- nesting deeper than ``MAX_DEPTH``, more than ``MAX_NODES`` nodes once aliases are expanded (the
  "billion laughs" file) and recursive aliases are refused; the merge key ``<<`` is supported and
  duplicate keys are refused (PyYAML would keep the last one);
- explicit tags must fit their value (``!!float abc`` is refused), mapping keys are names or whole numbers.

``check_numbers`` is the walker that refuses NaN, infinities and out-of-range numbers anywhere in loaded
data; ``validate`` (taskfile.py) runs it before the schema, whose ``minimum`` / ``exclusiveMinimum`` let
NaN through (every comparison with NaN is false, so jsonschema finds no breach).
"""
from __future__ import annotations

import codecs
import math
import os
import re
import stat

import yaml

from kdh_kb.errors import TaskError
from kdh_kb.io import limits
from kdh_kb.io.locations import key_path_str, line_of, located_error  # noqa: F401  (imported from here)

TAG = "tag:yaml.org,2002:"
_PLAIN_SCALARS = {TAG + t for t in ("str", "int", "float", "bool", "null")}
_NON_PRINTABLE = yaml.reader.Reader.NON_PRINTABLE
_BAD_TEXT = re.compile("[\x00\ud800-\udfff]")   # NUL and lone surrogates (from escapes) cannot be written


# ------------------------------------------------------------------------------------------------
# bytes -> text
def read_source(path, what="task file"):
    """The text of a task file, sweep spec or other input; a TaskError naming the file if it cannot be used.

    Parameters
    ----------
    path : str or Path
        A regular file of at most ``limits.MAX_SOURCE_BYTES`` bytes of UTF-8.
    what : str
        What the file is, for the messages (``task file`` adds a hint on the bundled tasks when the file
        does not exist).

    Returns
    -------
    str
        The file's text, decoded by :func:`decode_source`.

    Raises
    ------
    TaskError
        When it cannot be opened or read, is not a regular file, is too large, or is not UTF-8 text.
    """
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(path, flags)   # non-blocking: opening a FIFO without a writer must not wait
    except OSError as exc:
        hint = ""
        if what == "task file" and not os.path.exists(path):
            from kdh_kb.resources import missing_task_hint
            hint = "; " + missing_task_hint(path)
        raise TaskError(f"cannot read the {what}: {exc.strerror}{hint}", path) from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        kind = ("a directory" if stat.S_ISDIR(mode) else "a FIFO (named pipe)" if stat.S_ISFIFO(mode)
                else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "not a file")
        raise TaskError(f"cannot read the {what}: it is {kind}, not a regular file", path)
    with os.fdopen(fd, "rb") as f:
        try:
            data = f.read(limits.MAX_SOURCE_BYTES + 1)
        except OSError as exc:
            raise TaskError(f"cannot read the {what}: {exc.strerror}", path) from None
    if len(data) > limits.MAX_SOURCE_BYTES:
        raise TaskError(f"the {what} is larger than {limits.MAX_SOURCE_BYTES} bytes (the limit of one input)", path)
    return decode_source(data, path, what)


def _line_col(data, pos, newline):
    start = data.rfind(newline, 0, pos) + 1
    return data.count(newline, 0, pos) + 1, pos - start + 1


def decode_source(data, source, what="task file"):
    """UTF-8 bytes -> text (a UTF-8 byte-order mark is dropped); anything else is one located TaskError.

    Parameters
    ----------
    data : bytes
        The file's bytes, as read.
    source : str or Path
        The file's name, for the messages.
    what : str
        What the file is, for the messages.

    Returns
    -------
    str
        The text, without its UTF-8 byte-order mark.

    Raises
    ------
    TaskError
        On a UTF-16/32 byte-order mark (line 1), a NUL byte or bytes that are not UTF-8 (their line,
        column and, where it can be found, key).
    """
    for bom, name in ((codecs.BOM_UTF32_LE, "UTF-32"), (codecs.BOM_UTF32_BE, "UTF-32"),
                      (codecs.BOM_UTF16_LE, "UTF-16"), (codecs.BOM_UTF16_BE, "UTF-16")):
        if data.startswith(bom):
            raise TaskError(f"the {what} is {name} text: save it as UTF-8", source, None, 1)
    if data.startswith(codecs.BOM_UTF8):
        data = data[len(codecs.BOM_UTF8):]
    nul = data.find(b"\x00")
    if nul >= 0:
        line, col = _line_col(data, nul, b"\n")
        raise TaskError(f"a NUL byte at column {col}: a binary file, or UTF-16 text? (give UTF-8 text)", source,
                        _key_at(data.replace(b"\x00", b" ").decode("utf-8", "replace"), line), line)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line, col = _line_col(data, exc.start, b"\n")
        raise TaskError(f"not UTF-8 text: the byte 0x{data[exc.start]:02x} at column {col} cannot be decoded "
                        f"(a binary file, or another encoding such as Latin-1? save it as UTF-8)", source,
                        _key_at(data.decode("utf-8", "replace"), line), line) from None


def _check_printable(text, source):
    m = _NON_PRINTABLE.search(text)
    if m:
        line, col = _line_col(text, m.start(), "\n")
        raise TaskError(f"the control character U+{ord(m.group()):04X} at column {col} is not allowed in YAML "
                        f"(printable text only)", source, _key_at(_NON_PRINTABLE.sub(" ", text), line), line)


def _key_at(text, line):
    """Best effort: the key path written on ``line`` of ``text`` (a cleaned copy of a refused file), or None."""
    try:
        _, lines = load_yaml_with_lines(text, "<cleaned>")
    except TaskError:
        return None
    paths = [p for p, n in lines.items() if n == line and p]
    return key_path_str(max(paths, key=len)) if paths else None


# ------------------------------------------------------------------------------------------------
# text -> nodes
_INT = re.compile(r"""^(?:[-+]?0b[0-1_]+
                    |[-+]?0[0-7_]+
                    |[-+]?(?:0|[1-9][0-9_]*)
                    |[-+]?0x[0-9a-fA-F_]+)$""", re.X)
_FLOAT_11 = re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+][0-9]+)?
                    |\.[0-9][0-9_]*(?:[eE][-+][0-9]+)?
                    |[-+]?\.(?:inf|Inf|INF)
                    |\.(?:nan|NaN|NAN))$""", re.X)
_FLOAT_12 = re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                 |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                 |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                 |[-+]?\.(?:inf|Inf|INF)
                 |\.(?:nan|NaN|NAN))$""", re.X)


class TaskLoader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 numbers (``1e6``), no base-60 numbers and no timestamps (strings instead),
    and a composer that stops at ``MAX_DEPTH`` levels and ``MAX_NODES`` nodes."""

    def __init__(self, text, source="<string>"):
        super().__init__(text)
        self.source, self.depth, self.nodes, self.path = source, 0, 0, []

    def compose_node(self, parent, index):
        """PyYAML's composer step, refused beyond ``MAX_DEPTH`` levels or ``MAX_NODES`` nodes.

        Parameters
        ----------
        parent : yaml.Node or None
        index : yaml.Node or int or None
            The key node (in a mapping) or the position (in a sequence); kept for the error's key path.

        Returns
        -------
        yaml.Node
        """
        if self.depth >= limits.MAX_DEPTH or self.nodes >= limits.MAX_NODES:
            what = (f"nested deeper than {limits.MAX_DEPTH} levels" if self.depth >= limits.MAX_DEPTH
                    else f"more than {limits.MAX_NODES} YAML nodes")
            raise TaskError(f"the file is {what} (the limit of one input)", self.source,
                            key_path_str([p for p in self.path if p is not None]) or None,
                            self.peek_event().start_mark.line + 1)
        self.nodes += 1
        self.depth += 1
        self.path.append(index.value if isinstance(index, yaml.ScalarNode) else index)
        try:
            return super().compose_node(parent, index)
        finally:
            self.depth -= 1
            self.path.pop()


TaskLoader.yaml_implicit_resolvers = {
    ch: [(tag, rx) for tag, rx in rs if tag not in (TAG + "int", TAG + "float", TAG + "timestamp")]
    for ch, rs in yaml.SafeLoader.yaml_implicit_resolvers.items()}
TaskLoader.add_implicit_resolver(TAG + "float", _FLOAT_11, list("-+0123456789."))
TaskLoader.add_implicit_resolver(TAG + "int", _INT, list("-+0123456789"))
TaskLoader.add_implicit_resolver(TAG + "float", _FLOAT_12, list("-+0123456789."))
_FORMS = {TAG + "int": [_INT], TAG + "float": [_FLOAT_11, _FLOAT_12, _INT],
          TAG + "bool": [rx for rs in TaskLoader.yaml_implicit_resolvers.values()
                         for tag, rx in rs if tag == TAG + "bool"][:1],
          TAG + "null": [rx for rs in TaskLoader.yaml_implicit_resolvers.values()
                         for tag, rx in rs if tag == TAG + "null"][:1]}
_FORM_NAMES = {TAG + "int": "a whole number", TAG + "float": "a number", TAG + "bool": "true or false",
               TAG + "null": "null or nothing"}


# ------------------------------------------------------------------------------------------------
# nodes -> data
def load_yaml_with_lines(text, source="<string>"):
    """Parse YAML safely; return (data, lines) where lines maps key-path tuples to 1-based lines.

    Parameters
    ----------
    text : str
    source : str
        The file's name, for the messages.

    Returns
    -------
    data : object
        Plain dicts, lists and scalars.
    lines : dict
        Key-path tuples (``()`` for the top) to 1-based lines.

    Raises
    ------
    TaskError
        On text that is not printable, not valid YAML, empty, too deep or too large, with a refused tag,
        key or duplicate key.
    """
    _check_printable(text, source)
    loader = TaskLoader(text, source)
    try:
        try:
            node = loader.get_single_node()
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            raise TaskError(f"not valid YAML: {getattr(exc, 'problem', exc)}", source, None,
                            mark.line + 1 if mark else None) from None
        if node is None:
            raise TaskError("the file is empty", source)
        check_expansion(node, source)
        builder = _Builder(loader, source)
        data = builder.build(node, (), 0)
    finally:
        loader.dispose()
    return data, builder.lines


def _children(n):
    if isinstance(n, yaml.MappingNode):
        return [x for kv in n.value for x in kv]
    return list(n.value) if isinstance(n, yaml.SequenceNode) else []


def check_expansion(root, source):
    """Refuse a node graph that expands (aliases repeated) to more than ``MAX_NODES`` nodes before anything is
    built: one pass over the composed nodes, sizes memoised per node (a "billion laughs" file in milliseconds).

    Parameters
    ----------
    root : yaml.Node
        The composed document.
    source : str
        The file's name, for the messages.

    Raises
    ------
    TaskError
        At the first node found to expand too far (its line, and its key when it is a top-level value).
    """
    size, on_path, stack = {}, set(), [(root, False)]
    while stack:
        n, done = stack.pop()
        if done:
            on_path.discard(id(n))
            size[id(n)] = 1 + sum(size.get(id(k), 1) for k in _children(n))
            if size[id(n)] > limits.MAX_NODES:
                top = root.value if isinstance(root, yaml.MappingNode) else []
                key = next((k.value for k, v in top if v is n and isinstance(k, yaml.ScalarNode)), None)
                raise TaskError(f"this node expands to {size[id(n)]} YAML nodes, more than {limits.MAX_NODES} "
                                f"(anchors and aliases repeated over and over?) (the limit of one input)",
                                source, key, n.start_mark.line + 1)
        elif id(n) not in size and id(n) not in on_path:   # a recursive alias is left to the builder (its key)
            on_path.add(id(n))
            stack.append((n, True))
            stack.extend((k, False) for k in _children(n) if id(k) not in size)


class _Builder:
    """Nodes -> plain data with a line map, counting expanded nodes (aliases repeat their node)."""

    def __init__(self, loader, source):
        self.loader, self.source, self.lines, self.count, self.active = loader, source, {}, 0, set()

    def fail(self, message, path, node):
        raise TaskError(message, self.source, key_path_str(path) or None, node.start_mark.line + 1)

    def build(self, n, path, depth):
        self.count += 1
        if self.count > limits.MAX_NODES:
            self.fail(f"the file expands to more than {limits.MAX_NODES} YAML nodes (anchors and aliases repeated "
                      f"over and over?) (the limit of one input)", path, n)
        if depth >= limits.MAX_DEPTH:
            self.fail(f"the file is nested deeper than {limits.MAX_DEPTH} levels through its aliases "
                      f"(the limit of one input)", path, n)
        self.lines[path] = n.start_mark.line + 1
        if isinstance(n, yaml.ScalarNode):
            return self.scalar(n, path)
        if id(n) in self.active:
            self.fail("a recursive alias: the anchored node contains an alias of itself", path, n)
        kind = TAG + ("map" if isinstance(n, yaml.MappingNode) else "seq")
        if n.tag != kind:
            self.fail(f"not valid YAML: the tag {n.tag!r} is not allowed here (safe loading only)", path, n)
        self.active.add(id(n))
        try:
            if isinstance(n, yaml.SequenceNode):
                return [self.build(v, path + (i,), depth + 1) for i, v in enumerate(n.value)]
            return self.mapping(n, path, depth)
        finally:
            self.active.discard(id(n))

    def scalar(self, n, path):
        if n.tag not in _PLAIN_SCALARS:
            self.fail(f"not valid YAML: the tag {n.tag!r} is not allowed (safe loading only)", path, n)
        forms = _FORMS.get(n.tag)
        if forms is not None and not any(rx.match(n.value) for rx in forms):
            self.fail(f"not valid YAML: the tag {n.tag!r} does not fit {n.value!r} (it needs {_FORM_NAMES[n.tag]})",
                      path, n)
        try:
            return self.loader.construct_object(n, deep=True)
        except (yaml.YAMLError, ValueError, TypeError, KeyError, OverflowError) as exc:
            self.fail(f"not valid YAML: {getattr(exc, 'problem', None) or exc}", path, n)

    def mapping(self, n, path, depth):
        out, by_text, seen = {}, {}, {}

        def put(key, value):
            old = by_text.pop(str(key), None)
            out.pop(old, None)
            by_text[str(key)] = key
            out[key] = value

        merges = [(k, v) for k, v in n.value if k.tag == TAG + "merge"]
        if len(merges) > 1:
            self.fail("duplicate key '<<'", path + ("<<",), merges[1][0])
        for _, v in merges:
            sources = v.value if isinstance(v, yaml.SequenceNode) else [v]
            if not all(isinstance(s, yaml.MappingNode) for s in sources):
                self.fail("the merge key '<<' takes a mapping (e.g. an alias *name) or a list of mappings", path, v)
            for s in reversed(sources):     # earlier mappings win over later ones, the node's own keys over all
                for key, value in self.build(s, path, depth + 1).items():
                    put(key, value)
            self.lines[path] = n.start_mark.line + 1
        for k_node, v_node in n.value:
            if k_node.tag == TAG + "merge":
                continue
            if not isinstance(k_node, yaml.ScalarNode):
                self.fail("mapping keys must be plain scalars", path, k_node)
            key = self.scalar(k_node, path)
            if isinstance(key, bool) or not isinstance(key, (str, int)):
                self.fail(f"the key {k_node.value!r} reads as {type(key).__name__}: keys are names or whole "
                          f"numbers (quote it)", path, k_node)
            if str(key) in seen:
                self.fail(f"duplicate key '{key}' (first given on line {seen[str(key)]})", path + (key,), k_node)
            seen[str(key)] = k_node.start_mark.line + 1
            put(key, self.build(v_node, path + (key,), depth + 1))
            self.lines[path + (key,)] = k_node.start_mark.line + 1
        return out


# ------------------------------------------------------------------------------------------------
def _number_problem(x):
    """Why the number x cannot be used (None when it can)."""
    if isinstance(x, bool):
        return None
    if isinstance(x, int):
        if abs(x) <= limits.MAX_INTEGER:
            return None
        d = int(abs(x).bit_length() * math.log10(2))       # digits without converting to text (4300-digit cap)
        digits = str(x) if abs(x) < 10**40 else f"a {d + 1 if abs(x) >= 10**d else d}-digit integer"
        return (f"{digits} is too large a whole number (at most {limits.MAX_INTEGER}; write a large value "
                f"as a float such as 1.0e+30)")
    if isinstance(x, float):
        if not math.isfinite(x):
            return (f"{x} is not a finite number: NaN and infinity are refused in every numeric field "
                    f"(a literal such as 1e400 overflows to infinity)")
        if abs(x) > limits.MAX_MAGNITUDE or (x != 0 and abs(x) < limits.MIN_MAGNITUDE):
            return (f"{x:g} is out of range: numbers are 0 or of magnitude {limits.MIN_MAGNITUDE:g} to "
                    f"{limits.MAX_MAGNITUDE:g} (beyond, the computations overflow)")
    return None


def check_numbers(data, source, lines):
    """Refuse, with file, line and key, the first non-finite or out-of-range number (and any text holding a
    NUL or a lone surrogate) anywhere in ``data`` (task data, sweep spec, options).

    Parameters
    ----------
    data : object
        Parsed data: dicts (keys checked too), lists, tuples and scalars.
    source : str or Path
        The file the data came from, named in the error.
    lines : dict
        Key-path tuples to 1-based lines, to give the offending number's line.

    Raises
    ------
    TaskError
        For NaN, an infinity, a float of magnitude outside [MIN_MAGNITUDE, MAX_MAGNITUDE] (zero allowed),
        an integer beyond MAX_INTEGER, or such text.
    """
    stack = [((), data)]
    while stack:
        path, x = stack.pop()
        if isinstance(x, dict):
            items = [(path + (k,), v) for k, v in x.items()]
            _check_scalars(((p, p[-1]) for p, _ in items), source, lines)   # the keys
            stack.extend(reversed(items))
        elif isinstance(x, (list, tuple)):
            stack.extend((path + (i,), v) for i, v in reversed(list(enumerate(x))))
        else:
            _check_scalars([(path, x)], source, lines)


def _check_scalars(pairs, source, lines):
    for path, v in pairs:
        problem = _number_problem(v)
        if problem is None and isinstance(v, str) and _BAD_TEXT.search(v):
            problem = "text holding a NUL character or a lone surrogate cannot be used"
        if problem:
            raise TaskError(problem, str(source), key_path_str(path) or None, line_of(lines, path))
