"""The machinery of settings: value checks, the :func:`setting` field, validated groups, the flat view.

:mod:`reach_icr.settings` declares the table of settings (the groups and :class:`PlanSettings`)
with what is defined here:

- checks (:func:`integer`, :func:`real`, :func:`positive`, :func:`flag`, :func:`one_of`,
  :func:`optional`, :func:`count_or_values`, :func:`finger_names`, :func:`values`): each is called
  as ``check(key, value)`` and returns the normalized value or raises
  :class:`~reach_icr.errors.InvalidParameterError`;
- :func:`setting`, which declares one field with its default, unit, description, check and flat key;
- :class:`SettingsGroup`, the base of a frozen group, which runs the checks when it is built;
- :class:`FlatSettings`, the base of a settings object made of groups, with its flat view: every
  setting by a key unique over the whole object (:meth:`FlatSettings.to_dict`,
  :meth:`FlatSettings.from_dict`, :meth:`FlatSettings.replace`, :meth:`FlatSettings.flat_info`).
"""

from __future__ import annotations

import math
from dataclasses import MISSING, field, fields, is_dataclass, replace

import numpy as np

from .errors import InvalidParameterError

__all__ = [
    "FlatSettings",
    "SettingsGroup",
    "count_or_values",
    "finger_names",
    "flag",
    "integer",
    "one_of",
    "optional",
    "positive",
    "real",
    "setting",
    "values",
]


# ---------------------------------------------------------------------------------------------
# checks: each takes (key, value) and returns the normalized value or raises InvalidParameterError
def _is_int(v) -> bool:
    return not isinstance(v, bool) and isinstance(v, int | np.integer)


def integer(lo: int | None = None):
    """An integer ``>= lo``."""

    def check(key, v):
        if not _is_int(v) or (lo is not None and v < lo):
            bound = f" >= {lo}" if lo is not None else ""
            raise InvalidParameterError(f"{key} must be an integer{bound}, got {v!r}")
        return int(v)

    return check


def real(lo: float | None = None, hi: float | None = None, lo_open: bool = False):
    """A finite number in ``[lo, hi]`` (``(lo, hi]`` when ``lo_open``)."""

    def check(key, v):
        ok = not isinstance(v, bool) and isinstance(v, int | float | np.integer | np.floating)
        x = float(v) if ok else math.nan
        if ok and math.isfinite(x):
            ok = (lo is None or (x > lo if lo_open else x >= lo)) and (hi is None or x <= hi)
        else:
            ok = False
        if not ok:
            left = "(" if lo_open else "["
            span = f" in {left}{lo if lo is not None else '-inf'}, {hi if hi is not None else 'inf'}]"
            raise InvalidParameterError(f"{key} must be a finite number{span}, got {v!r}")
        return x

    return check


def positive(key, v):
    """A finite number ``> 0``."""
    return real(0.0, lo_open=True)(key, v)


def flag(key, v):
    """``True`` or ``False``."""
    if not isinstance(v, bool | np.bool_):
        raise InvalidParameterError(f"{key} must be true or false, got {v!r}")
    return bool(v)


def one_of(choices: tuple, what: str):
    """One of ``choices`` (``what`` names the kind of thing in the message)."""

    def check(key, v):
        if v not in choices:
            raise InvalidParameterError(f"unknown {what} '{v}': use one of {', '.join(map(str, choices))}")
        return v

    return check


def optional(inner):
    """``None`` or what ``inner`` accepts."""

    def check(key, v):
        if v is None:
            return None
        try:
            return inner(key, v)
        except InvalidParameterError as exc:
            raise InvalidParameterError(f"{exc} (or leave it out)") from None

    return check


def count_or_values(width: int | None, what: str):
    """A count ``>= 1``, or a non-empty list of finite values (rows of ``width`` when given)."""

    def check(key, v):
        if _is_int(v):
            return integer(1)(key, v)
        try:
            a = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            a = np.zeros(0)
        a = a.reshape(-1, width) if width and a.size % width == 0 else a.reshape(-1)
        bad = a.size == 0 or not np.all(np.isfinite(a)) or (width and a.ndim != 2)
        if width and not bad:
            bad = bool(np.any(np.linalg.norm(a, axis=1) < 1e-12))  # rows are directions: non-zero
        if bad:
            raise InvalidParameterError(f"{key} must be a count >= 1 or a non-empty list of {what}, got {v!r}")
        return tuple(tuple(float(x) for x in r) for r in a) if width else tuple(float(x) for x in a)

    return check


def finger_names(key, v):
    """``None`` (all fingers), ``"a,b,c"`` or a list of names; kept as a tuple."""
    if v is None:
        return None
    names = [s.strip() for s in v.split(",") if s.strip()] if isinstance(v, str) else list(v)
    if not names or not all(isinstance(n, str) and n for n in names):
        raise InvalidParameterError(f"{key} must be finger names (a list or 'a,b,c'), got {v!r}")
    return tuple(names)


def values(lo: float | None = None, what: str = "numbers"):
    """A non-empty list of finite numbers (``>= lo`` when given); kept as a tuple."""

    def check(key, v):
        try:
            a = np.atleast_1d(np.asarray(v, dtype=float)).reshape(-1)
        except (TypeError, ValueError):
            a = np.zeros(0)
        if a.size == 0 or not np.all(np.isfinite(a)) or (lo is not None and np.any(a < lo)):
            raise InvalidParameterError(f"{key} must be a non-empty list of finite {what}, got {v!r}")
        return tuple(float(x) for x in a)

    return check


# ---------------------------------------------------------------------------------------------
def setting(default, unit: str, doc: str, check, key: str | None = None):
    """Declare one setting: a dataclass field with its default, unit, description, check and flat key.

    Args:
        default: the default value (JSON-representable: numbers, strings, ``None``, tuples).
        unit: ``"m"``, ``"rad"``, ``"deg"``, ``"s"``, ``"-"`` (dimensionless) or ``"count"``.
        doc: one line.
        check: ``check(key, value) -> normalized value``; raises
            :class:`~reach_icr.errors.InvalidParameterError`.
        key: flat key (defaults to the field name).
    """
    return field(default=default, metadata={"unit": unit, "doc": doc, "check": check, "key": key})


def _validate(obj) -> None:
    for f in fields(obj):
        check = f.metadata.get("check")
        if check is not None:
            object.__setattr__(obj, f.name, check(f.metadata.get("key") or f.name, getattr(obj, f.name)))


class SettingsGroup:
    """Base of a settings group (a frozen dataclass of :func:`setting` fields): validates its fields
    on construction."""

    def __post_init__(self):
        _validate(self)


class FlatSettings(SettingsGroup):
    """Base of a settings object (a frozen dataclass) whose fields are :class:`SettingsGroup` fields
    (each with a ``default_factory``) or :func:`setting` fields, read and written by flat keys.

    ``_ignored_keys``: keys a flat dict may carry besides the settings, ignored on reading.
    """

    _ignored_keys: tuple[str, ...] = ()

    def __post_init__(self):
        for f in fields(self):
            if f.metadata.get("check") is None and not isinstance(getattr(self, f.name), f.default_factory):
                raise InvalidParameterError(
                    f"{type(self).__name__}.{f.name} must be a {f.default_factory.__name__}"
                )
        _validate(self)

    # -- the flat view ---------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """Flat, JSON-ready dict of every setting by its flat key (tuples become lists)."""
        return {key: _jsonable(getattr(owner, name)) for key, (owner, name) in _flat_items(self).items()}

    @classmethod
    def from_dict(cls, d: dict | None = None, **keywords):
        """Settings from a flat dict (:meth:`to_dict`, a plan JSON's ``parameters``) and/or flat keywords;
        settings left out take their defaults.

        Keys in ``_ignored_keys`` (for :class:`~reach_icr.settings.PlanSettings`,
        :data:`~reach_icr.settings.RECORDED_KEYS`) are ignored.

        Raises:
            InvalidParameterError: an unknown key, or a value its check refuses.
        """
        return cls().replace(**{**dict(d or {}), **keywords})

    def replace(self, **keywords):
        """A copy with the given flat keys changed (validated)."""
        flat = self.flat_info()
        values_ = {k: v for k, v in keywords.items() if k not in self._ignored_keys}
        unknown = sorted(set(values_) - set(flat))
        if unknown:
            raise InvalidParameterError(
                f"unknown planner setting(s): {', '.join(unknown)}; known: {', '.join(sorted(flat))}"
            )
        groups: dict[str | None, dict] = {}
        for key, v in values_.items():
            group, name = flat[key]["path"]
            groups.setdefault(group, {})[name] = v
        top = groups.pop(None, {})
        for group, changes in groups.items():
            top[group] = replace(getattr(self, group), **changes)
        return replace(self, **top)

    def __getitem__(self, key: str):
        """The value of a flat key (``settings["ik_tolerance"]``)."""
        info = self.flat_info()
        group, name = info[key]["path"] if key in info else (None, None)
        if name is None:
            raise KeyError(key)
        return getattr(getattr(self, group) if group else self, name)

    @classmethod
    def flat_info(cls) -> dict:
        """``{flat key: {"path": (group or None, field), "default", "unit", "doc", "check"}}`` for every
        setting (built once per class)."""
        info = _INFO.get(cls)
        if info is None:
            info = {}
            for f in fields(cls):
                if f.metadata.get("check") is None:
                    for g in fields(f.default_factory):
                        info[g.metadata.get("key") or g.name] = _entry((f.name, g.name), g)
                else:
                    info[f.metadata.get("key") or f.name] = _entry((None, f.name), f)
            _INFO[cls] = info
        return info


_INFO: dict[type, dict] = {}


def _jsonable(v):
    if isinstance(v, tuple | list):
        return [_jsonable(x) for x in v]
    return v


def _flat_items(s: FlatSettings) -> dict:
    out = {}
    for f in fields(s):
        v = getattr(s, f.name)
        if is_dataclass(v):
            for g in fields(v):
                out[g.metadata.get("key") or g.name] = (v, g.name)
        else:
            out[f.metadata.get("key") or f.name] = (s, f.name)
    return out


def _entry(path, f) -> dict:
    default = f.default if f.default is not MISSING else None
    return {"path": path, "default": _jsonable(default), "unit": f.metadata["unit"], "doc": f.metadata["doc"],
            "check": f.metadata["check"]}
