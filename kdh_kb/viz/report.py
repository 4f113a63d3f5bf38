"""A self-contained HTML report: one file, every picture embedded (base64), the numbers in tables.

The file needs nothing beside itself (no scripts, no external style sheets or images), so a user can mail
it on or open it in any browser.  Built from the command documents (``grasp``, ``plan``, ``optimize``,
``simulate``) and the pictures :func:`kdh_kb.viz.plots.plot_document` collected.
"""
from __future__ import annotations

import base64
import html
import math
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from kdh_kb.errors import KdhError

STYLE = """
body { font-family: sans-serif; margin: 2em; max-width: 1200px; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; border-bottom: 1px solid #ccc; margin-top: 2em; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.85em; }
td, th { border: 1px solid #ccc; padding: 2px 6px; text-align: right; }
th { background: #f0f0f0; } td.l, th.l { text-align: left; }
figure { margin: 1em 0; } figcaption { font-size: 0.9em; color: #555; }
img { max-width: 100%; border: 1px solid #eee; }
.ok { color: #1a7f37; } .bad { color: #b42318; } .note { color: #666; font-size: 0.9em; }
details { margin: 0.5em 0; }
"""

MIME = {b"\x89PNG": "image/png", b"GIF8": "image/gif"}


def _mime(data):
    for magic, mime in MIME.items():
        if data.startswith(magic):
            return mime
    raise KdhError("the report embeds PNG and GIF pictures only; got bytes of another kind")


def _fmt(x, digits=4):
    """A number for a table: None / inf read as their meaning, never 'nan'."""
    if x is None:
        return "&ndash;"
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        x = float(x)
        if math.isnan(x):
            return "&ndash;"
        if math.isinf(x):
            return "&infin;" if x > 0 else "&minus;&infin;"
        return f"{x:.{digits}g}"
    if isinstance(x, (list, tuple, np.ndarray)):
        return "(" + ", ".join(_fmt(v, digits) for v in np.ravel(np.asarray(x, dtype=object))) + ")"
    return html.escape(str(x))


def _clean(a, scale=None):
    """Round-off (below 1e-9 of the largest magnitude) shown as 0: a table reads 0, not 5.7e-14."""
    a = np.asarray(a, float)
    scale = np.abs(a[np.isfinite(a)]).max(initial=0.0) if scale is None else scale
    return np.where(np.abs(a) < 1e-9 * scale, 0.0, a)


def table(header, rows, left=()):
    """An HTML table.

    Parameters
    ----------
    header : list of str
    rows : list of list
        Cells, already formatted (escaped text or HTML).
    left : tuple of int
        Indices of the columns aligned left (text); the others are numbers, aligned right.

    Returns
    -------
    str
    """
    th = "".join(f'<th class="{"l" if i in left else ""}">{html.escape(h)}</th>' for i, h in enumerate(header))
    body = []
    for r in rows:
        body.append("<tr>" + "".join(f'<td class="{"l" if i in left else ""}">{v}</td>' for i, v in enumerate(r))
                    + "</tr>")
    return f"<table><tr>{th}</tr>{''.join(body)}</table>"


def img_tag(data, alt):
    """An ``<img>`` with the picture inside it (base64), so the report is one file.

    Parameters
    ----------
    data : bytes
        PNG or GIF bytes.
    alt : str

    Returns
    -------
    str
    """
    b64 = base64.b64encode(data).decode("ascii")
    return f'<img src="data:{_mime(data)};base64,{b64}" alt="{html.escape(alt)}">'


def contacts_table(doc):
    """The contacts of a document, one row each: name, finger, model, friction, f_max, position, joints.

    Parameters
    ----------
    doc : dict

    Returns
    -------
    str
        An HTML table.
    """
    rows = []
    for i, c in enumerate(doc["contacts"]):
        q = np.rad2deg(np.asarray(c.get("joint_angles", []), float))
        rows.append([html.escape(str(c.get("name") or f"c{i + 1}")), html.escape(str(c.get("finger"))),
                     c["model"], _fmt(c.get("mu_t")), _fmt(c.get("mu_n")), _fmt(c.get("f_max"), 8),
                     _fmt(_clean(c.get("position"))), _fmt(q)])
    return table(["contact", "finger", "model", "mu_t", "mu_n", "f_max", "position (object frame)",
                  "joint angles [deg]"], rows, left=(0, 1, 2))


def forces_table(doc, key="contact_forces"):
    """Per vertex: the external wrench and every contact's force (contact frame), folded away.

    Parameters
    ----------
    doc : dict
    key : str
        The document's per-vertex forces to show (``contact_forces`` or ``manipulation_forces``).

    Returns
    -------
    str
        A ``<details>`` block, empty when the document lacks ``key``.
    """
    F = doc.get(key)
    if F is None:
        return ""
    V = doc["force_area"]["vertices"]
    names = [str(c.get("name") or f"c{i + 1}") for i, c in enumerate(doc["contacts"])]
    scale = max(float(np.abs(np.asarray(f, float)).max(initial=0.0)) for fk in F for f in fk)
    rows = [[str(k), _fmt(V[k], 5)] + [_fmt(_clean(f, scale), 5) for f in F[k]] for k in range(len(F))]
    u = doc.get("units", {})
    t = table(["vertex", f"w_ext: fx, fy, fz [{u.get('force', '')}], mx, my, mz [{u.get('moment', '')}]"]
              + [f"force at {n} (contact frame)" for n in names], rows)
    what = "contact forces f = f_p + f_h" if key == "contact_forces" else "manipulation forces f_p"
    unit = doc.get("units", {}).get("force", "")
    return (f"<details><summary>{what} [{html.escape(unit)}] of all {len(F)} vertices (click to open)</summary>"
            f"{t}</details>")


SUMMARY_KEYS = {
    "grasp": ["rank", "ndim", "null_basis", "equilibrium_residual"],
    "plan": ["method", "success", "verdict", "lambda", "stability_interval", "psi", "omega", "time"],
    "optimize": ["method", "solver", "objective", "mode", "success", "status", "lambda", "value", "iterations",
                 "time"],
    "simulate": ["method", "success"],
    "lambda": ["lambda", "equilibrium_residual"],
}

# key -> (words, unit kind): the row's caption and the task unit its numbers are in
WORDS = {
    "rank": ("rank of the grip matrix G", None), "ndim": ("internal forces (ndim)", None),
    "null_basis": ("null-space basis", None),
    "equilibrium_residual": ("largest equilibrium residual |G f + w_ext|", "force"),
    "method": ("method", None), "success": ("found an answer that holds", None), "verdict": ("verdict", None),
    "lambda": ("internal force lambda", "force"), "stability_interval": ("stability interval", "force"),
    "psi": ("stability Psi (smallest margin over the vertices)", "force"),
    "omega": ("security Omega", "force"), "time": ("computing time", "s"),
    "solver": ("solver", None), "objective": ("objective", None), "mode": ("mode", None),
    "status": ("solver status", None), "value": ("objective value at lambda", "force"),
    "iterations": ("iterations", None),
}


def caption(key, units):
    """A document key in words with its unit, e.g. 'internal force lambda [mN]'.

    Parameters
    ----------
    key : str
    units : dict
        The document's units.

    Returns
    -------
    str
    """
    words, kind = WORDS.get(key, (key.replace("_", " "), None))
    unit = "s" if kind == "s" else (units or {}).get(kind, "") if kind else ""
    return f"{words} [{unit}]" if unit else words


def summary_table(doc, command):
    """The headline numbers of one command's document (lambda, margins, intervals, ...) as a two-column table.

    Parameters
    ----------
    doc : dict
    command : str
        Chooses the keys shown.

    Returns
    -------
    str
        Empty when the document holds none of them.
    """
    rows = []
    units = doc.get("units", {})
    for k in SUMMARY_KEYS.get(command, []):
        if k in doc:
            v = doc[k]
            if k == "time" and isinstance(v, dict):
                v = v.get("total")
            if k == "value" and doc.get("objective") != "margin":
                rows.append([html.escape(WORDS["value"][0]), _fmt(v)])
                continue
            if k == "lambda" and np.ndim(np.asarray(v, dtype=object)) > 1:
                v = f"per vertex, {len(v)} rows (mean {_fmt(np.mean(np.asarray(v, float), axis=0))})"
                rows.append([html.escape(caption(k, units)), html.escape(v)])
                continue
            rows.append([html.escape(caption(k, units)), _fmt(v)])
    if command == "forces" and isinstance(doc.get("simulated"), dict):
        for k, v in doc["simulated"].items():
            if isinstance(v, (int, float, str, np.integer, np.floating)) or v is None:
                rows.append([html.escape(f"simulated {k}"), _fmt(v)])
    if command == "simulate" and "steps" in doc:
        steps = doc["steps"]
        n = len(steps) if not isinstance(steps, dict) else len(next(iter(steps.values())))
        rows.append(["motion steps", str(n)])
        rows.append(["events", str(len(doc.get("events") or []))])
    return table(["quantity", "value"], rows, left=(0, 1)) if rows else ""


def event_words(e):
    """An event in a sentence: when, in which move, what happened (no empty fields).

    Parameters
    ----------
    e : dict
        An event of a simulate document.

    Returns
    -------
    str
    """
    if isinstance(e, str):
        return e
    when = [f"step {e['step']}"] if e.get("step") is not None else []
    if e.get("t") is not None:
        when.append(f"t = {float(e['t']):.3g} s")
    if e.get("move"):
        when.append(f"move {e['move']}")
    what = e.get("message") or str(e.get("kind", "")).replace("_", " ")
    if e.get("move") and what.startswith(f"{e['move']}: "):
        what = what[len(e["move"]) + 2:]          # the message names its move, which is said already
    return (", ".join(when) + ": " if when else "") + what + (" (the motion stopped here)" if e.get("stop") else "")


def compare_table(rows, units):
    """The ``kdh-plan compare`` table: every method on the same task and force area.

    Parameters
    ----------
    rows : list of dict
        As ``kdh_kb.documents.optimize.compare_rows`` gives them.
    units : dict

    Returns
    -------
    str
        A heading and the table.
    """
    if not rows:
        return ""
    f = (units or {}).get("force", "")
    body = []
    for r in rows:
        if not r.get("available", True) or "lambda" not in r:
            body.append([html.escape(r["method"]), html.escape(r.get("note", ""))] + [""] * 5)
            continue
        ok = '<span class="ok">yes</span>' if r["success"] else '<span class="bad">no</span>'
        body.append([html.escape(r["method"]), ok, _fmt(np.round(np.asarray(r["lambda"], float), 1)),
                     _fmt(r["worst_cone_margin"]), _fmt(r["largest_normal_force"]), _fmt(r["largest_torque_ratio"]),
                     _fmt(1e3 * r["time"], 3)])
    return ("<h2>All methods on this task (kdh-plan compare)</h2>"
            + table(["method", "found an answer", f"lambda [{f}]", f"worst exact-cone margin [{f}]",
                     f"largest normal force [{f}]", "largest |tau| / tau_max", "time [ms]"], body, left=(0, 1)))


def binding_table(doc):
    """The first 30 binding constraints of an optimize document, with a count of the rest.

    Parameters
    ----------
    doc : dict
        Its ``binding`` rows (vertex, contact, constraint, slack, ...) are shown.

    Returns
    -------
    str
    """
    b = doc.get("binding")
    if not b:
        return ""
    keys = list(b[0].keys()) if isinstance(b[0], dict) else []
    rows = [[_fmt(r.get(k)) for k in keys] for r in b[:30]]
    more = f'<p class="note">({len(b) - 30} more binding constraints)</p>' if len(b) > 30 else ""
    return "<h3>Binding constraints</h3>" + table(keys, rows, left=tuple(range(len(keys)))) + more


def text_list(title, items, limit=60):
    """A titled numbered list (the explanation, the notes), cut after ``limit`` items.

    Parameters
    ----------
    title : str
    items : iterable
    limit : int

    Returns
    -------
    str
    """
    if not items:
        return ""
    li = "".join(f"<li>{html.escape(str(x))}</li>" for x in list(items)[:limit])
    more = f'<p class="note">({len(items) - limit} more)</p>' if len(items) > limit else ""
    return f"<h3>{html.escape(title)}</h3><ol>{li}</ol>{more}"


def render_report(task_name, sections, *, notes=(), compare=None):
    """The report's HTML text.

    Parameters
    ----------
    task_name : str
    sections : list of dict
        One per command: ``command``, ``doc``, ``pictures`` [(name, caption, bytes)].
    notes : sequence of str
        Shown at the top (e.g. commands that were skipped, and why).
    compare : list of dict, optional
        The rows of ``kdh-plan compare`` (a table of every method).

    Returns
    -------
    str
    """
    when = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>kdh_kb report: {html.escape(task_name)}"
             f"</title><style>{STYLE}</style></head><body>",
             f"<h1>kdh_kb report: {html.escape(task_name)}</h1><p class='note'>written {when} by kdh-plan plot</p>"]
    if notes:
        parts.append("<ul>" + "".join(f"<li class='note'>{html.escape(n)}</li>" for n in notes) + "</ul>")
    first = sections[0]["doc"] if sections else None
    if first is not None:
        units = first.get("units", {})
        parts.append("<h2>Task</h2>" + table(["unit", "value"], [[html.escape(k), html.escape(str(v))]
                                                                   for k, v in units.items()], left=(0, 1)))
        parts.append(contacts_table(first))
        parts.append(f"<p>{len(first['force_area']['vertices'])} force-area vertices, ndim = {first['ndim']}</p>")
        parts.append(compare_table(compare, units))
    for s in sections:
        cmd, doc = s["command"], s["doc"]
        parts.append(f"<h2>{html.escape(SECTION_TITLES.get(cmd, cmd))}</h2>")
        parts.append(summary_table(doc, cmd))
        parts.append(binding_table(doc))
        parts.append(text_list("Explanation", doc.get("explanation") or []))
        ev = doc.get("events") or []
        parts.append(text_list("Events", [event_words(e) for e in ev]))
        parts.append(forces_table(doc, "contact_forces" if "contact_forces" in doc else "manipulation_forces"))
        for _, words, data in s.get("pictures", []):
            parts.append(f"<figure>{img_tag(data, words)}<figcaption>{html.escape(words)}</figcaption></figure>")
    parts.append("</body></html>")
    return "\n".join(p for p in parts if p)


SECTION_TITLES = {
    "grasp": "The grasp (kdh-plan grasp)", "forces": "The force area from the tolerances (kdh-plan forces)",
    "plan": "Rule-based plan, section 5 (kdh-plan plan)", "optimize": "Optimisation, section 6 (kdh-plan optimize)",
    "simulate": "The motion, section 3 (kdh-plan simulate)", "lambda": "A given internal force (--lambda)",
}


def write_report(path, task_name, sections, *, notes=(), compare=None):
    """Write the report file (its folder created if missing).

    Parameters
    ----------
    path : str or Path
    task_name, sections, notes, compare
        As :func:`render_report` takes them.

    Returns
    -------
    Path
    """
    path = Path(path)
    try:
        path.write_text(render_report(task_name, sections, notes=notes, compare=compare), encoding="utf-8")
    except OSError as exc:
        raise KdhError(f"cannot write the report {path}: {exc.strerror}") from None
    return path
