"""object.contact_frames: the surface's Gauss frame or the paper's R(d, delta) of section 3.3."""
import numpy as np
import pytest
from conftest import PEG, TASKS

from kdh_kb.io.taskfile import load_task_text
from kdh_kb.optimization.optimize import optimize


def with_frames(path, frames, anchor="  name: peg\n"):
    text = path.read_text()
    assert anchor in text
    return load_task_text(text.replace(anchor, anchor + f"  contact_frames: {frames}\n"))


def paper_frame(n):
    """R(d, delta): d = (0,0,1) x n / sin(delta), delta = acos(z . n), by Rodrigues' formula."""
    z = np.array([0.0, 0.0, 1.0])
    delta = np.arccos(np.clip(z @ n, -1, 1))
    d = np.cross(z, n) / np.sin(delta)
    K = np.array([[0, -d[2], d[1]], [d[2], 0, -d[0]], [-d[1], d[0], 0]])
    return np.cos(delta) * np.eye(3) + np.sin(delta) * K + (1 - np.cos(delta)) * np.outer(d, d)


@pytest.mark.parametrize("path,anchor", [(PEG, "  name: peg\n"),
                                         (TASKS / "four_finger_box.yaml", "  name: box\n"),
                                         (TASKS / "peg_mixed_contacts.yaml", "  shape: cylinder\n")])
def test_paper_frames_are_R_d_delta_of_the_normals(path, anchor):
    gauss, paper = with_frames(path, "gauss", anchor), with_frames(path, "paper", anchor)
    for cg, cp in zip(gauss.grasp.contacts, paper.grasp.contacts):
        n = cg.A_oi_o[:, 2]                                         # the outward normal, the same in both
        np.testing.assert_allclose(cp.A_oi_o, paper_frame(n), atol=1e-12)
        np.testing.assert_allclose(cp.r_oi_o, cg.r_oi_o)


def test_peg_lp_margin_with_paper_frames():
    task = with_frames(PEG, "paper")
    r = optimize(task.grasp, task.force_area.vertices, solver="lp")
    assert r.success and r.value == pytest.approx(1095.2, rel=1e-3)
    g = with_frames(PEG, "gauss")
    assert optimize(g.grasp, g.force_area.vertices, solver="lp").value == pytest.approx(879.05, rel=1e-4)


def test_default_is_gauss_and_a_contact_may_choose_its_own():
    default = load_task_text(PEG.read_text())
    gauss = with_frames(PEG, "gauss")
    for a, b in zip(default.grasp.contacts, gauss.grasp.contacts):
        np.testing.assert_array_equal(a.A_oi_o, b.A_oi_o)
    text = PEG.read_text().replace("u: [90, 0], mu_t", "u: [90, 0], frame: paper, mu_t", 1)
    one = load_task_text(text).grasp.contacts
    np.testing.assert_allclose(one[0].A_oi_o, paper_frame(one[0].A_oi_o[:, 2]), atol=1e-12)
    np.testing.assert_array_equal(one[1].A_oi_o, default.grasp.contacts[1].A_oi_o)
