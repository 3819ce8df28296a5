"""Scenarios of the RL evaluation protocol (numpy only).

A scenario is a scene (a registered family and a seed), start poses, goal poses
solved by :func:`coverage_opt.goal.find_goal_poses` for the target frame (the last
one) from those starts, and the horizon (the scene's frames). Starts are drawn from
the scenario's own seed: positions uniform over the inner wall, at least ``2 d_col``
apart, inside the bounds and on the wall's footprint, each camera looking at a
random point of the tissue. A start whose solved goal no method can reach (two
cameras' end points on the step lattice closer than ``d_col``, see
:func:`reachable`) is drawn again from the same stream.

Splits are by scene seed, so no scene of one split appears in another:

==========  ====================  =========================================
split       scene seeds           use
==========  ====================  =========================================
train       0 to 5                training only
validation  100 to 102            checkpoint and model selection only
test        200 to 214            reporting only, never used for a choice
==========  ====================  =========================================

each over every family in :data:`FAMILIES` (so 30 test scenarios: 15 seeds x 2
families, one start each; training draws several starts per scene).

Solved goals are cached as small JSON files (``cache_dir``, default
``$COVERAGE_OPT_CACHE`` or ``<tmp>/coverage-opt-scenarios``), keyed by everything
that determines them, so repeated evaluation does not solve them again.
"""

from __future__ import annotations

import hashlib
import json
import tempfile
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from coverage_opt.environment import env_folder
from coverage_opt.errors import InvalidParameterError
from coverage_opt.validation import check_choice

if TYPE_CHECKING:
    from problems.scenes import Scene

__all__ = ["FAMILIES", "SPLITS", "Scenario", "make_scenarios", "sample_start", "reachable",
           "scene_for", "default_cache_dir"]

FAMILIES = ("deforming-abdomen-v0", "bowel-loops-v0")
SPLITS = {"train": range(0, 6), "validation": range(100, 103), "test": range(200, 215)}
_VERSION = 3  # bump when the start sampler or the goal solving changes


@dataclass(frozen=True, eq=False)
class Scenario:
    """One evaluation scenario (see the module docstring).

    Attributes
    ----------
    family : str
        Scene family (a registered scene id).
    scene_seed : int
        Seed of the scene.
    index : int
        Which start of the scene (0 to ``per_scene - 1``).
    split : str
        ``train``, ``validation`` or ``test``.
    start, goal : np.ndarray (N_C, 5)
        Start poses and the solved goal poses.
    horizon : int
        Frames of the run.
    frames, points : int or None
        Size of the scene (None: the family's default).
    """

    family: str
    scene_seed: int
    index: int
    split: str
    start: np.ndarray = field(repr=False)
    goal: np.ndarray = field(repr=False)
    horizon: int = 562
    frames: int | None = None
    points: int | None = None

    @property
    def name(self) -> str:
        """``family/s<seed>/k<index>``, unique within the protocol."""
        return f"{self.family}/s{self.scene_seed}/k{self.index}"

    def scene(self) -> Scene:
        """The scenario's scene (:func:`scene_for`, cached).

        Returns
        -------
        problems.scenes.Scene
            The scene of the family and seed, of the scenario's size.
        """
        return scene_for(self.family, self.scene_seed, self.frames, self.points)


@lru_cache(maxsize=24)
def scene_for(family: str, seed: int, frames: int | None = None,
              points: int | None = None) -> Scene:
    """The scene of a family and seed (the last few are kept in memory).

    Parameters
    ----------
    family : str
        Scene family (a registered scene id).
    seed : int
        Seed of the scene.
    frames, points : int, optional
        Size of the scene (None: the family's default).

    Returns
    -------
    problems.scenes.Scene
        The scene (shared between calls with the same arguments: do not modify it).
    """
    from problems.scenes import make_scene

    return make_scene(family, seed=int(seed), frames=frames, points=points)


def default_cache_dir() -> Path:
    """Where solved goals are cached by default.

    Returns
    -------
    Path
        ``$COVERAGE_OPT_CACHE``, else ``<tmp>/coverage-opt-scenarios``.
    """
    return env_folder("COVERAGE_OPT_CACHE") or Path(tempfile.gettempdir()) / \
        "coverage-opt-scenarios"


def sample_start(rng: np.random.Generator, scene: Scene, n_cameras: int = 6, *,
                 d_col: float = 15.0, extent: float = 130.0,
                 max_tries: int = 10_000) -> np.ndarray:
    """Start poses ``(n_cameras, 5)`` drawn from ``rng``: valid on the wall at frame 0.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of every random draw.
    scene : problems.scenes.Scene
        The scene (its wall and first frame's points).
    n_cameras : int
        Number of cameras.
    d_col : float
        Collision distance; cameras are at least ``2 d_col`` apart.
    extent : float
        Half-width [mm] of the square positions are drawn from (capped at the
        wall's bound); positions outside the wall's footprint are drawn again.
    max_tries : int
        Draws before giving up.

    Returns
    -------
    np.ndarray (n_cameras, 5)
        The poses, each camera looking at a random point of the tissue (with noise).

    Raises
    ------
    InvalidParameterError
        When no valid set is drawn within ``max_tries``.

    Examples
    --------
    >>> from problems.scenes import make_scene
    >>> p = sample_start(np.random.default_rng(0), make_scene(frames=2, points=50))
    >>> p.shape
    (6, 5)
    """
    wall = scene.wall
    off = float(scene.wall_offset[0])
    lim = min(extent, wall.bound)
    for _ in range(max_tries):
        xy = rng.uniform(-lim, lim, (n_cameras, 2))
        if np.any((xy**2).sum(axis=1) >= wall.radius**2):
            continue
        d = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + np.eye(n_cameras) * 1e9
        if n_cameras > 1 and d.min() < 2 * d_col:
            continue
        p = np.zeros((n_cameras, 5))
        p[:, :2] = xy
        p = wall.place(p, off)
        pts = scene.points[0]
        target = pts[rng.integers(0, len(pts), n_cameras)]
        dvec = target - p[:, :3]
        dvec /= np.linalg.norm(dvec, axis=1, keepdims=True)
        p[:, 3] = np.arcsin(np.clip(-dvec[:, 0], -1, 1)) + rng.normal(0, 0.05, n_cameras)
        p[:, 4] = np.arctan2(-dvec[:, 1], -dvec[:, 2]) + rng.normal(0, 0.05, n_cameras)
        return p
    raise InvalidParameterError("could not draw separated start poses")


def reachable(scene: Scene, start: ArrayLike, goal: ArrayLike, d_col: float = 15.0) -> bool:
    """Whether the goal can be reached by unit steps at all: the lattice points nearest
    the goal (where every interpolator stops, within half a step of it) keep every
    pair of cameras at least ``d_col`` apart on the last frame's wall. Goal poses
    that are ``d_col`` apart can still fail this by the rounding to whole steps.

    Parameters
    ----------
    scene : problems.scenes.Scene
        The scene (its unit steps and last frame's wall).
    start, goal : array_like (N_C, 5)
        Start and goal poses.
    d_col : float
        Collision distance.

    Returns
    -------
    bool
        True when the end points keep every pair ``d_col`` apart.

    Examples
    --------
    >>> from problems.scenes import make_scene
    >>> scene = make_scene(frames=2, points=50)
    >>> p = sample_start(np.random.default_rng(0), scene)
    >>> reachable(scene, p, p)
    True
    """
    from coverage_opt.interpolation.base import Steps, steps_to_goal

    steps = Steps.for_scene(scene)
    end = np.array(start, dtype=float)
    end[:, [0, 1, 3, 4]] += steps_to_goal(start, goal, steps) * steps.per_dof()
    end = scene.wall.place(end, float(scene.wall_offset[-1]))
    if len(end) < 2:
        return True
    d = np.linalg.norm(end[:, None, :3] - end[None, :, :3], axis=2) + np.eye(len(end)) * 1e9
    return bool(d.min() >= d_col)


def _key(family, seed, index, solver, frames, points, n_cameras) -> str:
    text = json.dumps([_VERSION, family, int(seed), int(index), solver, frames, points,
                       n_cameras])
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _solve(family, seed, index, split, *, solver, frames, points, n_cameras, cache_dir):
    from coverage_opt.goal.dispatch import find_goal_poses

    cache = None
    if cache_dir is not False:
        cache = Path(cache_dir or default_cache_dir())
        path = cache / f"{family}_{seed}_{index}_{_key(family, seed, index, solver, frames, points, n_cameras)}.json"
        if path.is_file():
            try:
                d = json.loads(path.read_text())
                start, goal = np.array(d["start"], dtype=float), np.array(d["goal"], dtype=float)
                if start.shape == goal.shape == (n_cameras, 5):
                    return start, goal, int(d["horizon"])
            except (ValueError, KeyError, TypeError):
                pass  # a damaged cache entry is solved again
    scene = scene_for(family, seed, frames, points)
    ss = np.random.SeedSequence([int(seed), int(index), 7919])
    rng = np.random.default_rng(ss)
    for _ in range(50):
        start = sample_start(rng, scene, n_cameras)
        res = find_goal_poses(scene, scene.n_frames - 1, start, solver=solver)
        goal = np.asarray(res.poses, dtype=float)
        if reachable(scene, start, goal):
            break
    else:  # pragma: no cover - never seen
        raise InvalidParameterError(f"no reachable goal for {family} seed {seed}")
    horizon = int(scene.n_frames)
    if cache is not None:
        from coverage_opt.files import atomic_write

        cache.mkdir(parents=True, exist_ok=True)
        text = json.dumps({"family": family, "seed": int(seed), "index": int(index),
                           "solver": solver, "start": start.tolist(), "goal": goal.tolist(),
                           "horizon": horizon})
        atomic_write(path, lambda fh: fh.write(text))
    return start, goal, horizon


def make_scenarios(split: str, *, families=FAMILIES, seeds=None, per_scene: int = 1,
                   solver: str = "hybrid", frames: int | None = None,
                   points: int | None = None, n_cameras: int = 6,
                   cache_dir=None) -> list[Scenario]:
    """The scenarios of a split (see the module docstring).

    Parameters
    ----------
    split : {"train", "validation", "test"}
        Which split's scene seeds.
    families : sequence of str
        Scene families (registered scene ids).
    seeds : sequence of int, optional
        Scene seeds (default: the split's); must lie in the split's range.
    per_scene : int
        Starts per scene (``index`` 0 to ``per_scene - 1``).
    solver : str
        Goal solver (``hybrid`` or ``bnb``).
    frames, points : int, optional
        Smaller scenes (tests); the horizon is the scene's frames.
    n_cameras : int
        Cameras of each scenario.
    cache_dir : path, None or False
        Where solved goals are cached (None: :func:`default_cache_dir`; False: no cache).

    Returns
    -------
    list of Scenario
        Family by family, seed by seed, ``per_scene`` starts each.

    Examples
    --------
    >>> sc = make_scenarios("test", seeds=[200], families=["deforming-abdomen-v0"],
    ...                     frames=4, points=60, solver="greedy", cache_dir=False)
    >>> sc[0].name, sc[0].split, sc[0].start.shape
    ('deforming-abdomen-v0/s200/k0', 'test', (6, 5))
    """
    check_choice(split, "split", SPLITS)
    allowed = SPLITS[split]
    seeds = list(allowed) if seeds is None else [int(s) for s in seeds]
    bad = [s for s in seeds if s not in allowed]
    if bad:
        raise InvalidParameterError(f"scene seeds {bad} are not in the {split} split "
                                    f"({allowed.start} to {allowed.stop - 1})")
    out = []
    for fam in families:
        for s in seeds:
            for k in range(int(per_scene)):
                start, goal, horizon = _solve(fam, s, k, split, solver=solver, frames=frames,
                                              points=points, n_cameras=n_cameras,
                                              cache_dir=cache_dir)
                out.append(Scenario(fam, s, k, split, start, goal, horizon, frames, points))
    return out
