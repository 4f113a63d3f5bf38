"""Whitney's jamming diagram of the peg in the hole: small angles, forces by the support on the peg, about the
tip centre (conventions: :mod:`kdh_kb.peg.insertion`; the derivation: docs/force-simulator.md).
"""
from __future__ import annotations


def jamming_lines(mu, lam):
    r"""The two two-point-contact lines of the jamming diagram, M/(r F_z) = a + b F_x/F_z.

    Re-derived here (docs/force-simulator.md): tip corner on one wall, the opposite hole edge on the peg's
    side at the axial distance l above the tip, both sliding, ``lam = l / (2 r mu)``:

    .. math:: M/(r F_z) = \mp\lambda + \mu (1 + \lambda) F_x / F_z,\qquad |F_x/F_z| \le 1/\mu

    The peg slides in for points between the lines (and |F_x/F_z| <= 1/mu); above, below or beyond it jams.

    Parameters
    ----------
    mu : float
        Coulomb friction coefficient.
    lam : float
        l / (2 r mu), dimensionless.

    Returns
    -------
    tuple of (float, float)
        ((a_lower, b), (a_upper, b)) with a = -+lam and b = mu (1 + lam).
    """
    b = mu * (1.0 + lam)
    return (-lam, b), (lam, b)
