"""Bench case ``plots``: the cost of the pictures, each against a bare figure saved in the same run."""
from __future__ import annotations

import numpy as np

from kdh_kb.bench.runner import bench_case, best_time
from kdh_kb.resources import find_task


@bench_case("plots")
def bench_plots(quick=False):
    """Fig. 8 (3 contacts x 64 vertices, two panels) and Fig. 9 of the peg, drawn and saved as PNG, against
    a figure of the same size with nothing in it saved the same way (the fixed cost of a PNG).

    Parameters
    ----------
    quick : bool
        1 round instead of 3.

    Returns
    -------
    list of dict
        One bench row per figure (ms), against the empty figure.
    """
    from kdh_kb.documents.contract import per_vertex_contact_forces
    from kdh_kb.documents.grasp import grasp_document
    from kdh_kb.io.taskfile import load_task
    from kdh_kb.viz.plots import (
        friction_cone_figure,
        png_bytes,
        require_matplotlib,
        scene_figure,
    )

    plt = require_matplotlib()
    task = load_task(find_task("peg_in_hole"))
    g, W = task.grasp, task.force_area.vertices
    doc = grasp_document(task)
    lam = np.array([5400.0, 6300.0, 5200.0])          # the paper's result: forces of a realistic size
    F = per_vertex_contact_forces(g, g.contact_force(W, lam))
    panels = [("stability", F), ("security", F)]
    doc["contact_forces"] = F
    repeat = 1 if quick else 3

    def draw(make):
        fig = make()
        png_bytes(fig)
        plt.close(fig)

    def cones():
        return friction_cone_figure(doc["contacts"], panels)[0]

    def scene():
        return scene_figure(task, doc)[0]

    rows = []
    for what, make in (("Fig. 8, 2 panels x 3 contacts x 64 vertices", cones),
                       ("Fig. 9, 3 x 64 force arrows", scene)):
        size = make()
        w, h = size.get_size_inches()
        dpi = size.dpi
        plt.close(size)
        t_ours = best_time(lambda make=make: draw(make), repeat=repeat, number=1)
        t_base = best_time(lambda w=w, h=h, dpi=dpi: draw(lambda: plt.figure(figsize=(w, h), dpi=dpi)),
                           repeat=repeat, number=1)
        rows.append({"what": what + ", drawn and saved as PNG", "value": t_ours * 1e3, "unit": "ms",
                     "baseline": t_base * 1e3, "baseline_what": "an empty figure of the same size saved as PNG",
                     "ratio": t_ours / t_base})
    return rows
