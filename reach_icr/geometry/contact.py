"""Contact models: hard point contacts with friction, and soft-finger contacts.

A contact model decides which *primitive wrenches* a surface point contributes. Everything
downstream (hulls, inclusion tests, audits, extension, grasp space, planner) only sees those
wrenches, so a new model needs no change there (``docs/contact-models.md`` lists the proofs and
why each holds for any finite primitive set).

``point`` (hard finger, Coulomb friction)
    The unit forces of the linearized friction cone (:func:`~reach_icr.geometry.wrenches.primitive_forces`),
    each paired with its moment about the object's centre, divided by ``rho``.
``soft`` (soft finger: Howe and Cutkosky 1996; Kao, Lynch and Burdick 2008)
    A pad in contact also resists a moment about the contact normal ``n`` up to
    ``mu_torsion * f_n`` (``mu_torsion`` [m]: moment per newton of normal force). Per unit
    normal force the contact's wrench set is the convex set of tangential force ``t`` and
    normal moment ``tau`` with ``|t| <= mu`` and ``|tau| <= mu_torsion`` (the linearized
    friction-and-torsion limit surface). We linearize it as the convex hull of the friction
    cone's edges (``tau = 0``) and the two torsion primitives ``t = 0, tau = +-mu_torsion``: a
    bipyramid inscribed in the elliptic limit surface ``|t|^2/mu^2 + tau^2/mu_torsion^2 <= 1``,
    so it never claims more than the contact can resist. In wrench coordinates the torsion
    primitives are ``(c f_n, (p - c0) x (c f_n) / rho -+ c mu_torsion n / rho)`` with ``f_n =
    -n`` the inward unit normal, ``c0`` the object's centre and ``c`` the normal component of
    the cone's outermost unit forces (``1 / sqrt(1 + mu^2)``; ``1`` when the cone is only the
    normal ray or ``normal_ray`` is set). With that ``c`` the torsion primitives lie on the
    same section of the contact's wrench cone as the friction edges (the whole set is the
    point model's normalization applied to the soft contact's cone), and at ``mu_torsion = 0``
    they are the centroid of the outermost edges (or the normal ray), inside the hull of the
    point primitives, so they change no hull. ``soft`` with ``mu_torsion = 0`` therefore
    returns exactly the point-contact set.

The soft model is 3D only: a planar object's wrench space ``(f_x, f_y, tau_z)`` has no moment
about an in-plane contact normal.
"""

from __future__ import annotations

import numpy as np

from .. import defaults
from ..errors import InvalidParameterError

__all__ = ["check_contact_model", "torsion_primitives"]


def check_contact_model(contact=defaults.CONTACT, mu_torsion=None, dim: int = 3) -> tuple[str, float]:
    """Validate a contact model; return ``(kind, mu_torsion)``.

    Args:
        contact: ``"point"`` or ``"soft"``.
        mu_torsion: torsional friction [m] of a soft contact (moment per newton of normal
            force, >= 0, finite); ``None`` for the default ``defaults.MU_TORSION``. A point
            contact takes ``None`` or ``0`` only.
        dim: the object's dimension (soft contacts need 3).

    Returns:
        ``(kind, mu_torsion)``; ``mu_torsion`` is ``0.0`` for point contacts.

    Raises:
        InvalidParameterError: unknown kind, bad ``mu_torsion``, a torsion given for a point
            contact, or a soft contact on a 2D object.
    """
    kind = str(contact).strip().lower() if isinstance(contact, str) else contact
    if kind not in defaults.CONTACT_KINDS:
        raise InvalidParameterError(
            f"unknown contact model {contact!r}: use one of {', '.join(defaults.CONTACT_KINDS)}"
        )
    if kind == "point":
        if mu_torsion not in (None, 0, 0.0):
            raise InvalidParameterError(
                f"mu_torsion ({mu_torsion}) applies to soft contacts only: pass contact='soft' "
                "(CLI: --contact soft), or leave mu_torsion out"
            )
        return "point", 0.0
    if mu_torsion is None:
        mu_torsion = defaults.MU_TORSION
    try:
        mt = float(mu_torsion)
    except (TypeError, ValueError):
        raise InvalidParameterError(f"mu_torsion must be a number [m], got {mu_torsion!r}") from None
    if isinstance(mu_torsion, bool) or not np.isfinite(mt) or mt < 0:
        raise InvalidParameterError(
            f"mu_torsion must be finite and >= 0 [m] (moment per newton of normal force), got {mu_torsion!r}"
        )
    if dim != 3:
        raise InvalidParameterError(
            "soft contacts add a moment about the contact normal, which a planar object's wrench space "
            "(fx, fy, tau_z) does not have: use contact='point' (CLI: --contact point) for 2D contours"
        )
    return "soft", mt


def torsion_primitives(points, normals, center, rho: float, mu: float, mu_torsion: float,
                       normal_ray: bool = False) -> np.ndarray:
    """The two torsion primitives of each point of a soft contact (see the module docstring).

    Args:
        points: ``(N, 3)`` contact points [m], object frame.
        normals: ``(N, 3)`` outward unit normals.
        center: ``(3,)`` the object's centre [m] (torque reference).
        rho: the object's characteristic length [m] (torques are divided by it).
        mu: tangential friction coefficient [-] (sets the section ``c``).
        mu_torsion: torsional friction [m].
        normal_ray: whether the point model includes the pure normal force (then ``c = 1``).

    Returns:
        ``(N, 2, 6)`` float: ``(force, torque / rho)`` for torsion ``+mu_torsion`` and
        ``-mu_torsion`` about the outward normal, in that order.
    """
    p = np.asarray(points, dtype=float)
    n = np.asarray(normals, dtype=float)
    c = 1.0 if (normal_ray or mu == 0) else 1.0 / np.sqrt(1.0 + float(mu) ** 2)
    f = -c * n  # (N, 3) normal force on the section of the cone
    tau = np.cross(p - np.asarray(center, dtype=float), f)
    spin = (c * float(mu_torsion)) * n
    out = np.empty((len(p), 2, 6))
    out[:, :, :3] = f[:, None, :]
    out[:, 0, 3:] = (tau + spin) / rho
    out[:, 1, 3:] = (tau - spin) / rho
    return out
