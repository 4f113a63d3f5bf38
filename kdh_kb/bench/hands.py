"""Bench case ``hands``: forward kinematics and Jacobians of hands read from robot descriptions against
the DH path, measured in the same run."""
from __future__ import annotations

import numpy as np

from kdh_kb.bench.runner import bench_case, best_time
from kdh_kb.resources import find_task


def _fk_and_jacobians(hand, Q):
    """Every finger's tip-centre pose and Jacobian at each row of joint values (list per finger)."""
    for q in Q:
        for f, qf in zip(hand.fingers, q):
            f.forward_hand(qf)
            f.jacobian(qf, f.tip_center)


def _dh_sixteen_joint_hand(loaded):
    """Four 4-joint DH fingers with the loaded fingers' bases and link lengths (the same work per joint)."""
    from kdh_kb.models.kinematics import Finger, Hand, Joint

    fingers = []
    for f in loaded.fingers:
        links = [j.length for j in f.joints]
        joints = [Joint(a=a, alpha=np.pi / 2 if k == 0 else 0.0, q_min=j.q_min, q_max=j.q_max)
                  for k, (a, j) in enumerate(zip(links, f.joints))]
        fingers.append(Finger(f.name, f.r_b_h, f.A_b_h, joints, f.tip_radius))
    return Hand("dh16", fingers)


@bench_case("hands")
def bench_hands(quick=False):
    """FK + Jacobian of the loaded 16-joint hand (URDF) vs a 16-joint DH hand, and of the KDH read from
    kdh.urdf vs the built-in DH KDH (the same chain), 20 configurations each.

    Parameters
    ----------
    quick : bool
        2 rounds instead of 5.

    Returns
    -------
    list of dict
        One bench row per pair (loaded hand against its DH baseline).
    """
    from kdh_kb.io.taskfile import load_task

    rows = []
    rng = np.random.default_rng(0)
    pairs = [("16-joint hand from allegro_like.urdf", "allegro_bottle", None),
             ("KDH from kdh.urdf", "peg_in_hole_urdf", "peg_in_hole")]
    for what, name, builtin in pairs:
        loaded = load_task(find_task(name)).grasp.hand
        dh = _dh_sixteen_joint_hand(loaded) if builtin is None else load_task(find_task(builtin)).grasp.hand
        Q = [[rng.uniform(np.maximum(f.q_min, -3), np.minimum(f.q_max, 3)) for f in loaded.fingers]
             for _ in range(20)]
        repeat = 2 if quick else 5
        t_loaded = best_time(lambda h=loaded, Q=Q: _fk_and_jacobians(h, Q), repeat=repeat)
        t_dh = best_time(lambda h=dh, Q=Q: _fk_and_jacobians(h, Q), repeat=repeat)
        n = sum(f.jno for f in loaded.fingers)
        rows.append({"what": f"{what}: FK + Jacobian, {n} joints, per configuration", "value": t_loaded / 20 * 1e6,
                     "unit": "us", "baseline": t_dh / 20 * 1e6, "baseline_what": "DH joints", "ratio": t_dh / t_loaded})
    return rows
