"""What several verbs share: loading the object, the wrenches and the grasp, writing outputs.

Outputs are written atomically: to a temporary file in the target folder, renamed over the
target only when complete, so a failed or interrupted command leaves no half-written JSON, PNG
or HTML (and an existing file is kept as it was).
"""

from __future__ import annotations

# Handlers import the library where they run (lazy imports, kept on purpose): `reach-icr --help` and the
# other verbs never load pinocchio, fcl, numba, trimesh or matplotlib.
import contextlib
import json
import os
import sys
import tempfile
import warnings
from pathlib import Path

from ..errors import OutputPathError, ReachICRWarning

#: Object sizes a hand can plausibly hold [m]: outside, a warning names ``--object-scale``.
PLAUSIBLE_SIZE_M = (0.005, 2.0)
#: A planar contour's plausible sizes (built-ins are unitless, about 1 to 4 across).
PLAUSIBLE_SIZE_2D = (1e-4, 1e3)


def _json_default(o):
    import numpy as np

    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serializable: {type(o)}")


@contextlib.contextmanager
def atomic_output(path):
    """Yield a temporary path beside ``path`` (same suffix); rename it to ``path`` on success,
    remove it on failure.

    Raises:
        OutputPathError: the folder cannot be created or written.
    """
    p = Path(path).expanduser()
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.stem}-", suffix=p.suffix)
        os.close(fd)
    except OSError as exc:
        raise OutputPathError(f"cannot write '{path}': {exc.strerror or exc}; write it somewhere else") from None
    try:
        yield Path(tmp)
        os.replace(tmp, p)
    except OSError as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise OutputPathError(f"cannot write '{path}': {exc.strerror or exc}; write it somewhere else") from None
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_json(path, data) -> None:
    """Write ``data`` as JSON to ``path`` (folders created, atomically); ``-`` means stdout."""
    text = json.dumps(data, default=_json_default, indent=1)
    if str(path) == "-":
        sys.stdout.write(text + "\n")
        sys.stdout.flush()
        return
    with atomic_output(path) as tmp:
        tmp.write_text(text + "\n")


def summary_stream(*outputs):
    """Where human-readable summaries go: stderr when an output is ``-`` (stdout holds JSON)."""
    return sys.stderr if any(str(o) == "-" for o in outputs if o is not None) else sys.stdout


def warn_implausible_size(obj) -> None:
    """Warn (``ReachICRWarning``) when an object's size is far outside what a hand can hold."""
    import numpy as np

    pts = np.asarray(obj.points, dtype=float)
    size = float(np.ptp(pts, axis=0).max()) if len(pts) else 0.0
    lo, hi = PLAUSIBLE_SIZE_M if obj.dim == 3 else PLAUSIBLE_SIZE_2D
    if lo <= size <= hi or size == 0.0:
        return
    unit = "m" if obj.dim == 3 else "units"
    if obj.dim == 3 and size > hi:
        hint = ("if the mesh is in millimetres, pass --object-scale 0.001" if size < 2000 * hi
                else f"pass --object-scale {0.1 / size:.2g} to make it 10 cm across")
    elif obj.dim == 3:
        hint = f"if the mesh is in metres already, it is tiny; e.g. --object-scale {0.1 / size:.2g} makes it 10 cm"
    else:
        hint = f"pass --object-scale {1.0 / size:.2g} to make it about 1 unit across"
    warnings.warn(
        f"object '{obj.name}' is {size:.3g} {unit} across, far outside what a hand can hold "
        f"({lo:g} to {hi:g} {unit}); {hint}", ReachICRWarning, stacklevel=2,
    )


def load_object(args, warn: bool = True, tip_radius: float | None = None):
    """The surface model named by parsed ``object``, scale and surface options, with a size warning."""
    from .. import defaults
    from ..geometry.objects import get_object

    spacing = getattr(args, "spacing", None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        obj = get_object(args.object, surface=getattr(args, "surface", None),
                         spacing=None if spacing is None else spacing / 1000.0,
                         seed=getattr(args, "surface_seed", defaults.SEED), tip_radius=tip_radius,
                         scale=getattr(args, "object_scale", 1.0))
    for w in caught:  # re-issue the loader's warnings where the caller's filters decide
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    said_scale = any("--object-scale" in str(w.message) for w in caught)
    if warn and not said_scale:  # a mesh file's repair already named the scale: say it once
        warn_implausible_size(obj)
    return obj


def load_wrenches(args, obj=None):
    """Object and primitive wrenches from parsed options."""
    from ..geometry.wrenches import primitive_wrenches

    obj = load_object(args) if obj is None else obj
    return primitive_wrenches(
        obj, mu=args.mu, n_edges=args.edges, n_layers=getattr(args, "layers", 1), normal_ray=args.normal_ray,
        contact=args.contact, mu_torsion=args.mu_torsion,
    )


def resolve_grasp(args, ws):
    """The initial grasp from parsed ``--grasp`` / ``--random-grasp`` options."""
    from ..icr.regions import random_grasp

    if args.grasp is not None:
        return ws.obj.check_indices(list(args.grasp))
    return random_grasp(ws, args.fingers, seed=args.seed)


def write_text(path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (folders created)."""
    with atomic_output(path) as tmp:
        tmp.write_text(text)


def write_outputs(args, data: dict, markdown: str | None = None) -> None:
    """A benchmark's ``--json`` and ``--markdown`` outputs, if asked for."""
    if getattr(args, "json", None):
        write_json(args.json, data)
    if markdown is not None and getattr(args, "markdown", None):
        write_text(args.markdown, markdown if markdown.endswith("\n") else markdown + "\n")
