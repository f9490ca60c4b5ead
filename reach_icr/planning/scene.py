"""What every palm pose of one plan shares, and the bookkeeping of a plan's run.

- :class:`PlanningScene`: the hand, its workspaces, the object, its primitive wrenches, the
  collision model of the hand against the object, the settings, the search directions of the
  initial-grasp search. Built once per plan (:meth:`PlanningScene.build`).
- :class:`StageTimer`: seconds per named stage; time spent in collision checks inside a stage
  is moved to ``collision``.
- :class:`Tally`: the counts a plan reports.
- :class:`Progress`: progress messages to a stream or a callable.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass

import numpy as np

from ..errors import InvalidParameterError
from ..geometry.objects import get_object
from ..geometry.wrenches import primitive_wrenches
from ..hand.collision import CollisionChecker, HandCollisionModel
from ..hand.model import Hand, load_hand
from ..hand.workspace import build_workspace
from ..settings import PlanSettings
from .grasps import search_directions
from .poses import check_object_size

__all__ = ["STAGES", "PlanningScene", "Progress", "StageTimer", "Tally"]

#: Stages timed separately, in the order of the plan's ``timing_s``.
STAGES: tuple[str, ...] = ("workspace", "filter", "initial_grasp", "icr", "ik", "collision", "extension")


class StageTimer:
    """Seconds per stage (:data:`STAGES`, plus any other name used)."""

    def __init__(self):
        self.seconds: dict[str, float] = dict.fromkeys(STAGES, 0.0)
        self.collision_clock: Callable[[], float] = lambda: 0.0
        """Seconds spent in collision checks so far (set once the collision model exists)."""

    def add(self, name: str, seconds: float) -> None:
        """Add ``seconds`` to stage ``name``."""
        self.seconds[name] = self.seconds.get(name, 0.0) + seconds

    @contextmanager
    def stage(self, name: str, split_collision: bool = False) -> Iterator[None]:
        """Time a block as stage ``name``; with ``split_collision``, the collision checks' own
        time inside it counts as ``collision`` instead."""
        t0, c0 = time.perf_counter(), self.collision_clock()
        try:
            yield
        finally:
            elapsed = time.perf_counter() - t0
            if split_collision:
                dc = self.collision_clock() - c0
                self.add("collision", dc)
                elapsed -= dc
            self.add(name, elapsed)


@dataclass
class Tally:
    """Counts of one plan (:attr:`~reach_icr.planning.results.PlanResult.counts`)."""

    poses: int = 0
    poses_clear: int = 0
    poses_reachable: int = 0
    poses_searched: int = 0
    poses_grasped: int = 0
    poses_confirmed: int = 0
    poses_skipped: int = 0
    poses_unclear: int = 0
    candidates: int = 0
    ik_calls: int = 0
    finger_pair_checks: int = 0

    def as_dict(self, collision_counts) -> dict:
        """The counts, with the collision model's ``collision_checks``."""
        out = asdict(self)
        out["collision_checks"] = collision_counts.object_checks
        return out


class Progress:
    """Progress messages: ``None`` (silent), a text stream, or a callable taking one string."""

    def __init__(self, sink):
        self.sink = sink

    def __call__(self, msg: str) -> None:
        if self.sink is None:
            return
        if callable(self.sink) and not hasattr(self.sink, "write"):
            self.sink(msg)
            return
        print(f"reach-icr plan: {msg}", file=self.sink, flush=True)


def load_surface(object, hand, settings: PlanSettings):
    """The object's surface model as the planner uses it (scaled; for a mesh file, the
    ``surface`` setting, by default the sampled surface at a spacing chosen for ``hand``'s
    smallest fingertip). ``reach-icr object OBJ --hand HAND`` gives the same points."""
    from .. import defaults
    from ..geometry.objects import BUILTIN_OBJECTS, SurfaceModel

    su = settings.surface
    kind = su.kind
    if kind is None and not isinstance(object, SurfaceModel) and str(object) not in BUILTIN_OBJECTS:
        kind = defaults.PLAN_MESH_SURFACE
    if isinstance(object, SurfaceModel) or (str(object) in BUILTIN_OBJECTS and kind in (None, "vertices")):
        obj = get_object(object)  # the model as given, scaled below exactly as before
        return obj if settings.object_scale == 1.0 else obj.moved(scale=settings.object_scale)
    tip = min((f.tip_radius for f in hand.fingers), default=None) or None
    return get_object(object, surface=kind, spacing=su.spacing, seed=su.seed, tip_radius=tip,
                      scale=settings.object_scale)


def _select_hand(hand, fingers) -> Hand:
    if isinstance(hand, Hand):
        return hand if fingers is None else hand.select(fingers)
    return load_hand(hand, fingers=fingers)


@dataclass(frozen=True, eq=False)
class PlanningScene:
    """Everything the palm poses of one plan share."""

    hand: Hand
    """The hand, with the planned finger subset."""
    workspace: object
    """:class:`~reach_icr.hand.workspace.HandWorkspace` of the selected fingers."""
    obj: object
    """The object (``SurfaceModel``, object frame, scaled)."""
    wrenches: object
    """Its primitive wrenches (:class:`~reach_icr.geometry.wrenches.WrenchSet`)."""
    collision: CollisionChecker
    """Collision checks of the hand against the object."""
    settings: PlanSettings
    """The plan's settings."""
    directions: np.ndarray
    """``(D, w)`` unit directions of the initial-grasp search's bound of ``Q``."""

    @classmethod
    def build(cls, object, hand, settings: PlanSettings, timer: StageTimer, cache: dict) -> PlanningScene:
        """Load the hand and the object, build the workspaces, check the size, compute the wrenches
        and build the collision model. ``cache``: ``use_cache`` and ``cache_dir`` of the workspace cache.

        Raises:
            ObjectTooLargeError: the size check fails.
            InvalidParameterError: a planar hand with a 3D object or the reverse.
        """
        s = settings
        hand = _select_hand(hand, s.fingers)
        obj = load_surface(object, hand, s)
        if hand.planar != (obj.dim == 2):
            kind = "a planar hand" if hand.planar else "a 3D hand"
            raise InvalidParameterError(
                f"hand '{hand.name}' is {kind} but object '{obj.name}' is {obj.dim}D: plan 2D contours "
                "with a planar hand (e.g. planar3) and 3D objects with a 3D hand"
            )
        with timer.stage("workspace"):
            ws = build_workspace(hand, n_samples=s.workspace.samples, seed=s.workspace.seed,
                                 sampler=s.workspace.sampler, **cache)
        with timer.stage("setup"):
            if s.check_size:
                check_object_size(obj, hand, ws, s.size_factor, s.thickness_sources)
            c = s.contact
            wset = primitive_wrenches(obj, mu=c.mu, n_edges=c.edges, n_layers=c.layers, normal_ray=c.normal_ray,
                                      contact=c.kind, mu_torsion=c.mu_torsion)
        with timer.stage("collision"):
            c = s.collision
            model = HandCollisionModel.of(hand, c.link_penetration, c.tip_penetration, s.seed,
                                          c.always_colliding_samples, c.always_colliding_fraction)
            cc = CollisionChecker(hand, obj, model=model)
        timer.collision_clock = lambda: cc.counts.time_s
        dirs = search_directions(wset.wrench_dim, s.grasp.search_directions, s.seed)
        return cls(hand, ws, obj, wset, cc, s, dirs)
