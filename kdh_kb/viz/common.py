"""What every picture shares: matplotlib on demand, reading documents (numpy or jsonable form), one colour
per meaning, the resolution.

Colours mean one thing in every picture: green a contact force inside its exact friction cone (accepted),
red one outside it (rejected, or the cone's border where a margin reaches zero), dark grey the cone at
f_max and every limit, blue the normal force |f_z| and the cone at its height, the hand grey and orange,
the object light blue, the hole brown.
"""
from __future__ import annotations

import io
import math

import numpy as np

from kdh_kb.errors import KdhError, MissingExtraError
from kdh_kb.models.contact import CMOD

FORMATS = ("png", "svg")
DPI = 150                          # pictures for a page: text stays readable when printed
INSIDE, OUTSIDE, LIMIT, NORMAL = "tab:green", "tab:red", "0.15", "tab:blue"
HAND, JOINT, OBJECT, HOLE = "0.3", "tab:orange", "tab:cyan", "tab:brown"


def require_matplotlib():
    """Import matplotlib with the headless Agg backend; a missing install becomes a KdhError.

    Returns
    -------
    module
        ``matplotlib.pyplot``.

    Raises
    ------
    MissingExtraError
        When matplotlib is not installed (the ``plot`` extra).
    """
    try:
        import matplotlib
        matplotlib.use("Agg", force=True)
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise MissingExtraError(f"pictures need matplotlib ({exc}); install it with: "
                                f"pip install \"kdh_kb[plot]\"") from None
    return plt


# ------------------------------------------------------------------------------------------------
# reading documents (numpy or jsonable form)
def _float(x, default=math.inf):
    """A number from a document; None (jsonable's inf) becomes ``default``."""
    return default if x is None else float(x)


def _array(x, dtype=float):
    return np.asarray([np.nan if v is None else v for v in np.ravel(np.asarray(x, dtype=object))],
                      dtype=dtype).reshape(np.shape(np.asarray(x, dtype=object)))


def contact_forces_of(doc):
    """(label, forces) of a document: forces a list over vertices of per-contact force arrays.

    plan / optimize documents carry ``contact_forces``; a grasp document only the manipulation forces f_p.

    Parameters
    ----------
    doc : dict
        A grasp, plan, optimize or lambda document.

    Returns
    -------
    label : str
        What the forces are, for a caption.
    forces : list
        Over the K vertices: one array per contact (its cmod components, contact frame).
    """
    if doc.get("contact_forces") is not None:
        return "f = f_p + f_h", doc["contact_forces"]
    if doc.get("manipulation_forces") is not None:
        return "f_p (manipulation force, no grip force)", doc["manipulation_forces"]
    raise KdhError(f"the {doc.get('command', '?')} document has neither 'contact_forces' nor "
                   f"'manipulation_forces': nothing to draw in the friction cones")


def search_panels(doc):
    """The panels of Fig. 8: [(title, forces)], stability and security side by side when present.

    A plan document may carry ``searches``: a dict ``{name: {"contact_forces": ..., ...}}`` or a list of
    dicts with a ``name``; every search with contact forces becomes a panel (stability first).

    Parameters
    ----------
    doc : dict
        Any document with forces; each search of a plan document is a panel of its own.

    Returns
    -------
    list of tuple
        ``(title, forces, source)``: forces as :func:`contact_forces_of` gives them, source the search
        (or the document) they come from.
    """
    searches = doc.get("searches")
    panels = []
    if isinstance(searches, dict):
        searches = [dict(v, name=v.get("name", k)) for k, v in searches.items() if isinstance(v, dict)]
    for s in searches or []:
        if s.get("contact_forces") is not None:
            panels.append((f"{s['name']} search", s["contact_forces"], s))
    panels.sort(key=lambda p: (0 if "stab" in p[0] else 1 if "secur" in p[0] else 2))
    if panels and doc.get("contact_forces") is not None:
        # the document's own answer gets a panel of its own unless one of the searches is that answer
        if not any(same_forces(p[1], doc["contact_forces"]) for p in panels):
            panels.append((f"{doc.get('command', 'plan')} result", doc["contact_forces"], doc))
    if not panels:
        label, F = contact_forces_of(doc)
        panels.append((f"{doc.get('command', 'grasp')}: {label}", F, doc))
    return panels


def same_forces(A, B, tol=1e-9):
    """Whether two lists (vertices) of per-contact forces are equal; contacts may differ in size (P/PF/SF).

    Parameters
    ----------
    A, B : list
        Over vertices, of per-contact force arrays.
    tol : float
        Absolute tolerance on every component.

    Returns
    -------
    bool
    """
    if len(A) != len(B):
        return False
    for a_k, b_k in zip(A, B):
        if len(a_k) != len(b_k):
            return False
        for a, b in zip(a_k, b_k):
            a, b = np.asarray(a, float), np.asarray(b, float)
            if a.shape != b.shape or not np.allclose(a, b, rtol=tol, atol=tol):
                return False
    return True


def per_contact(forces, contacts):
    """A list over vertices of per-contact forces -> a list over contacts of (K, cmod) arrays.

    Parameters
    ----------
    forces : list
        Over the K vertices: one sequence of cmod components per contact.
    contacts : list of dict
        The document's contacts (each ``model`` gives its cmod).

    Returns
    -------
    list of (K, cmod) ndarray
        One per contact.
    """
    K = len(forces)
    out = []
    for i, c in enumerate(contacts):
        cmod = CMOD[c["model"]]
        Fi = np.asarray([np.asarray(forces[k][i], float) for k in range(K)], float).reshape(K, cmod)
        out.append(Fi)
    return out




def png_bytes(fig):
    """A figure as PNG bytes (for the HTML report).

    Parameters
    ----------
    fig : matplotlib Figure

    Returns
    -------
    bytes
    """
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=fig.dpi, bbox_inches="tight")
    return buf.getvalue()
