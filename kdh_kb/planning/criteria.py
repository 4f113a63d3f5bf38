"""The criteria of the rule-based planner (section 5): Psi, Omega, the margins behind them, a search's score.

- Psi (stability): for each contact the distance of ``f_i`` to the side surface and to the bottom face
  (``|f_z| = f_max``) of its truncated exact friction cone, 0 outside; Psi(f) = min over contacts;
- Omega (security): ``Omega(f_h) = Omega_max - sum_i |f_h,i|`` with
  ``Omega_max = sum_i sqrt((mu_i f_max,i)^2 + f_max,i^2)`` (the maximal length).
"""
from __future__ import annotations

import numpy as np

from kdh_kb.errors import KdhError
from kdh_kb.models.contact import cone_margins, smallest_cone_distance


def contact_psi(grasp, F):
    """Psi_i of every contact: distance to the truncated exact cone's side and bottom, 0 outside.

    Parameters
    ----------
    grasp : Grasp
    F : array (..., m) stacked contact forces (contact frames, pushing f_z < 0)

    Returns
    -------
    psi : array (..., n_contacts)
    binding : array (..., n_contacts) of int, index into ``constraint_keys(c)`` of the smallest margin
    """
    F = np.asarray(F, float)
    psi, binding = [], []
    for c, sl in zip(grasp.contacts, grasp.slices):
        M = margins_of(c, F[..., sl])
        stack = np.stack(list(M.values()), axis=-1)
        k = np.argmin(stack, axis=-1)
        low = np.take_along_axis(stack, k[..., None], axis=-1)[..., 0]
        psi.append(np.where(low >= 0.0, low, 0.0))
        binding.append(k)
    return np.stack(psi, axis=-1), np.stack(binding, axis=-1)


def margins_of(c, f):
    """The margins that make up Psi for one contact, in a fixed order (see ``constraint_keys``).

    ``side`` is the Euclidean distance to the cone surface; for P (no tangential force) the side is the
    push plane f_z = 0; for SF the torsion margin ``(mu_n |f_z| - |m_r|)/sqrt(1 + mu_n^2)`` is added
    (a distance in the (f_z, m_r) plane, mixing force and moment units: documented in docs/planner.md).

    Parameters
    ----------
    c : Contact
    f : (..., cmod) array, forces of contact c in its frame oi (pushing f_z < 0)

    Returns
    -------
    dict
        ``constraint_keys(c)`` -> (...) array of margins, > 0 inside (force units)
    """
    M = cone_margins(c.model, f, c.mu_t, c.mu_n, c.f_max)
    out = {"side": M["push"] if c.model == "P" else M["side"], "limit": M["limit"], "push": M["push"]}
    if c.model == "SF":
        out["torsion"] = M["torsion"] / np.sqrt(1.0 + c.mu_n**2)
    return out


def constraint_keys(c):
    """The names of the margins of contact c, in the order of ``margins_of``.

    Parameters
    ----------
    c : Contact

    Returns
    -------
    list of str
        "side", "limit", "push" and, for SF, "torsion"
    """
    return ["side", "limit", "push"] + (["torsion"] if c.model == "SF" else [])


def min_margin(c, f):
    """min of ``margins_of(c, f)`` (the hot loop of the Psi matrix).

    Parameters
    ----------
    c : Contact
    f : (..., cmod) array, forces of contact c in its frame oi

    Returns
    -------
    (...) array, the smallest margin, > 0 inside the truncated exact cone
    """
    return smallest_cone_distance(c.model, f, c.mu_t, c.mu_n, c.f_max)


def signed_margin(grasp, F):
    """min over contacts and constraints of the unclipped margins: > 0 inside, < 0 outside.

    Parameters
    ----------
    grasp : Grasp
        Its contacts (model, mu_t, mu_n, f_max) set the truncated cones.
    F : (..., m) array, stacked contact forces (contact frames)

    Returns
    -------
    (...) array
        The smallest margin over every contact and constraint, force units.
    """
    F = np.asarray(F, float)
    low = None
    for c, sl in zip(grasp.contacts, grasp.slices):
        m = min_margin(c, F[..., sl])
        low = m if low is None else np.minimum(low, m)
    return low


def psi(grasp, F):
    """Psi(f) = min over contacts of Psi_i(f_i) = max(signed margin, 0).

    Parameters
    ----------
    grasp : Grasp
        The grasp whose contacts' cones are measured.
    F : (..., m) array, contact forces f = f_p + f_h stacked in the grasp's contact order (contact frames)

    Returns
    -------
    (...) array, Psi in force units (0 outside some cone)
    """
    return np.maximum(signed_margin(grasp, F), 0.0)


def omega_max(grasp):
    """Omega_max = sum_i sqrt((mu_i f_max,i)^2 + f_max,i^2), the maximal length of the grasp forces.

    Parameters
    ----------
    grasp : Grasp
        Its contacts' mu_t and f_max.

    Returns
    -------
    float
        In the task's force unit.
    """
    return float(sum(np.hypot(c.mu_t * c.f_max, c.f_max) for c in grasp.contacts))


def omega(grasp, F_h):
    """Omega(f_h) = Omega_max - sum_i |f_h,i| (force part; an SF torsion is not a length).

    Parameters
    ----------
    grasp : Grasp
        Its contacts' models (which components are a force) and Omega_max.
    F_h : (..., m) array, stacked grasp forces (contact frames)

    Returns
    -------
    (...) array
        Omega, force units: > 0 while sum_i |f_h,i| < Omega_max.
    """
    F_h = np.asarray(F_h, float)
    total = 0.0
    for c, sl in zip(grasp.contacts, grasp.slices):
        part = F_h[..., sl][..., :3] if c.model != "P" else F_h[..., sl]
        total = total + np.linalg.norm(part, axis=-1)
    return omega_max(grasp) - total


def check_truncated(grasp):
    """The planner's criteria need a finite f_max at every contact (the cone is truncated there).

    Parameters
    ----------
    grasp : Grasp

    Raises
    ------
    KdhError
        Naming the first contact without a finite f_max.
    """
    for c in grasp.contacts:
        if not np.isfinite(c.f_max):
            raise KdhError(f"contact {c.name}: the rule-based planner needs a finite f_max (the truncated cone "
                           f"of Psi and Omega_max); give contacts[..].f_max for {c.name}")


def search_score(kind, threshold, P, Om):
    """The score a search maximises, -inf where a candidate does not qualify.

    Parameters
    ----------
    kind : str
        "stability" (Psi over ``Omega > threshold``, ``Psi > 0``) or "security" (Omega over
        ``Psi > threshold``, ``Omega > 0``)
    threshold : float, omega0 or psi0 (force units)
    P : (c, V) or (c,) array, Psi of the candidates (at the vertices)
    Om : (c, 1) or (c,) array, Omega of the candidates (broadcast against P)

    Returns
    -------
    (c, V) or (c,) array
    """
    if kind == "stability":
        return np.where((Om > threshold) & (P > 0.0), P, -np.inf)
    return np.where((P > threshold) & (Om > 0.0), Om, -np.inf)


def first_within(values, tol):
    """Index of the first entry within ``tol`` of the largest of ``values`` (n,): the round-off-proof argmax.

    Parameters
    ----------
    values : (n,) array
    tol : float

    Returns
    -------
    int
    """
    return int(np.argmax(values >= np.max(values) - tol))
