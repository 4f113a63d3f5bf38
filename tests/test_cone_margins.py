"""One coding of the exact-cone margins and of the normal-force column: cone_margins against the constraints of
section 4.1 written out independently, the planner's smallest distance equal to the minimum of its margins,
and normal_columns pointing at f_z of every model."""
import numpy as np
import pytest

from kdh_kb.models.contact import CMOD, NORMAL_INDEX, cone_margins, normal_columns, smallest_cone_distance
from kdh_kb.planning.grasp_planning import margins_of, min_margin


class C:
    def __init__(self, model, mu_t=0.6, mu_n=0.3, f_max=40.0):
        self.model, self.mu_t, self.mu_n, self.f_max = model, mu_t, mu_n, f_max


@pytest.mark.parametrize("model", ["P", "PF", "SF"])
def test_cone_margins_are_the_exact_constraints(model):
    c = C(model)
    f = np.random.default_rng(1).normal(scale=30.0, size=(500, CMOD[model]))
    M = cone_margins(model, f, c.mu_t, c.mu_n, c.f_max)
    f_z = f[:, 0] if model == "P" else f[:, 2]
    assert np.array_equal(M["push"], -f_z) and np.allclose(M["limit"], c.f_max - np.abs(f_z))
    if model == "P":
        assert np.all(M["side"] == np.inf)
    else:     # the distance from f to the cone's side in the (|f_t|, f_z) half-plane
        f_t = np.linalg.norm(f[:, :2], axis=1)
        assert np.allclose(M["side"], (c.mu_t * -f_z - f_t) / np.sqrt(1 + c.mu_t**2), rtol=1e-12, atol=1e-12)
    if model == "SF":
        assert np.allclose(M["torsion"], c.mu_n * -f_z - np.abs(f[:, 3]))
    inside = np.all(np.stack(list(M.values())) >= 0, axis=0)
    assert inside.any() and (~inside).any()


@pytest.mark.parametrize("model", ["P", "PF", "SF"])
def test_the_planners_smallest_distance_is_the_minimum_of_its_margins(model):
    c = C(model)
    f = np.random.default_rng(2).normal(scale=30.0, size=(500, CMOD[model]))
    by_dict = np.min(np.stack(list(margins_of(c, f).values())), axis=0)
    assert np.array_equal(min_margin(c, f), smallest_cone_distance(model, f, c.mu_t, c.mu_n, c.f_max))
    assert np.allclose(min_margin(c, f), by_dict, rtol=0, atol=1e-12)


def test_normal_columns_point_at_f_z():
    contacts = [C("P"), C("PF"), C("SF"), C("PF")]
    slices, start = [], 0
    for c in contacts:
        slices.append(slice(start, start + CMOD[c.model]))
        start += CMOD[c.model]
    assert normal_columns(contacts, slices).tolist() == [0, 3, 6, 10]
    assert all(NORMAL_INDEX[m] == (0 if m == "P" else 2) for m in CMOD)
