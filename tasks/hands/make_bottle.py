"""Write bottle.stl: a closed, bottle-like body of revolution about its z axis (metres).

A rounded base, a cylindrical body of radius 32 mm from z = -70 mm to +60 mm, a shoulder narrowing to a
neck of radius 13 mm, the neck up to z = 115 mm with a flat top; 64 sections around the axis and rings
every 5 mm along the body (so the smoothed normals of the body stay radial up to 5 mm from its ends).
The grasp task (allegro_bottle.yaml) puts its fingertips on the cylindrical body.  Run: python make_bottle.py
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

BODY_RADIUS, NECK_RADIUS = 0.032, 0.013
SECTIONS = 64


def bottle_profile():
    """(radius, height) polyline from the bottom centre to the top centre (metres)."""
    base = [(0.0, -0.075)] + [(BODY_RADIUS - 0.005 + 0.005 * np.sin(a), -0.070 - 0.005 * np.cos(a))
                              for a in np.linspace(0.0, np.pi / 2, 5)]
    shoulder = [(NECK_RADIUS + (BODY_RADIUS - NECK_RADIUS) * np.cos(a), 0.060 + 0.030 * np.sin(a))
                for a in np.linspace(0.0, np.pi / 2, 7)]
    body = [(BODY_RADIUS, z) for z in np.linspace(-0.065, 0.055, 25)]   # rings every 5 mm: smooth normals
    return np.array(base + body + shoulder + [(NECK_RADIUS, 0.115), (0.0, 0.115)])


def bottle_mesh():
    mesh = trimesh.creation.revolve(bottle_profile(), sections=SECTIONS)
    mesh.merge_vertices()
    if mesh.volume < 0:
        mesh.invert()
    assert mesh.is_watertight and mesh.is_winding_consistent
    return mesh


if __name__ == "__main__":
    out = Path(__file__).with_name("bottle.stl")
    bottle_mesh().export(out)
    print(out)
