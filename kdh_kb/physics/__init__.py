"""The MuJoCo check of planned grips (``kdh-plan verify``, docs/physics.md).

``scene`` writes the MJCF (no mujoco needed), ``simulate`` runs one force-area vertex in MuJoCo,
``verify`` chooses the vertices, judges each run and says how to install the ``physics`` extra.
"""
