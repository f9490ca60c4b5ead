"""Exception types of reach-icr.

Every error that a user can cause derives from :class:`ReachICRError`, so a caller can catch one
type. Each subclass names one problem, and its message says what was wrong and how to fix it.
Several also derive from the matching built-in (``ValueError``, ``FileNotFoundError``...) so that
generic handlers keep working.
"""

from __future__ import annotations


class ReachICRError(Exception):
    """Root of every error raised by reach-icr for bad input or an impossible request."""


# --- parameters and indices -------------------------------------------------------------------
class InvalidParameterError(ReachICRError, ValueError):
    """A numeric or named parameter is out of range (``mu < 0``, ``alpha`` not in (0, 1], ...)."""


class NonFiniteInputError(ReachICRError, ValueError):
    """An array given by the caller contains NaN or infinity."""


class GraspIndexError(ReachICRError, IndexError):
    """A grasp names a point index that is out of range or repeated."""


# --- objects ----------------------------------------------------------------------------------
class UnknownObjectError(ReachICRError, KeyError):
    """An object name is neither a built-in nor an existing mesh file."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class MeshLoadError(ReachICRError, OSError):
    """A mesh file is missing, unreadable, empty or of an unknown format."""


class DegenerateMeshError(ReachICRError, ValueError):
    """A mesh has no faces, or no face of positive area, or too few points to grasp."""


class NotWatertightError(ReachICRError, ValueError):
    """A mesh is not closed, and the caller asked for a watertight one (``strict=True``)."""


class SeparatePartsError(ReachICRError, ValueError):
    """A mesh holds parts that lie far apart: several objects in one file, not one object."""


# --- grasps -----------------------------------------------------------------------------------
class NotForceClosureError(ReachICRError, ValueError):
    """The initial grasp given to ICR computation is not force closure."""


class NoGraspFoundError(ReachICRError, RuntimeError):
    """A search (random initial grasp, palm poses) found no force-closure grasp."""


class ReachICRWarning(UserWarning):
    """Warning category for recoverable input problems (repaired meshes, several bodies...)."""


# --- hands (reach_icr.hand.model, workspace, reach, collision) --------------------------------------
class UnknownHandError(ReachICRError, KeyError):
    """A hand name is neither a shipped description nor an existing ``.toml`` file."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class HandDescriptionError(ReachICRError, ValueError):
    """A hand description (TOML) is unreadable, malformed, or has a missing or bad value."""


class URDFLoadError(ReachICRError, ValueError):
    """A hand's URDF is missing or fails to parse."""


class MissingFrameError(ReachICRError, KeyError):
    """A hand description names a frame that the URDF does not have; lists the frames it has."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class FingerWithoutJointsError(ReachICRError, ValueError):
    """A finger's tip frame is not moved by any joint between it and the palm frame."""


class UnsupportedJointError(ReachICRError, ValueError):
    """A finger chain holds a joint that is not a 1-DoF revolute or prismatic joint."""


class UnknownFingerError(ReachICRError, KeyError):
    """A finger subset names a finger the hand does not have."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class CoupledJointsError(ReachICRError, ValueError):
    """Fingers coupled through a mimic joint were given different values of their shared joint."""


# --- extension --------------------------------------------------------------------------------
class UncertifiedRegionsError(ReachICRError, ValueError):
    """A certified extension was asked for regions that carry no certificate (unsound initial test)."""


# --- sizes and outputs ------------------------------------------------------------------------
class ProblemTooLargeError(ReachICRError, MemoryError):
    """A request would need more memory than the budget (:mod:`reach_icr.limits`); the message
    says how much, and which parameter to lower."""


class OutputPathError(ReachICRError, OSError):
    """An output path cannot be written: its folder is missing or read-only, it is a folder, or
    its extension is not one the writer supports. Checked before any work starts."""


class InternalError(ReachICRError, RuntimeError):
    """A bug in reach-icr (an unexpected exception), reported on one line by the CLI."""


# --- optional dependencies --------------------------------------------------------------------
class MissingDependencyError(ReachICRError, ImportError):
    """An optional dependency is not installed (matplotlib for pictures: the ``viz`` extra)."""


# --- planning (reach_icr.planning.planner) -------------------------------------------------------------
class ObjectTooLargeError(ReachICRError, ValueError):
    """The object's thinnest part is far wider than the hand's fingertips can span."""


# --- grasp databases ------------------------------------------------------------------------------
class DatabaseError(ReachICRError):
    """A grasp database file is not a reach-icr database, or cannot be opened or written."""


class DatabaseBusyError(DatabaseError):
    """Another build is writing the same database file."""


class BuildInterruptedError(DatabaseError):
    """A build was stopped (SIGTERM, SIGINT) after storing the runs that had finished; running the
    same build again resumes it. ``exit_code`` is 128 + the signal number, as a shell reports it."""

    def __init__(self, message: str, exit_code: int = 130):
        super().__init__(message)
        self.exit_code = exit_code


class NotInDatabaseError(DatabaseError, KeyError):
    """A query names an object, hand or parameter set the database does not hold (or several)."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""
