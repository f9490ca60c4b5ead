"""Primitive contact wrenches: point contact with friction and a linearized cone of unit forces.

A primitive wrench of surface point ``p`` is ``(f, (p - c) x f / rho)`` for each unit force
``f`` of the linearized friction cone at ``p`` (``c`` the object's centre, ``rho`` its
characteristic length). In 3D the cone has ``n_edges x n_layers`` forces (Fig. 7 of the seed
paper): layer ``l = 1..n_layers`` has tangential magnitude ``mu * l / n_layers`` added to the
inward unit normal before normalizing. In 2D it has ``n_edges`` rays spread evenly over the cone,
both boundary rays included. ``mu = 0`` gives one frictionless ray along the inward normal.

With ``contact="soft"`` each point also gets two torsion primitives, the normal force paired with
``+-mu_torsion`` times the normal as a moment (:mod:`reach_icr.geometry.contact`,
``docs/contact-models.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import defaults
from ..errors import InvalidParameterError
from ..limits import check_memory
from .contact import check_contact_model, torsion_primitives
from .surface_model import SurfaceModel

__all__ = ["WrenchSet", "check_cone_parameters", "primitive_forces", "primitive_wrenches"]


def check_cone_parameters(mu, n_edges, n_layers, dim: int = 3) -> tuple[float, int, int]:
    """Validate friction-cone parameters; return them as ``(float, int, int)``.

    Raises:
        InvalidParameterError: ``mu`` negative or not finite, ``n_edges``/``n_layers`` not
            positive integers, or fewer than 3 edges for a 3D frictional cone.
    """
    try:
        mu_f = float(mu)
    except (TypeError, ValueError):
        raise InvalidParameterError(f"mu must be a number, got {mu!r}") from None
    if not np.isfinite(mu_f) or mu_f < 0:
        raise InvalidParameterError(f"mu must be finite and >= 0, got {mu}")
    for label, val in (("n_edges", n_edges), ("n_layers", n_layers)):
        if isinstance(val, bool) or int(val) != val or int(val) < 1:
            raise InvalidParameterError(f"{label} must be a positive integer, got {val!r}")
    if dim == 3 and mu_f > 0 and int(n_edges) < 3:
        raise InvalidParameterError(f"a 3D friction cone needs at least 3 edges, got {n_edges}")
    return mu_f, int(n_edges), int(n_layers)


def primitive_forces(
    normals,
    tangents,
    mu: float = defaults.MU,
    n_edges: int = defaults.N_EDGES,
    n_layers: int = defaults.N_LAYERS,
    normal_ray: bool = False,
) -> np.ndarray:
    """Unit forces of the linearized friction cones.

    Args:
        normals: ``(N, d)`` outward unit normals.
        tangents: ``(N, d)`` unit tangents orthogonal to the normals (cone orientation).
        mu: friction coefficient [-].
        n_edges: cone edges (3D) or rays (2D).
        n_layers: cone layers (3D only).
        normal_ray: add the pure inward normal force as one more primitive (3D; in 2D an odd
            ``n_edges`` already contains it, and it is added only for an even one).

    Returns:
        ``(N, m, d)`` float: unit forces pointing into the object.
    """
    n = np.asarray(normals, dtype=float)
    t1 = np.asarray(tangents, dtype=float)
    dim = n.shape[1]
    mu, n_edges, n_layers = check_cone_parameters(mu, n_edges, n_layers, dim)
    inward = -n
    if mu == 0:
        return inward[:, None, :].copy()
    if dim == 2:
        half = np.arctan(mu)
        ang = np.array([0.0]) if n_edges == 1 else np.linspace(-half, half, n_edges)
        if normal_ray and n_edges % 2 == 0:
            ang = np.append(ang, 0.0)
        f = np.cos(ang)[None, :, None] * inward[:, None, :] + np.sin(ang)[None, :, None] * t1[:, None, :]
        return f
    t2 = np.cross(n, t1)
    phi = 2 * np.pi * np.arange(n_edges) / n_edges
    mags = mu * np.arange(1, n_layers + 1) / n_layers
    # (layers, edges) tangential coefficients
    ca = (mags[:, None] * np.cos(phi)[None, :]).ravel()
    sa = (mags[:, None] * np.sin(phi)[None, :]).ravel()
    f = inward[:, None, :] + ca[None, :, None] * t1[:, None, :] + sa[None, :, None] * t2[:, None, :]
    if normal_ray:
        f = np.concatenate([f, inward[:, None, :]], axis=1)
    return f / np.linalg.norm(f, axis=2, keepdims=True)


@dataclass(frozen=True, eq=False)
class WrenchSet:
    """Primitive wrenches of every point of an object for one contact model."""

    obj: SurfaceModel
    """The object the wrenches belong to."""
    mu: float
    """Friction coefficient [-]."""
    n_edges: int
    """Cone edges (3D) or rays (2D)."""
    n_layers: int
    """Cone layers (3D)."""
    normal_ray: bool
    """Whether the pure normal force is one of the primitives."""
    forces: np.ndarray
    """``(N, m, d)`` float [-]: unit contact forces, into the object."""
    wrenches: np.ndarray
    """``(N, m, w)`` float: ``(f, (p - c) x f / rho)``, ``w`` = 3 (2D) or 6 (3D); a soft contact's
    last two are the torsion primitives, whose torque also has ``+-c mu_torsion n / rho``."""
    contact: str = "point"
    """Contact model: ``"point"`` or ``"soft"`` (``docs/contact-models.md``)."""
    mu_torsion: float = 0.0
    """Torsional friction of a soft contact [m] (moment per newton of normal force); 0 for point."""

    @property
    def contact_model(self) -> dict:
        """The contact model as a JSON-ready dict (``contact``, ``mu``, ``edges``, ``layers``,
        ``normal_ray``, and ``mu_torsion`` for a soft contact)."""
        out = {"contact": self.contact, "mu": self.mu, "edges": self.n_edges, "layers": self.n_layers,
               "normal_ray": self.normal_ray}
        if self.contact == "soft":
            out["mu_torsion"] = self.mu_torsion
        return out

    @property
    def n_per_point(self) -> int:
        """Primitive wrenches per point ``m``."""
        return int(self.wrenches.shape[1])

    @property
    def wrench_dim(self) -> int:
        """Wrench-space dimension ``w``."""
        return int(self.wrenches.shape[2])

    def of(self, indices) -> np.ndarray:
        """Stacked wrenches of the given points: ``(len(indices) * m, w)``."""
        idx = np.asarray(indices)
        # take: the same rows as fancy indexing for integer indices, in a third of the time (once per grasp)
        W = self.wrenches.take(idx, axis=0) if idx.dtype.kind in "iu" else self.wrenches[idx]
        return W.reshape(-1, self.wrenches.shape[2])


def primitive_wrenches(
    obj: SurfaceModel,
    mu: float = defaults.MU,
    n_edges: int = defaults.N_EDGES,
    n_layers: int = defaults.N_LAYERS,
    normal_ray: bool = False,
    contact: str = defaults.CONTACT,
    mu_torsion: float | None = None,
) -> WrenchSet:
    """Primitive wrenches of every surface point (see the module docstring).

    Args:
        obj: the object.
        mu, n_edges, n_layers, normal_ray: the friction cone (:func:`primitive_forces`).
        contact: ``"point"`` (hard finger) or ``"soft"`` (soft finger, 3D only).
        mu_torsion: torsional friction of a soft contact [m]; ``None`` for
            ``defaults.MU_TORSION``. A soft contact with ``mu_torsion = 0`` gives exactly the
            point-contact set (its torsion primitives would be interior to it).

    Returns:
        A :class:`WrenchSet` with ``wrenches`` of shape ``(N, m, w)`` (``m`` two larger for a
        soft contact with ``mu_torsion > 0``).

    Raises:
        InvalidParameterError: bad cone or contact parameters (:func:`check_cone_parameters`,
            :func:`~reach_icr.geometry.contact.check_contact_model`).
    """
    kind, mt = check_contact_model(contact, mu_torsion, obj.dim)
    mu_f, ne, nl = check_cone_parameters(mu, n_edges, n_layers, obj.dim)
    per_point = ne * (nl if obj.dim == 3 else 1) + bool(normal_ray) + (2 if kind == "soft" else 0)
    check_memory(4 * 8.0 * obj.n_points * per_point * (6 if obj.dim == 3 else 3),  # forces, torques, wrenches
                 f"the primitive wrenches ({obj.n_points} points x {per_point} per point)", "--edges or --layers")
    f = primitive_forces(obj.normals, obj.tangents, mu, n_edges, n_layers, normal_ray)
    r = (obj.points - obj.center)[:, None, :]
    if obj.dim == 2:
        tau = (r[..., 0] * f[..., 1] - r[..., 1] * f[..., 0])[..., None]
    else:
        tau = np.cross(np.broadcast_to(r, f.shape), f)
    w = np.concatenate([f, tau / obj.rho], axis=2)
    if kind == "soft" and mt > 0:
        extra = torsion_primitives(obj.points, obj.normals, obj.center, obj.rho, mu_f, mt, normal_ray)
        w = np.concatenate([w, extra], axis=1)
        f = np.concatenate([f, extra[:, :, :3]], axis=1)
    f.setflags(write=False)
    w.setflags(write=False)
    return WrenchSet(obj, mu_f, ne, nl, bool(normal_ray), f, w, kind, mt)
