import textwrap

import numpy as np
import pytest
from conftest import PEG

from kdh_kb.errors import TaskError
from kdh_kb.io.sections import box_vertices
from kdh_kb.io.taskfile import load_task, load_task_text
from kdh_kb.math.hull import extreme_rows

BASE = textwrap.dedent("""\
    task: t
    units: {angle: deg}
    object: {shape: sphere, radius: 20, position: [0, 0, 0]}
    contacts:
      - {model: PF, u: [0, 0], mu_t: 0.5, f_max: 100}
      - {model: PF, u: [120, 0], mu_t: 0.5, f_max: 100}
      - {model: PF, u: [240, 0], mu_t: 0.5, f_max: 100}
    force_area:
      vertices: [[0, 0, -1, 0, 0, 0]]
    """)


def fails(text, *needles, line=None, key=None):
    with pytest.raises(TaskError) as err:
        load_task_text(text, "bad.yaml")
    msg = str(err.value)
    for n in needles:
        assert n in msg, msg
    if line is not None:
        assert f"bad.yaml:{line}" in msg, msg
    if key is not None:
        assert key in msg, msg
    return msg


def test_bare_contacts_without_hand_load():
    t = load_task_text(BASE)
    assert t.grasp.hand is None and t.grasp.ndim == 3 and t.grasp.D.shape == (0, 9)
    assert np.allclose(t.grasp.contacts[1].normal_o, [np.cos(np.deg2rad(120)), np.sin(np.deg2rad(120)), 0])


def test_peg_task_has_the_papers_64_vertices():
    t = load_task(PEG)
    V = t.force_area.vertices
    assert V.shape == (64, 6)
    assert len(np.unique(V, axis=0)) == 8  # fy, mx, mz ranges are [0, 0]
    assert V[:, 0].min() == 0 and V[:, 0].max() == 550
    assert V[:, 4].min() == -33000 and V[:, 4].max() == 0
    assert t.grasp.hand.fno == 3 and t.grasp.ndim == 3


def test_box_keep_options():
    ranges = [(0, 1), (0, 0), (0, 2), (0, 0), (-3, 0), (0, 0)]
    assert box_vertices(ranges, "all").shape == (64, 6)
    assert box_vertices(ranges, "distinct").shape == (8, 6)
    V = np.array([[0, 0, 0, 0, 0, 0], [1, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0], [0.2, 0.2, 0, 0, 0, 0],
                  [1, 0, 0, 0, 0, 0]], float)
    E = extreme_rows(V)
    assert len(E) == 3 and not any(np.allclose(e, [0.2, 0.2, 0, 0, 0, 0]) for e in E)


def test_extreme_rows_sees_a_vertex_that_sticks_out_little_in_a_large_column():
    """Forces in mN beside moments in mN*mm: a vertex 1e-4 (relative) outside the others' hull is kept, and the
    midpoint of an edge is dropped."""
    square = np.array([[0, 0, 0, 0, -3e4, 0], [300, 0, 0, 0, -3e4, 0], [0, 0, 0, 0, 3e4, 0],
                       [300, 0, 0, 0, 3e4, 0]], float)
    bump = np.array([[150, 0, 0, 0, 3e4 * (1 + 1e-4), 0]])       # just beyond the edge (0..300, +3e4)
    mid = np.array([[150, 0, 0, 0, -3e4, 0]])                      # on the edge: not a vertex
    E = extreme_rows(np.vstack([square, bump, mid]))
    assert len(E) == 5
    assert any(np.allclose(e, bump[0]) for e in E) and not any(np.allclose(e, mid[0]) for e in E)


def test_unknown_key_is_a_typo_with_its_line():
    text = BASE.replace("mu_t: 0.5, f_max: 100}\n  - {model: PF, u: [120",
                        "mu_t: 0.5, fmax: 100}\n  - {model: PF, u: [120")
    fails(text, "unknown key(s) ['fmax']", "contacts[0]", line=5)


def test_duplicate_keys_are_refused_with_both_lines():
    text = BASE.replace("units: {angle: deg}\n", "units: {angle: deg}\ntask: again\n")
    fails(text, "duplicate key 'task'", "first given on line 1", line=3)


def test_wrong_type_and_shape():
    fails(BASE.replace("radius: 20", "radius: big"), "object.radius", "'big' is not of type 'number'", line=3)
    fails(BASE.replace("position: [0, 0, 0]", "position: [0, 0]"), "object.position", "too short", line=3)


def test_a_value_that_breaks_several_rules_is_one_line_naming_each():
    msg = fails(BASE.replace("radius: 20", "radius: -0.5"), "object.radius", line=3)
    assert msg.count("\n") == 0 and msg.count("at 'object.radius'") == 1, msg
    msg = fails(PEG.read_text().replace("grid: 41", "grid: 0.5"), "planner.grid", "less than the minimum of 2",
                "not of type 'integer'")
    assert msg.count("\n") == 0, msg


def test_physically_meaningless_values():
    fails(BASE.replace("mu_t: 0.5, f_max: 100}\n  - {model: PF, u: [120",
                       "mu_t: -0.5, f_max: 100}\n  - {model: PF, u: [120"),
          "contacts[0].mu_t", "less than the minimum of 0", line=5)
    fails(BASE.replace("u: [240, 0], mu_t: 0.5, f_max: 100", "u: [240, 0], mu_t: 0.5, f_max: 0"),
          "contacts[2].f_max", "less than or equal to the minimum of 0", line=7)


def test_contact_point_off_its_surface():
    text = BASE.replace("u: [0, 0]", "point: [25, 0, 0]")
    fails(text, "contacts[0].point", "off the sphere", line=5)


def test_contact_point_on_surface_by_point():
    t = load_task_text(BASE.replace("u: [0, 0]", "point: [20, 0, 0]"))
    assert np.allclose(t.grasp.contacts[0].r_oi_o, [20, 0, 0])


def test_contact_needs_exactly_one_of_u_and_point():
    fails(BASE.replace("u: [0, 0]", "u: [0, 0], point: [20, 0, 0]"), "contacts[0]", "exactly one of")


def test_unknown_surface_and_finger():
    peg = PEG.read_text()
    fails(peg.replace("surface: side, u: [90, 0]", "surface: rim, u: [90, 0]"), "surfaces ['side', 'top', 'bottom']",
          "contacts[0].surface")
    fails(peg.replace("{finger: 3,", "{finger: 7,"), "fingers 1..3", "contacts[2].finger")


def test_unreachable_contact_names_finger_and_distance():
    peg = PEG.read_text().replace("position: [0, 0, -175]", "position: [0, 0, -400]")
    msg = fails(peg, "finger 1 cannot reach", "contacts[0]")
    assert "away from the target" in msg


def test_not_yaml_and_not_a_mapping():
    fails("task: [unclosed", "not valid YAML")
    fails("- just\n- a list\n", "a task file is a mapping")
    fails("", "empty")
    with pytest.raises(TaskError, match="cannot read"):
        load_task("/nonexistent/task.yaml")


def test_yaml_is_loaded_safely():
    fails("task: !!python/object/apply:os.system ['echo hi']\n", "not valid YAML")


def test_scientific_notation_is_a_number():
    t = load_task_text(BASE.replace("f_max: 100}\n  - {model: PF, u: [120", "f_max: 1e2}\n  - {model: PF, u: [120"))
    assert t.grasp.contacts[0].f_max == 100.0


def test_every_bundled_task_validates():
    import yaml

    from kdh_kb.resources import tasks_dir
    for path in sorted(tasks_dir().glob("*.yaml")):
        head = yaml.safe_load(path.read_text())
        if isinstance(head, dict) and "task" in head:   # sweep specs and the like have their own loader
            load_task(path)


INLINE = textwrap.dedent("""\
    task: inline
    units: {angle: deg}
    hand:
      name: pincer
      fingers:
        - name: left
          base: {position: [-40, 0, 0], rotation: {rpy: [0, 0, 0]}}
          joints:
            - {a: 0, alpha: 90, d: 0, q_min: -90, q_max: 90, tau_min: -5e5, tau_max: 5e5}
            - {a: 30, alpha: 0, q_min: -170, q_max: 170, tau_min: -5e5, tau_max: 5e5}
            - {a: 30, alpha: 0, q_min: -170, q_max: 170, tau_min: -5e5, tau_max: 5e5}
          tip_radius: 5
        - name: right
          base: {position: [40, 0, 0], rotation: {rpy: [0, 0, 180]}}
          joints:
            - {a: 0, alpha: 90, q_min: -90, q_max: 90}
            - {a: 30, alpha: 0, q_min: -170, q_max: 170}
            - {a: 30, alpha: 0, q_min: -170, q_max: 170}
          tip_radius: 5
    object: {shape: box, size: [20, 20, 20], position: [0, 0, 30]}
    contacts:
      - {finger: left, model: SF, surface: "-x", u: [0, 0], mu_t: 0.5, mu_n: 2, f_max: 5000}
      - {finger: right, model: SF, surface: "+x", u: [0, 0], mu_t: 0.5, mu_n: 2, f_max: 5000}
    force_area:
      vertices: [[0, 0, -100, 0, 0, 0]]
    """)


def test_inline_hand_with_soft_fingers():
    t = load_task_text(INLINE)
    g = t.grasp
    assert g.hand.fno == 2 and [f.jno for f in g.hand.fingers] == [3, 3]
    assert g.m == 8 and g.rank == 6 and g.ndim == 2 and g.D.shape == (6, 8)
    assert np.allclose(g.G @ g.N, 0, atol=1e-10)
    assert np.allclose(g.tau_max[:3], 5e5) and np.all(np.isinf(g.tau_max[3:]))
    for c in g.contacts:   # IK (damped least squares) put each fingertip on its contact
        f = g.hand.finger(c.finger)
        centre = f.tip_center_hand(g.joint_angles[c.finger])
        assert np.isclose(np.linalg.norm(centre - g.contact_point_h(c)), f.tip_radius, atol=1e-6)


def test_inline_hand_bad_limits_and_missing_finger():
    fails(INLINE.replace("q_min: -90, q_max: 90, tau_min", "q_min: 90, q_max: -90, tau_min"),
          "q_min is larger than q_max", "hand.fingers[0].joints[0]", line=9)
    fails(INLINE.replace("{finger: right, model: SF", "{model: SF"), "every contact names its finger", "contacts[1]")
