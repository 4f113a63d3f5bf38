"""The usable part of the spherical fingertips (task key ``fingertip``)."""
import numpy as np
import pytest

from kdh_kb.documents.simulate import simulate_document
from kdh_kb.errors import TaskError
from kdh_kb.io.taskfile import load_task
from kdh_kb.resources import find_task


def _peg(tmp_path, fingertip, steps=5):
    text = find_task("peg_in_hole").read_text().split("\nmotions:")[0] + fingertip + """
motions:
  - type: FREE_MOVE
    name: lift
    motion_spec: {axis_direction: [0, 0, 1], s_ges: 2, duration: 1.0, steps: %d}
""" % steps
    p = tmp_path / "t.yaml"
    p.write_text(text)
    return load_task(p)


def test_the_default_is_the_kdh_half_sphere(tmp_path):
    task = _peg(tmp_path, "")
    rc = task.rolling_contacts[0]
    assert task.fingertip.rolling_keywords() == {} and rc.tip_cos_min == 0.0 and rc.tip_axis == (1.0, 0.0, 0.0)
    assert rc.on_hemisphere(np.array([0.0, 1.5])) and not rc.on_hemisphere(np.array([np.pi, 0.0]))


def test_a_whole_sphere_and_a_narrow_cap(tmp_path):
    whole = _peg(tmp_path, "\nfingertip: {usable_angle: 180}\n").rolling_contacts[0]
    assert whole.on_hemisphere(np.array([np.pi, 0.0])) and whole.on_hemisphere(np.array([0.0, -1.5]))
    cap = _peg(tmp_path, "\nfingertip: {usable_angle: 30, axis: [0, 0, 2]}\n").rolling_contacts[0]
    assert cap.tip_axis == (0.0, 0.0, 1.0) and np.isclose(cap.tip_cos_min, np.cos(np.deg2rad(30)))
    assert cap.on_hemisphere(np.array([0.0, np.deg2rad(61)])) and not cap.on_hemisphere(np.array([0.0, np.deg2rad(59)]))


def test_a_contact_outside_the_usable_cap_stops_the_motion(tmp_path):
    """The peg's contacts lie on the KDH's half sphere (the motion runs); on a cap of 1 deg about x they
    do not, and the first step says so."""
    doc = simulate_document(_peg(tmp_path, ""))
    assert not [e for e in doc["events"] if e["stop"]]
    doc = simulate_document(_peg(tmp_path, "\nfingertip: {usable_angle: 1}\n"))
    ev = [e for e in doc["events"] if e["kind"] == "loss_of_reach"]
    assert ev and ev[0]["stop"] and ev[0]["step"] == 0 and "usable cap (1 deg" in ev[0]["message"]


@pytest.mark.parametrize("spec, key", [("{usable_angle: 200}", "usable_angle"), ("{axis: [0, 0, 0]}", "axis")])
def test_a_bad_fingertip_key_is_refused_with_its_key(tmp_path, spec, key):
    with pytest.raises(TaskError, match=key) as exc:
        _peg(tmp_path, f"\nfingertip: {spec}\n")
    assert exc.value.key_path == f"fingertip.{key}"
