"""Whole-hand joint states: every joint of a hand by name, mimic couplings honoured.

A finger's configuration holds its **actuated** joints (:mod:`reach_icr.hand.model`). A
whole-hand state names every joint of the hand: the selected fingers' joints, the resting
fingers' joints at their ``rest`` values, and every mimic joint at ``multiplier * leader +
offset``. :class:`HandJoints` holds what that takes (names, rest values, the mimic table), so a
state can be assembled, and a JSON state checked, without loading the hand again.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import CoupledJointsError, InvalidParameterError

__all__ = ["HandJoints"]

#: Two values of a joint agree within this [rad or m] (JSON round trips are exact; IK is not).
COUPLING_TOL = 1e-9


@dataclass(frozen=True)
class HandJoints:
    """The joints of a hand: enough to assemble and check whole-hand joint states."""

    names: tuple[str, ...]
    """Every joint of the hand (each finger's chain, palm to tip, mimic joints included)."""
    fingers: dict
    """``{finger name: (actuated joint names, palm to tip)}``, every finger of the hand."""
    rest: dict
    """``{actuated joint name: rest value [rad or m]}``."""
    mimic: tuple
    """``(mimic joint, leader joint, multiplier, offset)`` per mimic joint."""

    @classmethod
    def from_hand(cls, hand) -> HandJoints:
        """The joints of a loaded :class:`~reach_icr.hand.model.Hand`."""
        rest = {}
        for f in hand.all_fingers:
            for name, v in zip(f.joint_names, f.rest, strict=True):
                rest[name] = float(v)
        return cls(
            names=tuple(n for f in hand.all_fingers for n in f.chain_joint_names),
            fingers={f.name: tuple(f.joint_names) for f in hand.all_fingers},
            rest=rest,
            mimic=tuple(tuple(m) for f in hand.all_fingers for m in f.mimic),
        )

    def state(self, finger_q: dict | None = None) -> dict[str, float]:
        """Whole-hand joint state.

        Args:
            finger_q: ``{finger name: (k,) actuated joint values}``; other fingers at rest.

        Returns:
            ``{joint name: value}`` over :attr:`names`.

        Raises:
            InvalidParameterError: an unknown finger or a wrong number of values.
            CoupledJointsError: two fingers sharing an actuated joint were given different values.
        """
        act = dict(self.rest)
        given: dict[str, tuple[str, float]] = {}
        for fname, qf in (finger_q or {}).items():
            if fname not in self.fingers:
                raise InvalidParameterError(f"no finger '{fname}' (fingers: {', '.join(self.fingers)})")
            joints = self.fingers[fname]
            q = np.asarray(qf, dtype=float).reshape(-1)
            if q.size != len(joints):
                raise InvalidParameterError(
                    f"finger '{fname}' has {len(joints)} joints ({', '.join(joints)}), got {q.size} values"
                )
            for name, v in zip(joints, q.tolist(), strict=True):
                if name in given and abs(given[name][1] - v) > COUPLING_TOL:
                    raise CoupledJointsError(
                        f"fingers '{given[name][0]}' and '{fname}' share joint '{name}' (a mimic coupling) "
                        f"but were given {given[name][1]} and {v}; coupled fingers move together"
                    )
                given[name] = (fname, v)
                act[name] = v
        lead = {m[0]: m for m in self.mimic}
        out = {}
        for name in self.names:
            if name in lead:
                _, leader, mult, off = lead[name]
                out[name] = float(mult * act[leader] + off)
            else:
                out[name] = float(act[name])
        return out

    def check(self, state: dict) -> None:
        """Check a whole-hand state: every joint named, every mimic joint on its leader.

        Raises:
            InvalidParameterError: a joint is missing or unknown.
            CoupledJointsError: a mimic joint is off its leader's value.
        """
        missing = [n for n in self.names if n not in state]
        extra = [n for n in state if n not in self.names]
        if missing or extra:
            raise InvalidParameterError(
                f"a whole-hand joint state names every joint of the hand; missing: {missing}, unknown: {extra}"
            )
        for name, leader, mult, off in self.mimic:
            want = mult * float(state[leader]) + off
            if abs(float(state[name]) - want) > COUPLING_TOL:
                raise CoupledJointsError(
                    f"mimic joint '{name}' is {state[name]} but its leader '{leader}' puts it at {want} "
                    f"({mult} * {state[leader]} + {off})"
                )

    def finger_q(self, state: dict, finger: str) -> np.ndarray:
        """``(k,)`` actuated joint values of one finger in a (checked) whole-hand state."""
        self.check(state)
        return np.array([float(state[n]) for n in self.fingers[finger]])

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {
            "names": list(self.names),
            "fingers": {k: list(v) for k, v in self.fingers.items()},
            "rest": dict(self.rest),
            "mimic": [list(m) for m in self.mimic],
        }

    @classmethod
    def from_dict(cls, d: dict) -> HandJoints:
        """Rebuild from :meth:`to_dict` output."""
        return cls(
            names=tuple(d["names"]),
            fingers={k: tuple(v) for k, v in d["fingers"].items()},
            rest={k: float(v) for k, v in d["rest"].items()},
            mimic=tuple((str(m[0]), str(m[1]), float(m[2]), float(m[3])) for m in d["mimic"]),
        )
