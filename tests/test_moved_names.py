"""Names that moved to a module of their own are still found where callers read them: the flat surfaces in
math.surfaces, the chain's names in models.kinematics, the contact geometry in peg.insertion, the
Runge-Kutta steps and the rolling algebra in motion.rolling, the rotation exponential and logarithm in
motion.moves and motion.compliance, the key paths and their lines in io.yaml_lines."""
import pytest

from kdh_kb.io import locations, yaml_lines
from kdh_kb.math import planar_surfaces, rigid, surfaces
from kdh_kb.models import chain, kinematics
from kdh_kb.motion import compliance, moves, rk4, rolling, rolling_math
from kdh_kb.peg import contacts, insertion


@pytest.mark.parametrize("old, new, names", [
    (surfaces, planar_surfaces, ["Plane", "BoxFace"]),
    (kinematics, chain, ["ChainStack", "cross_columns", "Z_AXIS"]),
    (insertion, contacts, ["rot2", "point_jacobian", "generalized_force", "wrench_about", "contact_candidates",
                           "is_wedged"]),
    (rolling, rk4, ["rk4_step", "integrate"]),
    (rolling, rolling_math, ["contact_angle_rotation", "left_inverse_solve", "skew_times"]),
    (moves, rigid, ["so3_exp"]),
    (compliance, rigid, ["so3_log"]),
    (yaml_lines, locations, ["key_path_str", "line_of", "located_error"]),
])
def test_a_moved_name_is_the_same_object_in_its_old_module(old, new, names):
    for name in names:
        assert getattr(old, name) is getattr(new, name), name


def test_the_old_module_still_refuses_a_name_it_never_had():
    with pytest.raises(AttributeError, match="no attribute 'Torus'"):
        surfaces.Torus    # noqa: B018
    with pytest.raises(ImportError):
        from kdh_kb.math.surfaces import Torus  # noqa: F401
