"""Objects: surface models loaded from mesh files, ``trimesh`` meshes and the built-in objects.

:func:`get_object` is the one entry point: a built-in name (the files of ``objects/``, see
:mod:`reach_icr.geometry.shapes` for their definitions), a mesh file path, a ``trimesh.Trimesh``
or a :class:`~reach_icr.geometry.surface_model.SurfaceModel`. :func:`load_mesh` and
:func:`from_trimesh` load meshes. The record and the shapes are re-exported here, where users
import them from.

Vertex indexing of meshes
-------------------------
:func:`load_mesh` and :func:`from_trimesh` keep the file's vertex order. Cleaning removes, in
this order: exact duplicate vertices (each is replaced by its first occurrence), faces with a
repeated vertex or zero area, vertices no face uses, and all bodies but the largest. Surviving
vertices keep their relative order. For a clean mesh nothing is removed and point ``i`` is vertex
``i`` of the file. ``SurfaceModel.source_index[i]`` always gives the file's vertex index of point
``i``.
"""

from __future__ import annotations

# trimesh is imported where a mesh is built, not here: it is a heavy import (about 0.5 s) that
# the planar contours and ``reach-icr --version`` never need.
import functools
import hashlib
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

from .. import defaults
from ..errors import DegenerateMeshError, InvalidParameterError, MeshLoadError, UnknownObjectError
from .point_cloud import from_point_cloud
from .repair import clean_mesh
from .shapes import bottle, circle, contour, cylinder, ellipse, mesh_model, parallelepiped, polar, sphere
from .surface import build_surface, check_surface
from .surface_model import SurfaceModel

__all__ = [
    "BUILTIN_FILES",
    "BUILTIN_GENERATORS",
    "BUILTIN_OBJECTS",
    "SurfaceModel",
    "bottle",
    "circle",
    "contour",
    "cylinder",
    "ellipse",
    "from_trimesh",
    "get_object",
    "load_builtin",
    "load_mesh",
    "objects_dir",
    "parallelepiped",
    "polar",
    "sphere",
]


def from_trimesh(mesh, name: str = "mesh", strict: bool = False, surface: str = "vertices",
                 spacing: float | None = None, seed: int = defaults.SEED, tip_radius: float | None = None,
                 scale: float = 1.0) -> SurfaceModel:
    """Build a model from a ``trimesh.Trimesh``, repaired as described in :mod:`reach_icr.geometry.repair`.

    Args:
        mesh: the mesh; it is not modified.
        name: object name.
        strict: raise :class:`NotWatertightError` for an open mesh instead of warning.
        surface: ``vertices`` (the file's vertices in file order) or ``sampled`` (a blue-noise
            sample of the outer surface, independent of the tessellation; see
            :mod:`reach_icr.geometry.surface`).
        spacing: sample spacing [m] (``sampled``); ``None`` chooses it from the object's area
            and ``tip_radius``.
        seed: seed of the sample.
        tip_radius: smallest fingertip radius of the hand [m], if known.
        scale: uniform factor applied to the file's coordinates first (0.001 for millimetres).
    """
    check_surface(surface)
    scale = _check_scale(scale)
    cm = clean_mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), name, scale=scale)
    if len(cm.vertices) < 4:
        raise DegenerateMeshError(f"mesh '{name}' has only {len(cm.vertices)} usable vertices")
    return build_surface(cm, name, surface=surface, spacing=spacing, seed=seed, tip_radius=tip_radius,
                         strict=strict)


def _check_scale(scale) -> float:
    try:
        s = float(scale)
    except (TypeError, ValueError):
        s = float("nan")
    if not (np.isfinite(s) and s > 0):
        raise InvalidParameterError(f"object scale must be a positive number, got {scale!r}")
    return s


def load_mesh(path, name: str | None = None, strict: bool = False, **options) -> SurfaceModel:
    """Load an STL, OBJ, PLY (or any trimesh format) file as a surface model.

    With ``surface="vertices"`` the file's vertex order is kept (see the module notes on
    indexing). ``options`` are those of :func:`from_trimesh` (``surface``, ``spacing``, ``seed``,
    ``tip_radius``, ``scale``); the file's SHA-256 is recorded in ``source_sha256``.

    Raises:
        MeshLoadError: missing, unreadable or empty file, or a file holding no triangle mesh.
        NonFiniteInputError, DegenerateMeshError, NotWatertightError, SeparatePartsError: see
            :func:`from_trimesh`.
    """
    p = Path(path)
    label = name or p.stem
    if p.is_dir():
        raise MeshLoadError(f"'{path}' is a folder, not a mesh file")
    if not p.is_file():
        raise MeshLoadError(f"mesh file '{path}' does not exist")
    if p.stat().st_size == 0:
        raise MeshLoadError(f"mesh file '{path}' is empty")
    data = p.read_bytes()
    sha256 = hashlib.sha256(data).hexdigest()
    key = (str(p.resolve()), sha256, label, strict, tuple(sorted(options.items())))
    if key in _LOADED:  # the same file, bytes and options: the same (frozen) model, warned once
        _LOADED[key] = _LOADED.pop(key)  # most recently used last
        return _LOADED[key]
    obj = _load_bytes(p, data, label, strict, options)
    obj = replace(obj, source_sha256=sha256)
    _LOADED[key] = obj
    while len(_LOADED) > _LOADED_MAX:
        _LOADED.pop(next(iter(_LOADED)))
    return obj


#: Models of the last files loaded, keyed by the file's path and SHA-256, the name and the
#: options: a plan loads its object in the command line and in the planner, a sampled surface
#: costs about a second of CPU, and its warnings (repairs, scale) are said once. Models are
#: frozen (read-only arrays), so sharing one is safe.
_LOADED: dict = {}
_LOADED_MAX = 4


def _load_bytes(p: Path, data: bytes, label: str, strict: bool, options: dict) -> SurfaceModel:
    """The surface model of the file ``p`` whose bytes are ``data`` (no SHA-256 yet)."""
    import trimesh

    from .point_cloud import from_point_cloud, read_cloud_file

    cloud = read_cloud_file(p)  # a .ply of points with normals, or an .xyz table: docs/point-clouds.md
    if cloud is not None:
        obj = from_point_cloud(*cloud, name=label)
        scale = _check_scale(options.get("scale", 1.0))
        return obj if scale == 1.0 else obj.moved(scale=scale)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mesh = trimesh.load(str(p), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for bad files
        raise MeshLoadError(f"cannot read mesh file '{p}': {exc}") from None
    if not hasattr(mesh, "vertices") or not hasattr(mesh, "faces"):
        raise MeshLoadError(f"file '{p}' holds no triangle mesh")
    return from_trimesh(mesh, name=label, strict=strict, **options)


# ---------------------------------------------------------------------------------------------
# built-in objects, shipped as files (the repository's ``objects/``, ``reach_icr.objects_data`` in a wheel)
#: File of each built-in object under :func:`objects_dir`: meshes as PLY (float64 vertices [m]),
#: contours as CSV (``x,y,nx,ny``: points and outward normal directions, normalized on loading).
BUILTIN_FILES = {
    "ellipse": "ellipse.csv",
    "polar": "polar.csv",
    "circle": "circle.csv",
    "parallelepiped": "parallelepiped.ply",
    "bottle": "bottle.ply",
    "sphere": "sphere.ply",
    "cylinder": "cylinder.ply",
}


def objects_dir() -> Path:
    """Folder holding the built-in objects' files.

    ``reach_icr.objects_data`` (the installed package-data copy of ``objects/``) when present,
    else the repository's ``objects/`` folder next to the package.
    """
    installed = Path(__file__).resolve().parent.parent / "objects_data"  # wheel: package data
    if installed.is_dir():
        return installed
    return Path(__file__).resolve().parents[2] / "objects"  # source checkout / editable


@functools.cache
def load_builtin(name: str) -> SurfaceModel:
    """A built-in object from its file (see ``objects/README.md`` for each definition).

    The result equals the generator of the same name (:func:`bottle`, :func:`ellipse`, ...) exactly.

    Raises:
        UnknownObjectError: not a built-in name. MeshLoadError: the file is missing (a broken install).
    """
    if name not in BUILTIN_FILES:
        raise UnknownObjectError(f"unknown built-in object '{name}': use one of {', '.join(BUILTIN_FILES)}")
    path = objects_dir() / BUILTIN_FILES[name]
    if not path.is_file():
        raise MeshLoadError(f"built-in object file '{path}' is missing; reinstall reach-icr")
    if path.suffix == ".csv":
        table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        return contour(table[:, :2], table[:, 2:4], name=name)
    import trimesh

    mesh = trimesh.load(str(path), force="mesh", process=False)
    return mesh_model(np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.int64), name)


BUILTIN_OBJECTS = {name: functools.partial(load_builtin, name) for name in BUILTIN_FILES}
"""Built-in objects by name: each a no-argument loader of its file."""

#: Generators of the built-in objects (what the files were made from; ``tests/test_builtin_objects.py``).
BUILTIN_GENERATORS = {
    "ellipse": ellipse,
    "polar": polar,
    "circle": circle,
    "parallelepiped": parallelepiped,
    "bottle": bottle,
    "sphere": sphere,
    "cylinder": cylinder,
}


def _cloud_pair(cloud: tuple) -> tuple:
    if len(cloud) != 2:
        raise InvalidParameterError(f"a point cloud is a (points, normals) pair of (N, 3) arrays, got a "
                                    f"tuple of {len(cloud)}")
    return cloud


def get_object(name_or_path, strict: bool = False, surface: str | None = None, spacing: float | None = None,
               seed: int = defaults.SEED, tip_radius: float | None = None, scale: float = 1.0) -> SurfaceModel:
    """A built-in object by name, or a mesh loaded from a path.

    Args:
        name_or_path: built-in name, mesh file path, a ``trimesh.Trimesh`` (through
            :func:`from_trimesh`, its vertices by default), a ``SurfaceModel`` (returned as is,
            scaled by ``scale``), or an oriented point cloud ``(points, normals)``, two ``(N, 3)``
            arrays (:func:`~reach_icr.geometry.point_cloud.from_point_cloud`).
        strict: refuse an open mesh.
        surface: ``vertices`` or ``sampled``; ``None`` gives ``vertices`` for the built-ins and
            ``defaults.MESH_SURFACE`` for mesh files.
        spacing, seed, tip_radius: the sample's spacing [m] (``None``: automatic), seed, and the
            hand's smallest fingertip radius [m] for the automatic spacing.
        scale: uniform factor applied first (``--object-scale``).

    Raises:
        UnknownObjectError: neither a built-in name nor an existing file.
        InvalidParameterError: a sampled surface of a 2D contour, or bad options.
    """
    scale = _check_scale(scale)
    if isinstance(name_or_path, tuple):  # an oriented point cloud (points, normals)

        obj = from_point_cloud(*_cloud_pair(name_or_path))
        return obj if scale == 1.0 else obj.moved(scale=scale)
    if isinstance(name_or_path, SurfaceModel):
        return name_or_path if scale == 1.0 else name_or_path.moved(scale=scale)
    import trimesh

    if isinstance(name_or_path, trimesh.Trimesh):  # a mesh the caller already holds
        name = str(name_or_path.metadata.get("name") or name_or_path.metadata.get("file_name") or "mesh")
        return from_trimesh(name_or_path, name=Path(name).stem, strict=strict, surface=surface or "vertices",
                            spacing=spacing, seed=seed, tip_radius=tip_radius, scale=scale)
    key = str(name_or_path)
    options = {"spacing": spacing, "seed": seed, "tip_radius": tip_radius, "scale": scale}
    if key in BUILTIN_OBJECTS:
        obj = BUILTIN_OBJECTS[key]()
        if surface in (None, "vertices"):
            if spacing is not None:
                raise InvalidParameterError("spacing applies to the sampled surface only; drop it or use "
                                            "surface='sampled'")
            return obj if scale == 1.0 else obj.moved(scale=scale)
        if obj.dim == 2:
            raise InvalidParameterError(
                f"'{key}' is a 2D contour: its surface is its vertices; drop surface='{surface}'")
        return from_trimesh(obj.to_trimesh(), name=key, strict=strict, surface=surface, **options)
    path = Path(key)
    if path.is_dir():
        raise MeshLoadError(f"'{key}' is a folder, not a mesh file; give a file in it (.stl, .obj, .ply...)")
    if not path.exists() and (path.suffix or "/" in key or "\\" in key):  # meant as a file
        raise MeshLoadError(f"mesh file '{key}' does not exist; check the path")
    if path.exists():
        return load_mesh(key, strict=strict, surface=defaults.MESH_SURFACE if surface is None else surface, **options)
    raise UnknownObjectError(
        f"unknown object '{key}': use a built-in ({', '.join(BUILTIN_OBJECTS)}) or a mesh file path"
    )
