"""The summary of a batch: one row per parameter point (counts, success rate, mean figures), thresholds,
binned success of a random sample, the table, CSV and a plot."""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from kdh_kb.batch.jobs import canonical_json
from kdh_kb.batch.keys import get_key
from kdh_kb.batch.results import STATUSES


def record_success(rec):
    """A job succeeded when it ran (status ok) and its document says so (``success`` is true).

    Parameters
    ----------
    rec : dict
        A record (or a slim one, ``slim_record``).

    Returns
    -------
    bool
    """
    if rec.get("status") != "ok":
        return False
    res = rec.get("result") or {}
    return isinstance(res, dict) and res.get("success") is True


def default_figures(records):
    """Top-level numbers of the ok documents (psi, omega, value, ...); success, ndim and times left out.

    Parameters
    ----------
    records : list of dict

    Returns
    -------
    list of str
        Their names, in the order first met.
    """
    names = []
    for r in records:
        res = r.get("result")
        if r.get("status") == "ok" and isinstance(res, dict):
            for k, v in res.items():
                if isinstance(v, (int, float)) and not isinstance(v, bool) and k not in names \
                        and k not in ("success", "ndim") and not k.startswith("time"):
                    names.append(k)
    return names


def _sort_key(v):
    return (0, v, "") if isinstance(v, (int, float)) and not isinstance(v, bool) else (1, 0, canonical_json(v))


def summarize(records, keys, figures=None):
    """One row per parameter point: n, ok, errors, timeouts, success rate, mean of each figure.

    Parameters
    ----------
    records : list of dict
    keys : list of str
        The swept key paths and record fields (``kind``, ``task``) that make a point.
    figures : list of str or None
        Key paths into the result documents whose mean each row gives (None: every top-level number).

    Returns
    -------
    rows : list of dict
        Sorted by the values of ``keys``; a figure no ok job has is None.
    figures : list of str
    """
    figures = list(figures) if figures is not None else default_figures(records)
    groups = {}
    for r in records:
        params = r.get("params", {})
        # a key is a swept key path, or a record field (``kind``, ``task``) when the batch mixes them
        point = tuple(canonical_json(params[k] if k in params else r.get(k)) for k in keys)
        groups.setdefault(point, []).append(r)
    rows = []
    for point, recs in groups.items():
        row = {k: json.loads(v) for k, v in zip(keys, point)}
        row["n"] = len(recs)
        for s in STATUSES:
            row[s] = sum(r.get("status") == s for r in recs)
        row["success_rate"] = sum(record_success(r) for r in recs) / len(recs)
        for f in figures:
            vals = [r["result"][f] if f in r["result"] else get_key(r["result"], f)
                    for r in recs if r.get("status") == "ok" and isinstance(r.get("result"), dict)]
            vals = [float(v) for v in vals if isinstance(v, (int, float)) and not isinstance(v, bool)
                    and math.isfinite(v)]
            row[f] = float(np.mean(vals)) if vals else None
        rows.append(row)
    rows.sort(key=lambda row: tuple(_sort_key(row[k]) for k in keys))
    return rows, figures


def thresholds(rows, keys, key):
    """Per setting of the other swept keys: the smallest value of ``key`` whose jobs all succeed, and
    whether every larger value succeeds too (monotone) -- e.g. the smallest friction coefficient at which
    the peg grasp still holds.

    Parameters
    ----------
    rows : list of dict
        Rows of ``summarize``.
    keys : list of str
        Their keys.
    key : str
        The numeric key to find the threshold of.

    Returns
    -------
    list of dict
        ``others``, ``smallest_success`` (None: no value succeeds), ``largest_failure``, ``monotone``,
        ``values`` (how many values of ``key``).
    """
    others = [k for k in keys if k != key]
    groups = {}
    for row in rows:
        if isinstance(row[key], (int, float)) and not isinstance(row[key], bool):
            groups.setdefault(tuple(canonical_json(row[k]) for k in others), []).append(row)
    out = []
    for g, grp in groups.items():
        grp.sort(key=lambda r: r[key])
        ok = [r[key] for r in grp if r["success_rate"] == 1.0]
        bad = [r[key] for r in grp if r["success_rate"] < 1.0]
        smallest = min(ok) if ok else None
        out.append({"others": {k: json.loads(v) for k, v in zip(others, g)}, "smallest_success": smallest,
                    "largest_failure": max(bad) if bad else None,
                    "monotone": smallest is not None and all(b < smallest for b in bad), "values": len(grp)})
    return out


def binned_success(records, key, bins=10):
    """Success rate of the jobs in ``bins`` equal intervals of the numeric swept ``key`` (a random
    sample has one job per point, so a threshold per point says nothing; this does).

    Parameters
    ----------
    records : list of dict
    key : str
        A swept key path with numeric values.
    bins : int

    Returns
    -------
    list of dict
        ``lo``, ``hi``, ``n``, ``success_rate`` of each bin that holds a job.
    """
    pts = [(r["params"][key], record_success(r)) for r in records
           if isinstance(r.get("params", {}).get(key), (int, float)) and not isinstance(r["params"][key], bool)]
    if not pts:
        return []
    x = np.array([p[0] for p in pts], float)
    ok = np.array([p[1] for p in pts], bool)
    edges = np.linspace(x.min(), x.max(), bins + 1)
    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, bins - 1)
    return [{"lo": float(edges[b]), "hi": float(edges[b + 1]), "n": int(np.sum(idx == b)),
             "success_rate": float(ok[idx == b].mean())} for b in range(bins) if np.any(idx == b)]


def format_value(v):
    """A table cell: ``-`` for None, 4 significant digits for a float, compact JSON for a list or mapping.

    Parameters
    ----------
    v : object

    Returns
    -------
    str
    """
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    return v if isinstance(v, str) else canonical_json(v)


def table_legend(figures):
    """What the summary table's columns mean, in words (printed under it).

    Parameters
    ----------
    figures : list of str

    Returns
    -------
    str
    """
    words = ["n: jobs at this point", "ok / error / timeout: how the jobs ended (ok: the method ran and wrote its "
             "document)", "success_rate: the share of the jobs whose document says success (an ok job can fail: "
             "the method ran and found no answer)"]
    if figures:
        words.append(f"{', '.join(figures)}: the mean over the ok jobs of that number of their documents "
                     f"(value: the optimizer's objective, e.g. the margin)")
    return "columns: " + "; ".join(words)


COUNT_COLUMNS = ("n", "ok", "error", "timeout", "success_rate")   # the columns every summary row has


def table_columns(keys, figures):
    """The summary table's columns: the swept keys, the job counts and the success rate, then the figures.

    Parameters
    ----------
    keys : list of str
        The swept keys, one column each.
    figures : list of str
        The documents' numbers averaged per row.

    Returns
    -------
    list of str
    """
    return list(keys) + list(COUNT_COLUMNS) + list(figures)


def format_table(rows, keys, figures):
    """The summary table as text, one line per row, columns right-aligned.

    Parameters
    ----------
    rows : list of dict
        Rows of ``summarize``.
    keys : list of str
    figures : list of str

    Returns
    -------
    str
    """
    cols = table_columns(keys, figures)
    cells = [[format_value(r.get(c)) for c in cols] for r in rows]
    widths = [max([len(c)] + [len(row[i]) for row in cells]) for i, c in enumerate(cols)]
    lines = [" | ".join(c.rjust(w) for c, w in zip(cols, widths)), "-+-".join("-" * w for w in widths)]
    lines += [" | ".join(x.rjust(w) for x, w in zip(row, widths)) for row in cells]
    return "\n".join(lines)


def write_csv(rows, keys, figures, path):
    """The summary table as CSV (lists and mappings as JSON text, None as an empty cell).

    Parameters
    ----------
    rows : list of dict
        Rows of ``summarize``, one CSV line each.
    keys : list of str
    figures : list of str
        With ``keys``, the columns (:func:`table_columns`).
    path : str or Path
        The CSV file, replaced if it exists.

    Returns
    -------
    Path
    """
    cols = table_columns(keys, figures)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in rows:
            w.writerow(["" if r.get(c) is None else (canonical_json(r[c]) if isinstance(r[c], (list, dict))
                                                      else r[c]) for c in cols])
    return Path(path)


def plot_summary(rows, keys, figures, path):
    """Success rate (and each figure) against the first numeric swept key.

    Parameters
    ----------
    rows : list of dict
        Rows of ``summarize``: points of the curves.
    keys : list of str
        The swept keys: the first numeric one is the x axis, the others split the curves.
    figures : list of str
        The first three that have values get a panel each under the success rate.
    path : str or Path
        The PNG to write.

    Returns
    -------
    Path or None
        None without matplotlib or without a numeric key.
    """
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    numeric = [k for k in keys if all(isinstance(r[k], (int, float)) and not isinstance(r[k], bool) for r in rows)]
    if not numeric or not rows:
        return None
    x_key = numeric[0]
    others = [k for k in keys if k != x_key]
    groups = {}
    for r in rows:
        groups.setdefault(tuple(format_value(r[k]) for k in others), []).append(r)
    panels = ["success_rate"] + [f for f in figures if any(r.get(f) is not None for r in rows)][:3]
    fig, axes = plt.subplots(len(panels), 1, figsize=(6, 2.2 * len(panels) + 0.6), sharex=True, squeeze=False)
    if len(groups) > 8 and all(len(g) == 1 for g in groups.values()):
        return _plot_random_sample(fig, axes, rows, x_key, panels, path)
    for ax, name in zip(axes[:, 0], panels):
        for g, grp in list(groups.items())[:8]:
            grp = sorted(grp, key=lambda r: r[x_key])
            xs = [r[x_key] for r in grp if r.get(name) is not None]
            ys = [r[name] for r in grp if r.get(name) is not None]
            label = ", ".join(f"{k}={v}" for k, v in zip(others, g)) or None
            ax.plot(xs, ys, "o-", ms=3, label=label)
        ax.set_ylabel("share of jobs that succeed" if name == "success_rate" else f"mean {name}")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylim(-0.05, 1.05)
    if others:
        axes[0, 0].legend(fontsize=7)
    axes[-1, 0].set_xlabel(x_key)
    fig.suptitle(f"Batch summary: {len(rows)} parameter points against {x_key}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def _plot_random_sample(fig, axes, rows, x_key, panels, path):
    """A random sample's summary plot: the success rate in bins, each figure as a scatter coloured by
    success; written to ``path``."""
    fake = [{"params": {x_key: r[x_key]}, "status": "ok", "result": {"success": r["success_rate"] == 1.0}}
            for r in rows]
    b = binned_success(fake, x_key)
    axes[0, 0].step([v["lo"] for v in b] + [b[-1]["hi"]], [v["success_rate"] for v in b] + [b[-1]["success_rate"]],
                    where="post")
    axes[0, 0].set_ylabel("success rate (binned)")
    for ax, name in zip(axes[1:, 0], panels[1:]):
        for ok, colour in ((True, "tab:green"), (False, "tab:red")):
            pts = [(r[x_key], r[name]) for r in rows
                   if r.get(name) is not None and (r["success_rate"] == 1.0) == ok]
            if pts:
                ax.scatter(*zip(*pts), s=8, c=colour, label="succeeds" if ok else "fails")
        ax.set_ylabel(name)
        ax.legend(fontsize=7)
    for ax in axes[:, 0]:
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylim(-0.05, 1.05)
    axes[-1, 0].set_xlabel(x_key)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return Path(path)
