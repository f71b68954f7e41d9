"""The maneuver library of a vehicle and actuator set: its trims at a cruise rpm and the
maneuvers between them, solved once and reused everywhere by symmetry.

Trims (:func:`models.trims.solve_trim`), at the cruise rpm:

- ``straight``: the level straight run;
- ``port`` and ``starboard``: steady level turns at ``turn_fraction`` of the fastest
  turn to that side whose commands keep the control margin (the envelope,
  :func:`models.trims.envelope`), so that the feedback keeps authority in the turn too;
- ``gentle port`` and ``gentle starboard``: the same at ``gentle_turn_fraction``.  Why
  two: a turn block (into the turn, the turn, back) turns at least as far as its two
  maneuvers do, about the turn rate times the maneuver's duration (37 deg at 6 deg/s
  and 6 s); a gentle turn's block turns some 12 deg, so that a lane change of 15 m
  over 60 m needs no loop;
- ``climb`` and ``dive``: straight climbs and dives at ``depth_rate_fraction`` of the
  steepest within the margin (absent where the set has no stern planes or none fits).

Maneuvers (:mod:`.maneuver`): straight to each other trim and back, each solved by the
OCP once.  A library is kept in memory (the last few) and on disk (``cache_dir``, an
``.npz`` a maneuver, keyed by a digest of the dynamics' numbers and the library's
options), and built when first asked for: at the REMUS 100's cruise, 4 to 8 OCP solves
of a 5 s maneuver, about 1 to 8 s each on 2 cores (docs/remus100.md).
"""

from __future__ import annotations

import hashlib
import math
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from models.errors import ModelError
from models.lru import LRU
from models.plant import Plant
from models.trajectory import Trajectory
from models.trims import TrimSolution, envelope, solve_trim
from planning.maneuvers.maneuver import Maneuver, ManeuverSpec, solve_maneuver
from planning.maneuvers.poses import PlanarPose

LIBRARY_FORMAT = 3  # bump when what is stored changes: old files are then ignored
_MEMORY_SIZE = 8
_MEMORY: LRU[str, ManeuverLibrary] = LRU(_MEMORY_SIZE)


# No library for this vehicle and cruise: ``field`` names the request's entry,
# ``reason`` why (no trim at the cruise rpm, no turn within the margin); the one
# field-error type, models.errors.
LibraryError = ModelError


@dataclass(frozen=True)
class LibraryOptions:
    """``cruise_rpm``: the propeller speed of every trim (rpm); ``control_margin``: the
    share of each bound the trims and maneuvers leave to the feedback;
    ``turn_fraction`` and ``depth_rate_fraction``: of the fastest turn and the steepest
    climb or dive within that margin (the depth rate at most ``max_depth_rate_mps``);
    ``maneuver_s`` the duration of each turn's maneuvers and ``depth_maneuver_s`` of
    each climb's and dive's (s; into a 0.25 m/s climb no maneuver of 6 or 10 s was
    feasible under the margin, into a 0.15 m/s one in 10 s, not in 6: the stern planes
    hold the straight run at -13.2 deg of their 18); ``intervals_per_s`` their
    collocation intervals per second (a straight-to-dive maneuver of 10 s on 30
    intervals flew open loop 0.10 m off its path, on 50 it flies 1e-5 m off)."""

    cruise_rpm: float = 1250.0
    control_margin: float = 0.1
    turn_fraction: float = 0.6
    gentle_turn_fraction: float = 0.2
    depth_rate_fraction: float = 0.6
    max_depth_rate_mps: float = 0.15
    maneuver_s: float = 6.0
    depth_maneuver_s: float = 10.0
    intervals_per_s: float = 5.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.cruise_rpm) and self.cruise_rpm > 0):
            raise LibraryError("cruise_rpm", "must be a positive finite number")
        if not 0.0 <= self.control_margin < 1.0:
            raise LibraryError("control_margin", "must be in [0, 1)")
        for name in ("turn_fraction", "gentle_turn_fraction", "depth_rate_fraction"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise LibraryError(name, "must be in (0, 1]")
        for name in ("maneuver_s", "depth_maneuver_s", "max_depth_rate_mps", "intervals_per_s"):
            if not getattr(self, name) > 0:
                raise LibraryError(name, "must be > 0")


@dataclass
class ManeuverLibrary:
    """The trims by name and the maneuvers by ``(from, to)``; ``build_s`` what building
    (or loading) it cost, ``loaded`` how many maneuvers came from disk."""

    options: LibraryOptions
    trims: dict[str, TrimSolution]
    maneuvers: dict[tuple[str, str], Maneuver]
    build_s: float = 0.0
    loaded: int = 0
    notes: list[str] = field(default_factory=list)
    _velocities: dict[str, np.ndarray] = field(default_factory=dict, repr=False)

    def velocity_ned_mps(self, trim: str) -> np.ndarray:
        """Trim ``trim``'s velocity at heading 0 (m/s, NED), computed once."""
        known = self._velocities.get(trim)
        if known is None:
            known = np.asarray(self.trims[trim].velocity_ned_mps, dtype=float)
            self._velocities[trim] = known
        return known

    def maneuver(self, start: str, end: str) -> Maneuver:
        return self.maneuvers[(start, end)]

    def has(self, trim: str) -> bool:
        """Whether ``trim`` can be flown from the straight run and back (both maneuvers
        solved)."""
        if trim == "straight":
            return True
        return ("straight", trim) in self.maneuvers and (trim, "straight") in self.maneuvers


def _fits(trim: TrimSolution, margin: float) -> bool:
    return trim.status == "trimmed" and trim.least_margin_fraction >= margin - 1e-9


def library_trims(
    plant: Plant, options: LibraryOptions
) -> tuple[dict[str, TrimSolution], list[str]]:
    """The library's trims (:mod:`.library`), and notes on those left out."""
    model = plant.dynamics
    rpm = options.cruise_rpm
    actuators = plant.actuators
    propellers = getattr(actuators, "propellers", ())
    if not propellers:
        raise LibraryError("actuators", "a plan of trims needs a propeller")
    usable = (1.0 - options.control_margin) * propellers[0].max_rpm
    if rpm > usable * (1 + 1e-12):
        raise LibraryError(
            "cruise_rpm",
            f"{rpm:g} rpm is beyond the {usable:g} rpm a plan may use (the propeller's "
            f"{propellers[0].max_rpm:g} rpm less the control margin "
            f"{options.control_margin:g} kept for the feedback)",
        )
    straight = solve_trim(model, rpm)
    if straight.status != "trimmed":
        raise LibraryError("cruise_rpm", f"no level straight run: {straight.reason}")
    if math.isfinite(straight.radius_m):  # a jammed rudder: its trim is a turn
        raise LibraryError(
            "actuators",
            f"no level straight run at {rpm:g} rpm: the jammed rudder holds the vehicle in a "
            f"turn of {straight.radius_m:.3g} m radius (POST /v1/replans plans with the "
            "turns that remain)",
        )
    if not _fits(straight, options.control_margin):
        worst = min((m for m in straight.margins if not m.given), key=lambda m: m.fraction)
        raise LibraryError(
            "cruise_rpm",
            f"the straight run at {rpm:g} rpm needs {worst.name} at {worst.value:.4g} "
            f"{worst.unit}, beyond the {100 * (1 - options.control_margin):.0f} % of its "
            f"bound {worst.bound:.4g} {worst.unit} a plan may use",
        )
    trims = {"straight": straight}
    notes: list[str] = []
    (point,) = envelope(model, [rpm], control_margin=options.control_margin)
    for side in ("port", "starboard"):
        fastest = getattr(point, side)
        if fastest is None:
            notes.append(f"no {side} turn within the margin at {rpm:g} rpm")
            continue
        for name, fraction in (
            (side, options.turn_fraction),
            (f"gentle {side}", options.gentle_turn_fraction),
        ):
            rate = fraction * fastest.turn_rate_rad_s
            turn = solve_trim(model, rpm, turn_rate_rad_s=rate)
            if _fits(turn, options.control_margin):
                trims[name] = turn
            else:
                notes.append(f"the {name} turn at {math.degrees(rate):.3g} deg/s: {turn.reason}")
    for name, steepest, sign in (("dive", point.dive, 1.0), ("climb", point.climb, -1.0)):
        if steepest is None:
            notes.append(f"no {name} within the margin at {rpm:g} rpm")
            continue
        rate = sign * min(
            options.depth_rate_fraction * abs(steepest.depth_rate_mps), options.max_depth_rate_mps
        )
        trim = solve_trim(model, rpm, depth_rate_mps=rate)
        if _fits(trim, options.control_margin):
            trims[name] = trim
        else:
            notes.append(f"the {name} at {rate:.3g} m/s: {trim.reason}")
    if "port" not in trims and "starboard" not in trims:
        raise LibraryError(
            "actuators",
            f"no steady turn within the control margin at {rpm:g} rpm: " + "; ".join(notes),
        )
    return trims, notes


def library_key(plant: Plant, options: LibraryOptions) -> str:
    """A digest of everything a library depends on: the dynamics' numbers and the
    options (the code's format too)."""
    digest = hashlib.sha256()
    digest.update(plant.dynamics.content_key)
    digest.update(repr((LIBRARY_FORMAT, options)).encode())
    return digest.hexdigest()[:32]


def default_cache_dir() -> Path:
    """``AUVPLAN_MANEUVER_CACHE_DIR``, else ``~/.cache/auvplan/maneuvers``."""
    configured = os.environ.get("AUVPLAN_MANEUVER_CACHE_DIR")
    if configured:
        return Path(configured)
    return Path.home() / ".cache" / "auvplan" / "maneuvers"


def _save(path: Path, maneuver: Maneuver) -> None:
    """One maneuver as an ``.npz`` (written to a temporary name, then renamed, so that
    a reader never sees half a file)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    d = maneuver.displacement
    tmp = path.with_suffix(f".{os.getpid()}.{threading.get_ident()}.tmp.npz")
    np.savez(
        tmp,
        t_s=maneuver.trajectory.t_s,
        position=maneuver.trajectory.position,
        quaternion=maneuver.trajectory.quaternion,
        velocity=maneuver.trajectory.velocity,
        controls=maneuver.trajectory.controls,
        displacement=np.array([d.north_m, d.east_m, d.down_m, d.heading_rad]),
        numbers=np.array(
            [maneuver.objective, maneuver.iterations, maneuver.solve_time_s, maneuver.end_error]
        ),
        status=np.array(maneuver.status),
    )
    os.replace(tmp, path)


def _load(path: Path, name: str, start: TrimSolution, end: TrimSolution) -> Maneuver | None:
    """The maneuver stored at ``path``, or ``None`` when there is none or it does not
    read (a file of another format, a partial write): it is then solved again."""
    try:
        with np.load(path, allow_pickle=False) as data:
            trajectory = Trajectory(
                t_s=data["t_s"],
                position=data["position"],
                quaternion=data["quaternion"],
                velocity=data["velocity"],
                controls=data["controls"],
            )
            n, e, dd, h = (float(v) for v in data["displacement"])
            objective, iterations, solve_s, end_error = (float(v) for v in data["numbers"])
            status = str(data["status"])
    except (OSError, KeyError, ValueError):
        return None
    return Maneuver(
        name,
        start,
        end,
        trajectory,
        PlanarPose(n, e, dd, h),
        status,
        objective,
        int(iterations),
        solve_s,
        end_error,
    )


def _specs(
    trims: dict[str, TrimSolution], options: LibraryOptions
) -> list[tuple[tuple[str, str], ManeuverSpec]]:
    """Straight to every other trim and back, by ``(from, to)``; the climb and dive
    maneuvers end at their own depth (not level)."""
    straight = trims["straight"]
    specs = []
    for name, trim in trims.items():
        if name == "straight":
            continue
        level = name not in ("climb", "dive")
        duration = options.maneuver_s if level else options.depth_maneuver_s
        for a, b, key in (
            (straight, trim, ("straight", name)),
            (trim, straight, (name, "straight")),
        ):
            label = f"{key[0]} to {key[1]}"
            specs.append(
                (
                    key,
                    ManeuverSpec(
                        label,
                        a,
                        b,
                        duration,
                        options.control_margin,
                        max(4, math.ceil(options.intervals_per_s * duration - 1e-9)),
                        level=level,
                    ),
                )
            )
    return specs


def maneuver_library(
    plant: Plant, options: LibraryOptions | None = None, cache_dir: Path | None = None
) -> ManeuverLibrary:
    """The library of ``plant`` (still water) for ``options``: from memory, else from
    ``cache_dir`` (:func:`default_cache_dir`), else solved and stored.  A maneuver the OCP
    did not solve is left out, with a note (its trim is then not used)."""
    options = options or LibraryOptions()
    still = plant.with_current(np.zeros(3)) if plant.has_current else plant
    key = library_key(still, options)
    cached = _MEMORY.get(key)
    if cached is not None:
        return cached
    t0 = time.perf_counter()
    trims, notes = library_trims(still, options)
    folder = (cache_dir or default_cache_dir()) / key
    maneuvers: dict[tuple[str, str], Maneuver] = {}
    loaded = 0
    for (start_name, end_name), spec in _specs(trims, options):
        path = folder / f"{spec.name.replace(' ', '_')}.npz"
        maneuver = _load(path, spec.name, spec.start, spec.end)
        if maneuver is None:
            maneuver = solve_maneuver(still, spec)
            try:  # an unsolved one too: it is not tried again on the next build
                _save(path, maneuver)
            except OSError as error:  # a read-only cache: the library still serves
                notes.append(f"maneuver {spec.name} not stored: {error}")
        else:
            loaded += 1
        if maneuver.solved:
            maneuvers[(start_name, end_name)] = maneuver
        else:
            notes.append(f"maneuver {spec.name}: the OCP ended {maneuver.status}")
    library = ManeuverLibrary(options, trims, maneuvers, time.perf_counter() - t0, loaded, notes)
    _MEMORY.put(key, library)
    return library


__all__ = [
    "LibraryError",
    "LibraryOptions",
    "ManeuverLibrary",
    "default_cache_dir",
    "library_key",
    "library_trims",
    "maneuver_library",
]
