"""What a build takes: mesh paths, planner parameters (checked up front) and hands."""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from pathlib import Path

from .. import defaults
from ..errors import (
    InvalidParameterError,
    MeshLoadError,
)
from ..icr.regions import check_alpha
from ..settings import PlanSettings, setting_info
from .codec import _dumps, _jsonable, _sha256_text

#: File suffixes taken as meshes when a folder is searched (case-insensitive).
MESH_SUFFIXES = (".stl", ".obj", ".ply", ".off", ".glb", ".gltf")


#: Keywords of :func:`reach_icr.planning.planner.plan` that do not change its results (not hashed).
_NON_RESULT_KEYWORDS = ("progress", "cache_dir", "use_cache", "verbose")


def collect_mesh_paths(specs: Iterable) -> list[Path]:
    """Mesh files from files, folders (searched recursively) and list files.

    A path with a mesh suffix (:data:`MESH_SUFFIXES`) is a mesh; a folder contributes every
    mesh file below it (sorted); any other file is a list: one path per line, relative to the
    list's folder, blank lines and ``#`` comments ignored. Duplicates are dropped, the first
    occurrence's order is kept.

    Raises:
        MeshLoadError: a named path does not exist (the message lists the missing ones).
    """
    out: list[Path] = []
    seen: set[Path] = set()
    missing: list[str] = []

    def add(p: Path) -> None:
        key = p.resolve()
        if key not in seen:
            seen.add(key)
            out.append(p)

    def visit(p: Path, from_list: bool) -> None:
        if p.is_dir():
            for q in sorted(p.rglob("*")):
                if q.is_file() and q.suffix.lower() in MESH_SUFFIXES:
                    add(q)
        elif not p.exists():
            missing.append(str(p))
        elif p.suffix.lower() in MESH_SUFFIXES or from_list:
            add(p)
        else:
            try:
                text = p.read_text()
            except (OSError, UnicodeDecodeError) as exc:
                raise MeshLoadError(
                    f"'{p}' has no mesh suffix ({', '.join(MESH_SUFFIXES)}) and is not a "
                    f"readable text list of mesh files: {exc}"
                ) from None
            for line in text.splitlines():
                line = line.split("#", 1)[0].strip()
                if line:
                    q = Path(line)
                    visit(q if q.is_absolute() else p.parent / q, True)

    for s in specs:
        visit(Path(s), False)
    if missing:
        shown = ", ".join(missing[:5]) + (f" and {len(missing) - 5} more" if len(missing) > 5 else "")
        raise MeshLoadError(f"no such mesh file or folder: {shown}; fix the --objects list")
    return out


#: Settings hashed whatever their value: the ``plan()`` keywords hashed before the settings object
#: existed. Any other setting enters the hash only when it differs from its default, so runs stored
#: before a setting existed keep their hash.
HASHED_ALWAYS = (
    "fingers", "object_scale", "mu", "edges", "layers", "normal_ray", "alpha", "test", "extend", "top", "seed",
    "score", "directions", "standoffs", "rolls", "pose_budget", "probe_poses", "probe_points", "restarts",
    "grasp_tries", "ik_seeds", "workspace_samples", "check_size",
)


def plan_parameters(**options) -> dict:
    """The planner settings of a run (:class:`~reach_icr.settings.PlanSettings`, by flat key), the given
    ``options`` over the defaults, validated, in the canonical form a run's ``param_hash`` hashes.

    The canonical form holds the settings of :data:`HASHED_ALWAYS` and every other setting that
    differs from its default; the contact model is left out for point contacts and has
    ``mu_torsion`` filled in for soft ones (so stored point runs keep their hash).

    Raises:
        InvalidParameterError: an option that is not a planner setting, or a bad value.
    """

    known = setting_info()
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise InvalidParameterError(
            f"unknown planner option(s): {', '.join(unknown)}; plan() takes: {', '.join(sorted(known))}"
        )
    settings = PlanSettings.from_dict(options)
    flat = _jsonable(settings.to_dict())
    out = {k: v for k, v in flat.items() if k in HASHED_ALWAYS or v != known[k]["default"]}
    out.pop("contact", None)
    out.pop("mu_torsion", None)
    if settings.contact.kind != "point":
        out["contact"], out["mu_torsion"] = settings.contact.kind, settings.contact.resolved_mu_torsion
    _dumps(out)
    return out


def _check_parameters(params: dict) -> None:
    """Reject, before any run starts, the settings every run would fail on."""

    def one_of(key, allowed):
        if key in params and params[key] not in allowed:
            names = ", ".join(str(a) for a in allowed if a is not None)
            raise InvalidParameterError(
                f"unknown {key} '{params[key]}': use one of {names}" + (" (or leave it out)" if None in allowed else "")
            )

    one_of("score", defaults.PLAN_SCORES)
    one_of("test", defaults.TESTS)
    one_of("extend", (None, *defaults.EXTENSION_METHODS))
    if "alpha" in params:
        check_alpha(params["alpha"])
    for key, lo in (("top", 1), ("pose_budget", 1), ("restarts", 1), ("grasp_tries", 1),
                    ("ik_seeds", 1), ("edges", 1), ("layers", 1)):
        v = params.get(key)
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < lo):
            raise InvalidParameterError(f"{key} must be an integer >= {lo}, got {v!r}")
    for key in ("directions", "rolls"):
        v = params.get(key)
        if v is None or isinstance(v, list):
            continue  # a list of directions or angles is checked by plan() when it builds the poses
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise InvalidParameterError(f"{key} must be an integer >= 1 (or a list), got {v!r}")
    v = params.get("standoffs")
    if v is not None:
        vals = v if isinstance(v, list) else [v]
        if not vals or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and 0 < x < float("inf")
                                for x in vals):
            raise InvalidParameterError(f"standoffs must be positive numbers [m], got {v!r}")
    fingers = params.get("fingers")
    if fingers is not None and (not isinstance(fingers, list) or len(fingers) < 2):
        raise InvalidParameterError(
            f"fingers must name at least 2 fingers (comma-separated, e.g. thumb,index,middle), got {fingers!r}"
        )
    for key in ("mu", "object_scale"):
        v = params.get(key)
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not v >= 0
                              or (key == "object_scale" and v == 0)):
            raise InvalidParameterError(f"{key} must be a non-negative number (object_scale > 0), got {v!r}")


def _hand_info(spec: str, fingers) -> tuple:
    """(hand name, hand row) of a hand spec, loaded in this process (checks it up front)."""
    from ..hand.model import load_hand  # lazy: pinocchio loads only when a hand is checked

    hand = load_hand(spec, fingers=fingers)
    if hand.n_fingers < 2:
        raise InvalidParameterError(
            f"planning needs at least 2 fingers, hand '{hand.name}' has {hand.n_fingers} "
            f"({', '.join(hand.finger_names)}); pick more with --fingers"
        )
    desc_bytes = Path(hand.description_path).read_bytes()
    desc_sha = hashlib.sha256(desc_bytes).hexdigest()
    key = _sha256_text(f"{desc_sha}:{hand.urdf_sha256}")
    row = (key, hand.name, desc_sha, hand.urdf_sha256, str(hand.description_path),
           str(hand.urdf_path), desc_bytes.decode("utf-8", errors="replace"))
    return hand, row
