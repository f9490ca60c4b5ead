"""Typed records of a grasp database: what the reader and a build return."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path


@dataclass(frozen=True)
class ObjectRecord:
    """One row of ``objects``."""

    object_hash: str
    """SHA-256 of the mesh file's bytes (hex)."""
    name: str
    """Object name (the mesh file's stem)."""
    path: str
    """Mesh file as first given to a build."""
    n_points: int | None
    """Points of the surface model; ``None`` when the mesh could not be loaded."""


@dataclass(frozen=True)
class HandRecord:
    """One row of ``hands``."""

    hand_key: str
    """SHA-256 of ``"<description_sha256>:<urdf_sha256>"`` (hex)."""
    name: str
    """Hand name."""
    description_sha256: str
    """SHA-256 of the TOML description's bytes."""
    urdf_sha256: str
    """SHA-256 of the URDF's bytes."""
    description_path: str
    """The TOML description file at build time."""
    urdf_path: str
    """The URDF file at build time."""


@dataclass(frozen=True)
class RunRecord:
    """One row of ``runs`` (one object, hand and parameter set)."""

    run_id: str
    """SHA-256 of ``"<object_hash>:<hand_key>:<param_hash>"``."""
    object: ObjectRecord
    """The object."""
    hand: HandRecord
    """The hand."""
    param_hash: str
    """SHA-256 of :attr:`parameters` as canonical JSON."""
    parameters: dict
    """Every keyword of :func:`reach_icr.planning.planner.plan` the run used."""
    status: str
    """``"done"`` or ``"failed"``."""
    error: str | None
    """Why a failed run failed; ``None`` for a done run."""
    n_results: int
    """Number of stored results (ranked palm poses)."""
    software_version: str
    """reach-icr version that computed the run."""
    duration_s: float | None
    """Wall time of the run on its worker [s]."""
    finished_at: float | None
    """When the run finished (Unix time) [s]."""


@dataclass(frozen=True)
class StoredPlan:
    """A stored run in the planner's output shape. One result type of :meth:`GraspDatabase.query`
    and of :meth:`GraspDatabase.iter_plans`."""

    run: RunRecord
    """Which run it is, and its status."""
    data: dict
    """The run's output in the JSON shape of ``reach-icr plan`` (``object``, ``hand``,
    ``results`` by rank, ``timing_s``, ``counts``, and ``reason`` for a failed run)."""

    @property
    def results(self) -> list:
        """The ranked results as dictionaries (``data["results"]``)."""
        return self.data["results"]

    def to_dict(self) -> dict:
        """The ``reach-icr plan`` JSON, with a ``database`` entry describing the run."""
        out = dict(self.data)
        r = self.run
        out["database"] = {
            "run_id": r.run_id, "object_hash": r.object.object_hash, "hand_key": r.hand.hand_key,
            "param_hash": r.param_hash, "parameters": r.parameters, "status": r.status,
            "software_version": r.software_version,
        }
        return out

    def to_plan_result(self):
        """The run as a :class:`reach_icr.planning.planner.PlanResult` (via ``PlanResult.from_dict``)."""
        from ..planning.planner import PlanResult  # lazy: the planner (pinocchio, fcl) only when a run is rebuilt

        return PlanResult.from_dict(self.data)


@dataclass(frozen=True)
class DatabaseStats:
    """Summary of a database. Result of :meth:`GraspDatabase.stats`."""

    n_objects: int
    """Objects stored."""
    n_hands: int
    """Hands stored."""
    n_results: int
    """Results (ranked palm poses) stored."""
    by_status: dict
    """``{status: runs}``."""
    by_hand: dict
    """``{hand name: {status: runs}}``."""
    duration_percentiles_s: dict
    """``{"p50": s, "p90": s, "p99": s, "max": s, "mean": s}`` of run wall times [s] (empty
    when there are no runs)."""
    duration_percentiles_by_hand_s: dict
    """The same per hand name [s]."""
    errors: dict
    """``{reason (first 80 characters): runs}`` of failed runs, most frequent first."""

    def to_dict(self) -> dict:
        """JSON-ready copy."""
        return {k: getattr(self, k) for k in self.__dataclass_fields__}

    def format(self) -> str:
        """Human-readable text (what ``reach-icr db stats`` prints)."""
        total = sum(self.by_status.values())
        lines = [
            f"{self.n_objects} objects, {self.n_hands} hands, {total} runs, "
            f"{self.n_results} results",
            "runs by status: " + (", ".join(f"{k} {v}" for k, v in sorted(self.by_status.items()))
                                   or "none"),
        ]
        for hand, st in sorted(self.by_hand.items()):
            lines.append(f"  {hand}: " + ", ".join(f"{k} {v}" for k, v in sorted(st.items())))
        if self.duration_percentiles_s:
            lines.append("run time [s]: " + _fmt_pct(self.duration_percentiles_s))
            for hand, pct in sorted(self.duration_percentiles_by_hand_s.items()):
                lines.append(f"  {hand}: " + _fmt_pct(pct))
        if self.errors:
            lines.append("failures:")
            lines += [f"  {n} x {why}" for why, n in self.errors.items()]
        return "\n".join(lines)


def _fmt_pct(p: dict) -> str:
    return ", ".join(f"{k} {p[k]:.3g}" for k in ("p50", "p90", "p99", "max", "mean"))


@dataclass(frozen=True)
class BuildReport:
    """What a build did. Result of :func:`build`."""

    path: Path
    """The database file."""
    n_jobs: int
    """Distinct (object, hand, parameters) runs asked for."""
    n_skipped: int
    """Runs already in the database and not recomputed."""
    n_done: int
    """Runs computed now that found results."""
    n_failed: int
    """Runs computed now that failed (their reasons are in the database)."""
    elapsed_s: float
    """Wall time of the build [s]."""
    workers: int | None
    """Local pool processes; ``None`` on a Dask cluster."""
    scheduler: str | None
    """Dask scheduler address, or ``None`` for the local pool."""
    runs_per_minute: float
    """Computed runs per minute of wall time [1/min]."""
    failures: tuple = field(default_factory=tuple)
    """``(object name, hand name, reason)`` of each run that failed now."""

    def to_dict(self) -> dict:
        """JSON-ready copy."""
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["path"] = str(self.path)
        d["failures"] = [list(f) for f in self.failures]
        return d
