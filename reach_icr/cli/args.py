"""The CLI's argument layer: one parser class, typed converters, shared option groups.

Every verb (``object``, ``icr``, ``optimal``, ``plan``, ``db ...``, ``bench ...``) builds its
options from here, so the same option is checked the same way everywhere, at parse time, before
any work starts: a bad value is one line on stderr and exit status 2.

Converters (``type=`` of ``add_argument``) raise :class:`argparse.ArgumentTypeError`, which the
parser turns into ``reach-icr <verb>: error: argument --trials: must be an integer >= 1, got
'0'``. :func:`output_path` checks an output file up front: the extension is one the writer
supports, the path is not a folder, and the folder exists (or can be created) and is writable.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import tempfile
from pathlib import Path

from .. import defaults
from ..errors import InvalidParameterError
from ..settings import setting_info

EXIT_INPUT = 2
EXIT_NOT_FOUND = 3
#: An audit (``plan --audit N``) found a placement that breaks one of the plan's promises.
EXIT_AUDIT_FAILED = 4

#: Tokens that are values, not options, although they start with a dash: ``-1``, ``-1,2,3``,
#: ``-0.5``, ``-1e-3`` (argparse alone only knows ``-1`` and ``-0.5``).
_NEGATIVE_VALUE = re.compile(r"^-(\d|\.\d)[\d.,eE+-]*$")


class Parser(argparse.ArgumentParser):
    """Argument parser whose errors are one line on stderr (exit status 2), and which reads
    ``-1,2,3`` as a value."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_VALUE

    def error(self, message):
        self.exit(EXIT_INPUT, f"{self.prog}: error: {' '.join(str(message).split())}\n")


# ---------------------------------------------------------------------------------------------
# converters
def _number(text, kind, what):
    try:
        v = kind(str(text).strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {what}, got '{text}'") from None
    if kind is float and not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be {what} (finite), got '{text}'")
    return v


def int_at_least(lo: int):
    """Converter: an integer ``>= lo``."""

    def convert(text) -> int:
        v = _number(text, int, f"an integer >= {lo}")
        if v < lo:
            raise argparse.ArgumentTypeError(f"must be an integer >= {lo}, got '{text}'")
        return v

    convert.__name__ = f"integer >= {lo}"
    return convert


positive_int = int_at_least(1)
nonneg_int = int_at_least(0)


def finite_float(text) -> float:
    """Converter: a finite number."""
    return _number(text, float, "a number")


def nonneg_float(text) -> float:
    """Converter: a finite number ``>= 0``."""
    v = _number(text, float, "a number >= 0")
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be a number >= 0, got '{text}'")
    return v


def positive_float(text) -> float:
    """Converter: a finite number ``> 0``."""
    v = _number(text, float, "a number > 0")
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got '{text}'")
    return v


def fraction(text) -> float:
    """Converter: a number in (0, 1] (``alpha``)."""
    v = _number(text, float, "a number in (0, 1]")
    if not 0 < v <= 1:
        raise argparse.ArgumentTypeError(f"must be a number in (0, 1], got '{text}'")
    return v


def int_list(lo: int = 1):
    """Converter: comma-separated integers, each ``>= lo`` (``--fingers 2,3,4``)."""

    def convert(text) -> tuple[int, ...]:
        parts = [x.strip() for x in str(text).split(",") if x.strip()]
        try:
            vals = tuple(int(x) for x in parts)
        except ValueError:
            vals = ()
        if not vals or min(vals) < lo:
            raise argparse.ArgumentTypeError(f"must be comma-separated integers >= {lo}, got '{text}'")
        return vals

    convert.__name__ = "integer list"
    return convert


def positive_float_list(text) -> tuple[float, ...]:
    """Converter: comma-separated numbers ``> 0`` (``--standoffs 0.05,0.08`` [m])."""
    parts = [x.strip() for x in str(text).split(",") if x.strip()]
    try:
        vals = tuple(float(x) for x in parts)
    except ValueError:
        vals = ()
    if not vals or not all(math.isfinite(v) and v > 0 for v in vals):
        raise argparse.ArgumentTypeError(f"must be comma-separated numbers > 0, got '{text}'")
    return vals


def choice_list(choices):
    """Converter: comma-separated names, each one of ``choices`` (``--tests vertex,convex``)."""
    allowed = tuple(str(c) for c in choices)

    def convert(text) -> tuple[str, ...]:
        vals = tuple(x.strip() for x in str(text).split(",") if x.strip())
        bad = [v for v in vals if v not in allowed]
        if not vals or bad:
            raise argparse.ArgumentTypeError(
                f"must be comma-separated names among {', '.join(allowed)}; got '{text}'"
            )
        return vals

    convert.__name__ = "name list"
    return convert


def index_list(text) -> tuple[int, ...]:
    """Converter: comma-separated point indices (``--grasp 3,17,40``); ranges are checked later
    against the object."""
    parts = [x.strip() for x in str(text).split(",") if x.strip()]
    try:
        vals = tuple(int(x) for x in parts)
    except ValueError:
        vals = ()
    if not vals:
        raise argparse.ArgumentTypeError(f"must be comma-separated point indices, got '{text}'")
    return vals


# ---------------------------------------------------------------------------------------------
# output paths
def writable_folder_problem(folder: Path) -> str | None:
    """Why files cannot be created in ``folder`` (or its nearest existing ancestor); ``None``
    when they can. Probes with a real temporary file, so read-only mounts count too."""
    probe = folder
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        return f"'{probe}' is not a folder"
    try:
        with tempfile.NamedTemporaryFile(dir=probe, prefix=".reach-icr-probe-"):
            pass
    except OSError as exc:
        return f"cannot create files in folder '{probe}' ({exc.strerror or exc})"
    return None


def check_output_path(path, exts: tuple[str, ...] = (), stdout: bool = False) -> str:
    """Check an output file before any work; return it as given.

    Args:
        path: the file (``-`` is stdout when ``stdout``).
        exts: supported extensions (``(".png",)``); empty: any.
        stdout: ``-`` means stdout.

    Raises:
        argparse.ArgumentTypeError: bad extension, a folder, or a folder that cannot be written.
    """
    text = str(path)
    if stdout and text == "-":
        return text
    if not text.strip():
        raise argparse.ArgumentTypeError("needs a file path, got an empty string")
    p = Path(text).expanduser()
    if p.is_dir():
        raise argparse.ArgumentTypeError(f"'{text}' is a folder; give a file path inside it")
    if exts and p.suffix.lower() not in exts:
        raise argparse.ArgumentTypeError(
            f"'{text}' has extension '{p.suffix}', this option writes {' or '.join(exts)}; "
            f"name the file e.g. '{p.with_suffix(exts[0]).name}'"
        )
    if p.exists() and not os.access(p, os.W_OK):
        raise argparse.ArgumentTypeError(f"'{text}' exists and is not writable; give another path")
    problem = writable_folder_problem(p.parent)
    if problem:
        raise argparse.ArgumentTypeError(f"cannot write '{text}': {problem}; write it somewhere else")
    return text


def output_path(*exts: str, stdout: bool = False):
    """Converter: an output file checked by :func:`check_output_path` at parse time."""

    def convert(text) -> str:
        return check_output_path(text, tuple(e.lower() for e in exts), stdout=stdout)

    convert.__name__ = "output path"
    return convert


json_output = output_path(".json", stdout=True)
json_file = output_path(".json")


# ---------------------------------------------------------------------------------------------
# option groups shared by verbs
def add_contact_args(p: argparse.ArgumentParser, layers: bool = True, contact_default=defaults.CONTACT) -> None:
    """Friction-cone and contact-model options shared by commands (``contact_default=None``: the
    hand's default, soft for parallel-jaw grippers)."""
    p.add_argument("--mu", type=nonneg_float, default=defaults.MU,
                   help=f"friction coefficient (default {defaults.MU})")
    p.add_argument("--edges", type=positive_int, default=defaults.N_EDGES, help="cone edges (3D) / rays (2D)")
    if layers:
        p.add_argument("--layers", type=positive_int, default=defaults.N_LAYERS, help="cone layers (3D)")
    p.add_argument("--normal-ray", action="store_true", help="add the pure normal force as a primitive")
    p.add_argument("--contact", choices=defaults.CONTACT_KINDS, default=contact_default,
                   help="contact model: point (hard finger) or soft (also resists a moment about the normal; "
                        "3D only; docs/contact-models.md); default "
                        + (contact_default or "soft for parallel-jaw grippers, else point"))
    p.add_argument("--mu-torsion", type=finite_float, default=None, metavar="M",
                   help=f"soft contacts: torsional friction [m], moment per newton of normal force "
                        f"(default {defaults.MU_TORSION})")


def add_audit_arg(p: argparse.ArgumentParser) -> None:
    """``--audit N`` of ``plan``: re-check N placements per returned grasp, print and store it.

    Not a planner setting: the audit reads the plan, it does not change it (the plan JSON's
    ``parameters`` and the database's parameter hash do not include it)."""
    p.add_argument("--audit", type=nonneg_int, default=0, metavar="N",
                   help="re-check N sampled placements per returned grasp (parallel jaw: N palm errors within the "
                        "palm-pose tolerance): force closure and Q >= alpha*Q0 (Qhull and LP), each finger against "
                        "the object (FCL), finger against finger and palm (coal); printed and stored in the JSON "
                        f"under 'audit'; exit status {EXIT_AUDIT_FAILED} when a placement fails (default 0: none)")


def add_grasp_args(p: argparse.ArgumentParser) -> None:
    """``--grasp I,J,K`` or ``--random-grasp --fingers N --seed S``."""
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--grasp", type=index_list, help="initial grasp: comma-separated point indices")
    g.add_argument("--random-grasp", action="store_true", help="draw a random force-closure grasp")
    p.add_argument("--fingers", type=int_at_least(2), default=3, help="fingers of a random grasp (default 3)")
    p.add_argument("--seed", type=nonneg_int, default=defaults.SEED, help="seed of the random grasp")


def add_object_args(p: argparse.ArgumentParser, surface: bool = True,
                    mesh_surface: str = defaults.MESH_SURFACE) -> None:
    """The object, its scale and (``surface``) the options of its surface model (``mesh_surface``:
    the surface of a mesh file when ``--surface`` is left out)."""
    p.add_argument("object", help="built-in name or mesh file")
    if surface:
        add_surface_args(p, mesh_surface=mesh_surface)
    else:
        p.add_argument("--object-scale", type=positive_float, default=1.0,
                       help="uniform object scale (default 1; e.g. 0.001 for a mesh in millimetres)")


def add_surface_args(p: argparse.ArgumentParser, scale: bool = True,
                     mesh_surface: str = defaults.MESH_SURFACE) -> None:
    """Surface-model options shared by ``object``, ``icr`` and ``plan``."""
    p.add_argument("--surface", choices=defaults.SURFACES,
                   help="points of a mesh: sampled (a blue-noise sample, independent of the tessellation) or "
                        f"vertices (the file's own, in file order; built-ins always); default: {mesh_surface} "
                        "for mesh files")
    p.add_argument("--spacing", type=positive_float, metavar="MM",
                   help="sample spacing [mm] of the sampled surface (default: from the object's size and the hand)")
    p.add_argument("--surface-seed", type=nonneg_int, default=defaults.SEED,
                   help="seed of the surface sample (default 0)")
    if scale:
        p.add_argument("--object-scale", type=positive_float, default=1.0,
                       help="uniform object scale applied first, e.g. 0.001 for a file in millimetres (default 1)")


def add_output_args(p: argparse.ArgumentParser, markdown: bool = False) -> None:
    """``--json PATH`` (and ``--markdown PATH``) of a benchmark, checked at parse time."""
    p.add_argument("--json", metavar="PATH", type=json_output, help="write the results as JSON ('-' for stdout)")
    if markdown:
        p.add_argument("--markdown", metavar="PATH", type=output_path(".md", ".markdown", ".txt"),
                       help="write the table as markdown")


def add_trials_arg(p: argparse.ArgumentParser, default: int, what: str = "random grasps per case") -> None:
    """``--trials N`` (N >= 1) of a benchmark."""
    p.add_argument("--trials", type=positive_int, default=default, help=f"{what} (default {default}, >= 1)")


# ---------------------------------------------------------------------------------------------
# flags generated from the settings (reach_icr.settings)
#: The palm-pose search's flags, shared by ``plan`` and ``hand`` (flat setting keys).
POSE_SEARCH_KEYS: tuple[str, ...] = ("directions", "rolls", "standoffs", "pose_budget")


def setting_flag(key: str) -> str:
    """The flag of a setting: ``pose_budget`` -> ``--pose-budget``."""
    return "--" + key.replace("_", "-")


def _setting_text(text: str, default):
    """A flag's text as the kind of value of its setting: comma-separated numbers (a list), an
    integer where the default is one, else a number."""
    text = str(text).strip()
    if "," in text:
        return [_number(x, float, "comma-separated numbers") for x in text.split(",") if x.strip()]
    if isinstance(default, int) and not isinstance(default, bool):
        return _number(text, int, "an integer")
    return _number(text, float, "a number")


def setting_converter(key: str, parse=None):
    """Converter of a setting's flag: the text read as the setting's kind of value (or by ``parse``),
    then checked by the setting's own check (:mod:`reach_icr.settings`)."""
    entry = setting_info()[key]

    def convert(text):
        v = parse(text) if parse is not None else _setting_text(text, entry["default"])
        try:
            return entry["check"](key, v)
        except InvalidParameterError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    convert.__name__ = key
    return convert


def add_setting_flags(p: argparse.ArgumentParser, keys, parse: dict | None = None) -> None:
    """One flag per setting key, its default, unit, description and check from the settings.

    Args:
        p: the parser.
        keys: flat setting keys (:func:`reach_icr.settings.setting_info`).
        parse: ``{key: converter}`` reading a flag's text before the setting's check (default: a
            number, an integer where the default is one, or comma-separated numbers).
    """
    info = setting_info()
    for key in keys:
        e = info[key]
        default = "none: " + e["doc"].split("(none: ", 1)[1].rstrip(")") if "(none: " in e["doc"] else e["default"]
        doc = e["doc"].split(" (none: ", 1)[0]
        unit = "" if e["unit"] == "-" else f" [{e['unit']}]"
        p.add_argument(setting_flag(key), dest=key, type=setting_converter(key, (parse or {}).get(key)),
                       default=e["default"], metavar=key.split("_")[-1].upper(),
                       help=f"{doc}{unit} (default {default})")


def add_pose_search_flags(p: argparse.ArgumentParser) -> None:
    """The palm-pose search's flags (:data:`POSE_SEARCH_KEYS`), as ``plan`` and ``hand`` take them."""
    add_setting_flags(p, POSE_SEARCH_KEYS, parse={"standoffs": positive_float_list})
