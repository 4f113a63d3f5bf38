"""Mesh objects in task files: ``object: {mesh: file.stl|.obj|.ply, scale, position, rotation}``.

The file (relative to the task file) is read with trimesh (the ``hands`` extra); its vertices times
``scale`` are the object frame coordinates (task length units).  The mesh must be closed and consistently
wound: the outward normal and the inside/outside sign of a contact's distance need a closed surface.
"""
from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from kdh_kb.errors import DescriptionError
from kdh_kb.math.mesh import MeshSurface

MESH_SUFFIXES = (".stl", ".obj", ".ply")
EXTRA_HINT = "install the 'hands' extra: pip install 'kdh_kb[hands]'"


def resolve_mesh_path(spec, base_dir):
    """A mesh path from a task file, read against the task file's directory unless absolute.

    Parameters
    ----------
    spec : str or Path
        The ``mesh`` value.
    base_dir : str or Path
        The task file's directory.

    Returns
    -------
    Path
        Not resolved (symbolic links and ``..`` kept).
    """
    path = Path(spec)
    return path if path.is_absolute() else Path(base_dir) / path


def load_mesh_surface(path, scale=1.0, crease_deg=30.0):
    """The MeshSurface of a mesh file (cached by resolved path, modification time, scale, crease).

    Parameters
    ----------
    path : str or Path
        An ``.stl``, ``.obj`` or ``.ply`` file.
    scale : float
        Task length units per mesh unit (vertices are multiplied by it).
    crease_deg : float
        Degrees: a corner normal averages only the faces within this angle of its own face's normal, so
        a sharper edge keeps the face normals on each side.

    Returns
    -------
    MeshSurface
        Outward wound (a mesh of negative volume is inverted).

    Raises
    ------
    DescriptionError
        When the file is missing, has another suffix, cannot be read (or trimesh is not installed), has
        no triangles, is not watertight or not consistently wound.
    """
    path = Path(path)
    if not path.is_file():
        raise DescriptionError("the mesh file does not exist" if not path.exists() else "not a regular file", path)
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise DescriptionError(f"a mesh file ends in {', '.join(MESH_SUFFIXES)}, not {path.suffix!r}", path)
    return _load_cached(str(path.resolve()), path.stat().st_mtime_ns, float(scale), float(crease_deg))


@functools.lru_cache(maxsize=16)
def _load_cached(path, _mtime, scale, crease_deg):
    try:
        import trimesh
    except ImportError:
        raise DescriptionError(f"reading meshes needs trimesh: {EXTRA_HINT}", path) from None
    try:
        mesh = trimesh.load(path, force="mesh", process=True)
    except Exception as exc:  # noqa: BLE001  (trimesh raises many kinds for a broken file: report its words)
        raise DescriptionError(f"trimesh cannot read the mesh: {exc}", path) from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise DescriptionError("the mesh has no triangles", path)
    if not mesh.is_watertight:
        open_edges = len(trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1))
        raise DescriptionError(f"the mesh is not watertight ({open_edges} open edges): contact normals and "
                               "inside/outside need a closed surface", path)
    if not mesh.is_winding_consistent:
        raise DescriptionError("the mesh's faces are not consistently wound (outward normals undefined)", path)
    if mesh.volume < 0:
        mesh.invert()
    return MeshSurface(np.asarray(mesh.vertices) * scale, np.asarray(mesh.faces), crease_deg, Path(path).name)


def mesh_object_surfaces(obj, base_dir, ctx):
    """``{"surface": MeshSurface}`` of a mesh object section; failures located at ``object.mesh``.

    Parameters
    ----------
    obj : dict
        The ``object`` mapping: ``mesh``, optional ``scale`` (1) and ``crease_deg`` (30).
    base_dir : str or Path
        The task file's directory.
    ctx : object or None
        Error helper (``ctx.fail(message, key_path)``); None lets the DescriptionError through.

    Returns
    -------
    dict
        ``{"surface": MeshSurface}``.
    """
    try:
        return {"surface": load_mesh_surface(resolve_mesh_path(obj["mesh"], base_dir), obj.get("scale", 1.0),
                                             obj.get("crease_deg", 30.0))}
    except DescriptionError as exc:
        if ctx is None:
            raise
        ctx.fail(str(exc), ("object", "mesh"))
