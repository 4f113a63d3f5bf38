import numpy as np
import pytest

from kdh_kb.models.contact import (
    CMOD,
    cone_margins,
    contact_matrix,
    friction_constraints,
    in_cone,
    in_pyramid,
)

MU, MU_N, FMAX = 0.4, 2.0, 100.0


def test_contact_matrices_have_the_papers_shape():
    for model, cmod in CMOD.items():
        Q = contact_matrix(model)
        assert Q.shape == (6, cmod)
        assert np.linalg.matrix_rank(Q) == cmod
    assert contact_matrix("P")[2, 0] == 1
    assert contact_matrix("SF")[5, 3] == 1  # torsion about the normal


def test_friction_matrix_dimensions_are_2cmod_by_cmod():
    for model, cmod in CMOD.items():
        F, c = friction_constraints(model, MU, MU_N, FMAX)
        assert F.shape == (2 * cmod, cmod) and c.shape == (2 * cmod,)


def test_pure_normal_push_is_feasible_for_every_model():
    for model, cmod in CMOD.items():
        f = np.zeros(cmod)
        f[0 if model == "P" else 2] = -50.0
        assert in_pyramid(model, f, MU, MU_N, FMAX)
        assert in_cone(model, f, MU, MU_N, FMAX)


def test_pulling_and_overload_are_infeasible():
    for model, cmod in CMOD.items():
        k = 0 if model == "P" else 2
        for fz in (+1.0, -FMAX - 1.0):
            f = np.zeros(cmod)
            f[k] = fz
            assert not in_pyramid(model, f, MU, MU_N, FMAX)
            assert not in_cone(model, f, MU, MU_N, FMAX)


def test_soft_finger_pure_twist_is_never_feasible():
    """The printed SF rows would allow (indeed demand) torsion above mu_n |f_z|; the derived rows do not."""
    for mr in (1.0, -1.0, 1e-3):
        assert not in_pyramid("SF", [0, 0, 0, mr], MU, MU_N, FMAX)
        assert not in_cone("SF", [0, 0, 0, mr], MU, MU_N, FMAX)


def test_soft_finger_torsion_limit_is_mu_n_times_normal_force():
    fz = -10.0
    for mr, ok in ((MU_N * 10 * 0.99, True), (-MU_N * 10 * 0.99, True), (MU_N * 10 * 1.01, False),
                   (-MU_N * 10 * 1.01, False), (0.0, True)):
        f = [0, 0, fz, mr]
        assert in_pyramid("SF", f, MU, MU_N, FMAX) == ok
        assert in_cone("SF", f, MU, MU_N, FMAX) == ok


def test_inscribed_pyramid_lies_inside_the_cone_and_the_circumscribed_one_contains_it():
    rng = np.random.default_rng(1)
    f = np.column_stack([rng.uniform(-60, 60, (20000, 2)), rng.uniform(-110, 5, 20000)])
    ins = in_pyramid("PF", f, MU, 0, FMAX, "inscribed")
    cone = in_cone("PF", f, MU, 0, FMAX)
    circ = in_pyramid("PF", f, MU, 0, FMAX, "circumscribed")
    assert ins.sum() > 1000
    assert np.all(cone[ins])          # inscribed pyramid inside the cone
    assert np.all(circ[cone])         # cone inside the circumscribed pyramid
    assert (cone & ~ins).any() and (circ & ~cone).any()  # and both are strict


def test_pyramid_corner_touches_the_cone():
    """The inscribed pyramid's edge (|f_x| = |f_y| = mu/sqrt2 |f_z|) lies exactly on the cone."""
    fz = -10.0
    e = MU / np.sqrt(2) * 10.0
    m = cone_margins("PF", [e, e, fz], MU, 0, FMAX)
    assert abs(m["side"]) < 1e-12


def test_side_margin_is_the_euclidean_distance_to_the_cone_surface():
    """Closed form: from a point on the axis at height h the distance to the cone is h sin(atan mu)."""
    h = 30.0
    m = cone_margins("PF", [0.0, 0.0, -h], MU, 0, FMAX)
    assert np.isclose(m["side"], h * np.sin(np.arctan(MU)))
    assert np.isclose(m["limit"], FMAX - h) and np.isclose(m["push"], h)


def test_wrong_model_or_size_is_refused():
    with pytest.raises(ValueError, match="one of P, PF, SF"):
        contact_matrix("XX")
    with pytest.raises(ValueError, match="3 components"):
        cone_margins("PF", [1.0, 2.0], MU, 0, FMAX)
