"""Contact models P, PF and SF (sections 4.1 and 6.1).

A contact force ``f_i`` is given in the contact frame oi (origin at the contact point on the object,
z = the object's outward normal) and is the force the finger exerts on the object.  A pushing finger
has ``f_z <= 0`` (the paper's sign).  Components per model:

- P  (cmod 1): ``(f_z,)``
- PF (cmod 3): ``(f_x, f_y, f_z)``
- SF (cmod 4): ``(f_x, f_y, f_z, m_r)`` with m_r the torsion about the normal.

The exact model constraints (4.1) are ``f_z <= 0``, ``|f_z| <= f_max``, ``|f_t| <= mu_t |f_z|`` and,
for SF, ``|m_r| <= mu_n |f_z|``.  Section 6.1 replaces the circular cone by a four-sided pyramid,
``F_i f_i >= c_i``.  The printed SF rows ``(0, 0, +-mu_n, 1)`` would demand ``m_r >= mu_n |f_z|``;
the rows derived from ``|m_r| <= -mu_n f_z`` are ``(0, 0, -mu_n, +-1)``.
"""
from __future__ import annotations

import numpy as np

CMOD = {"P": 1, "PF": 3, "SF": 4}
NORMAL_INDEX = {"P": 0, "PF": 2, "SF": 2}     # where f_z stands among a contact's components

# Pyramid choices: "inscribed" (mu' = mu/sqrt(2): the pyramid lies inside the cone, conservative,
# the paper's Fig. 7) and "circumscribed" (mu' = mu: the pyramid's edges reach outside the cone).
PYRAMIDS = {"inscribed": 1.0 / np.sqrt(2.0), "circumscribed": 1.0}


def check_model(model):
    """The contact model name, checked.

    Parameters
    ----------
    model : str
        One of ``"P"``, ``"PF"``, ``"SF"``.

    Returns
    -------
    str
        ``model`` unchanged.

    Raises
    ------
    ValueError
        When ``model`` is none of them.
    """
    if model not in CMOD:
        raise ValueError(f"contact model must be one of P, PF, SF, got {model!r}")
    return model


def contact_matrix(model):
    """Q_i: maps the contact force components to a wrench (force, moment) in frame oi.

    Parameters
    ----------
    model : str
        ``"P"``, ``"PF"`` or ``"SF"``.

    Returns
    -------
    (6, cmod) array
        Q_i with cmod = 1, 3 or 4: f_z onto the normal force; for SF m_r onto the moment about z.
    """
    check_model(model)
    if model == "P":
        Q = np.zeros((6, 1))
        Q[2, 0] = 1.0
    elif model == "PF":
        Q = np.zeros((6, 3))
        Q[:3, :3] = np.eye(3)
    else:
        Q = np.zeros((6, 4))
        Q[:3, :3] = np.eye(3)
        Q[5, 3] = 1.0
    return Q


def friction_constraints(model, mu_t, mu_n, f_max, pyramid="inscribed"):
    """Friction matrix F_i and constraint vector c_i with ``F_i f_i >= c_i`` (6.1).

    Row order: pushing (-f_z >= 0); for PF/SF the four pyramid sides (+f_x, -f_x, +f_y, -f_y);
    for SF the two torsion rows (+m_r, -m_r); last the force limit (f_z >= -f_max).

    Parameters
    ----------
    model : str
        ``"P"``, ``"PF"`` or ``"SF"``.
    mu_t : float
        Coefficient of tangential friction; the pyramid sides use mu' = ``PYRAMIDS[pyramid]`` * mu_t.
    mu_n : float
        Coefficient of torsional friction (SF rows only; units of length: m_r is a moment).
    f_max : float
        Largest normal force magnitude (force units).
    pyramid : str
        ``"inscribed"`` (mu/sqrt(2), conservative) or ``"circumscribed"`` (mu).

    Returns
    -------
    F : (R, cmod) array
        R = 2 (P), 6 (PF) or 8 (SF) rows.
    c : (R,) array
        Zeros, except -f_max in the last row.

    Raises
    ------
    ValueError
        For an unknown model or pyramid.

    Examples
    --------
    >>> F, c = friction_constraints("P", 0.0, 0.0, 10.0)
    >>> F.ravel().tolist(), c.tolist()
    ([-1.0, 1.0], [0.0, -10.0])
    """
    check_model(model)
    if pyramid not in PYRAMIDS:
        raise ValueError(f"pyramid must be one of {sorted(PYRAMIDS)}, got {pyramid!r}")
    m = PYRAMIDS[pyramid] * mu_t
    if model == "P":
        F = np.array([[-1.0], [1.0]])
        c = np.array([0.0, -f_max])
        return F, c
    rows = [
        [0.0, 0.0, -1.0],
        [1.0, 0.0, -m],
        [-1.0, 0.0, -m],
        [0.0, 1.0, -m],
        [0.0, -1.0, -m],
    ]
    if model == "PF":
        rows.append([0.0, 0.0, 1.0])
        return np.array(rows), np.array([0, 0, 0, 0, 0, -f_max], dtype=float)
    rows = [r + [0.0] for r in rows]
    rows += [[0.0, 0.0, -mu_n, 1.0], [0.0, 0.0, -mu_n, -1.0], [0.0, 0.0, 1.0, 0.0]]
    return np.array(rows), np.array([0, 0, 0, 0, 0, 0, 0, -f_max], dtype=float)


FRICTION_ROW_NAMES = {
    "P": ["push (f_z <= 0)", "force limit (|f_z| <= f_max)"],
    "PF": ["push (f_z <= 0)", "friction +x", "friction -x", "friction +y", "friction -y",
           "force limit (|f_z| <= f_max)"],
    "SF": ["push (f_z <= 0)", "friction +x", "friction -x", "friction +y", "friction -y",
           "torsion +", "torsion -", "force limit (|f_z| <= f_max)"],
}


def normal_columns(contacts, slices):
    """The column of each contact's normal force f_z,i in the stacked contact force f.

    Parameters
    ----------
    contacts : sequence
        Contacts, each with a ``model`` attribute (``"P"``, ``"PF"`` or ``"SF"``).
    slices : sequence of slice
        Each contact's columns in f, in the same order.

    Returns
    -------
    (n,) int array
        One column index per contact.

    Examples
    --------
    >>> normal_columns([type("C", (), {"model": m}) for m in ("P", "PF")], [slice(0, 1), slice(1, 4)]).tolist()
    [0, 3]
    """
    return np.array([sl.start + NORMAL_INDEX[c.model] for c, sl in zip(contacts, slices)], dtype=int)


def split_components(model, f):
    """The tangential force, normal force and torsion of contact forces; absent components are 0.

    Parameters
    ----------
    model : str
        Which components ``f`` has: P (f_z), PF (f_x, f_y, f_z) or SF (f_x, f_y, f_z, m_r).
    f : (..., cmod) array_like
        Contact forces in frame oi, one per row.

    Returns
    -------
    f_t : (..., 2) array
        (f_x, f_y).
    f_z : (...) array
        Normal force (<= 0 when pushing).
    m_r : (...) array
        Torsion about the normal.

    Raises
    ------
    ValueError
        When the last axis of ``f`` is not the model's cmod.
    """
    f = np.asarray(f, dtype=float)
    if f.shape[-1] != CMOD[check_model(model)]:
        raise ValueError(f"a {model} contact force has {CMOD[model]} components, got {f.shape[-1]}")
    f_z = f[..., NORMAL_INDEX[model]]
    if model == "P":
        return np.zeros(f.shape[:-1] + (2,)), f_z, np.zeros(f.shape[:-1])
    m_r = f[..., 3] if model == "SF" else np.zeros(f.shape[:-1])
    return f[..., :2], f_z, m_r


def cone_margins(model, f, mu_t, mu_n, f_max):
    """Signed margins of the exact (circular-cone) constraints; all >= 0 inside.  The one coding of them.

    - ``push``: -f_z (the normal force pushes)
    - ``side``: Euclidean distance to the cone's side surface, (mu_t |f_z| - |f_t|)/sqrt(1 + mu_t^2)
      (for P the tangential force is 0 and the side is not a constraint: +inf)
    - ``limit``: f_max - |f_z| (distance to the bottom face of the truncated cone at f_max)
    - ``torsion`` (SF only): mu_n |f_z| - |m_r|

    Parameters
    ----------
    model : str
        ``"P"``, ``"PF"`` or ``"SF"``.
    f : (..., cmod) array_like
        Contact force components in frame oi.
    mu_t, mu_n : float
        Tangential and torsional friction coefficients.
    f_max : float
        Largest normal force magnitude.

    Returns
    -------
    dict of str to (...) array
        The margins above, broadcast over the leading axes of ``f`` (force units; torsion in moment units).

    Examples
    --------
    >>> {k: float(v) for k, v in cone_margins("PF", np.array([3.0, 4.0, -10.0]), 1.0, 0.0, 12.0).items()}
    {'push': 10.0, 'limit': 2.0, 'side': 3.5355339059327373}
    """
    f = np.asarray(f, dtype=float)
    if f.shape[-1] != CMOD[check_model(model)]:
        raise ValueError(f"a {model} contact force has {CMOD[model]} components, got {f.shape[-1]}")
    push = -f[..., NORMAL_INDEX[model]]
    out = {"push": push, "limit": f_max - np.abs(push)}
    if model == "P":
        out["side"] = np.full(np.shape(push), np.inf)
    else:
        out["side"] = (mu_t * push - np.hypot(f[..., 0], f[..., 1])) / np.sqrt(1.0 + mu_t**2)
    if model == "SF":
        out["torsion"] = mu_n * push - np.abs(f[..., 3])
    return out


def smallest_cone_distance(model, f, mu_t, mu_n, f_max):
    """The smallest of :func:`cone_margins` as distances: push, side and limit as they are, the SF torsion
    margin divided by sqrt(1 + mu_n^2) (its distance in the (f_z, m_r) plane, mixing force and moment
    units); the side of a P contact is its push plane.

    Parameters
    ----------
    model, f, mu_t, mu_n, f_max
        As for :func:`cone_margins`: the model name, the forces (..., cmod) and the friction numbers.

    Returns
    -------
    (...) array
        > 0 inside, < 0 outside.

    Examples
    --------
    >>> float(smallest_cone_distance("SF", np.array([0.0, 0.0, -10.0, 4.0]), 1.0, 0.5, 12.0))
    0.8944271909999159
    """
    M = cone_margins(model, f, mu_t, mu_n, f_max)
    low = np.minimum(M["push"], M["limit"])
    if model != "P":
        low = np.minimum(low, M["side"])
    if model == "SF":
        low = np.minimum(low, M["torsion"] / np.sqrt(1.0 + mu_n**2))
    return low


def in_cone(model, f, mu_t, mu_n, f_max, tol=0.0):
    """True where the force satisfies the exact model constraints of 4.1 (every margin of :func:`cone_margins`
    >= -tol).

    Parameters
    ----------
    model, f, mu_t, mu_n, f_max
        The arguments of :func:`cone_margins` (f of shape (..., cmod)).
    tol : float
        Slack allowed on every margin (the same number for force and torsion margins).

    Returns
    -------
    (...) bool array
    """
    margins = cone_margins(model, f, mu_t, mu_n, f_max)
    ok = np.ones(np.shape(margins["push"]), dtype=bool)
    for v in margins.values():
        ok &= v >= -tol
    return ok


def in_pyramid(model, f, mu_t, mu_n, f_max, pyramid="inscribed", tol=0.0):
    """True where ``F_i f >= c_i - tol`` (the linearised constraints of 6.1).

    Parameters
    ----------
    model : str
        ``"P"``, ``"PF"`` or ``"SF"``.
    f : (..., cmod) array_like
        Forces to test, in their contact frames.
    mu_t, mu_n, f_max : float
        Friction coefficients and force limit of :func:`friction_constraints`.
    pyramid : str
        ``"inscribed"`` or ``"circumscribed"``.
    tol : float
        Slack allowed on every row.

    Returns
    -------
    (...) bool array
    """
    F, c = friction_constraints(model, mu_t, mu_n, f_max, pyramid)
    return np.all(np.asarray(f, float) @ F.T - c >= -tol, axis=-1)
