"""The lock (``requirements/dev.txt``, ``requirements/runtime.txt``) against
``pyproject.toml``: every dependency the project declares is locked, at a version its
range allows, with hashes, and the runtime lock is the dev lock without the dev extra.

The truth here is ``pyproject.toml`` itself, read with ``tomllib`` and ``packaging``
(the parser pip uses), not a list kept beside it.
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest
from packaging.markers import Marker
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
DEV_LOCK = ROOT / "requirements" / "dev.txt"
RUNTIME_LOCK = ROOT / "requirements" / "runtime.txt"
BUILD_IN = ROOT / "requirements" / "build.in"
# the Python versions the lock is resolved for (uv --universal --python-version 3.11):
# each supported minor version's marker environment is checked
PYTHONS = ("3.11.7", "3.12.1", "3.13.0")


@dataclass(frozen=True)
class Pin:
    name: str
    version: Version
    marker: Marker | None
    hashes: tuple[str, ...]


def read_lock(path: Path) -> list[Pin]:
    """The pins of a ``pip`` requirements file in ``uv pip compile`` form: ``name==v
    [; marker] \\`` then ``--hash=sha256:...`` continuation lines, ``#`` comments."""
    pins: list[Pin] = []
    text = path.read_text()
    # join the backslash continuations, one requirement a line
    for line in text.replace("\\\n", " ").splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        hashes = tuple(re.findall(r"--hash=sha256:([0-9a-f]{64})", line))
        spec = re.sub(r"--hash=\S+", "", line).strip()
        req = Requirement(spec)
        (specifier,) = tuple(req.specifier)
        assert specifier.operator == "==", f"{path.name}: {spec} is not an exact pin"
        pins.append(
            Pin(canonicalize_name(req.name), Version(specifier.version), req.marker, hashes)
        )
    return pins


def declared() -> list[tuple[str, Requirement]]:
    """Every requirement the project declares, with where: runtime, the dev extra, the
    build backend."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    out = [("dependencies", Requirement(r)) for r in project["project"]["dependencies"]]
    out += [("dev", Requirement(r)) for r in project["project"]["optional-dependencies"]["dev"]]
    out += [("build-system", Requirement(r)) for r in project["build-system"]["requires"]]
    for line in BUILD_IN.read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            out.append(("build.in", Requirement(line)))
    return out


def applies(pin: Pin, python: str) -> bool:
    """Whether ``pin``'s marker holds for CPython ``python`` on Linux."""
    env = {
        "python_full_version": python,
        "python_version": ".".join(python.split(".")[:2]),
        "sys_platform": "linux",
        "platform_system": "Linux",
        "platform_python_implementation": "CPython",
        "implementation_name": "cpython",
    }
    return pin.marker is None or pin.marker.evaluate(env)


def pinned_for(pins: list[Pin], name: str, python: str) -> Pin | None:
    """The pin of ``name`` that applies on ``python`` (the lock forks by version)."""
    hits = [p for p in pins if p.name == canonicalize_name(name) and applies(p, python)]
    assert len(hits) <= 1, f"{name}: {len(hits)} pins apply on Python {python}"
    return hits[0] if hits else None


def test_the_locks_parse_into_pins_with_hashes():
    for path in (DEV_LOCK, RUNTIME_LOCK):
        pins = read_lock(path)
        # something to check: the project has some 25 direct and 80 indirect dependencies
        assert len(pins) > 40, path
        for pin in pins:
            assert pin.hashes, f"{path.name}: {pin.name} has no hash"


@pytest.mark.parametrize("python", PYTHONS)
def test_every_declared_dependency_is_locked_within_its_range(python):
    pins = read_lock(DEV_LOCK)
    checked = 0
    for where, req in declared():
        pin = pinned_for(pins, req.name, python)
        assert pin is not None, f"{req} ({where}) is not in {DEV_LOCK.name} for Python {python}"
        assert req.specifier.contains(pin.version, prereleases=True), (
            f"{DEV_LOCK.name} pins {pin.name}=={pin.version}, outside {req} ({where})"
        )
        checked += 1
    assert checked >= 30  # the runtime, dev and build requirements all went through


@pytest.mark.parametrize("python", PYTHONS)
def test_the_runtime_lock_is_the_dev_lock_without_the_dev_extra(python):
    dev, runtime = read_lock(DEV_LOCK), read_lock(RUNTIME_LOCK)
    for where, req in declared():
        if where == "dev":
            continue
        pin = pinned_for(runtime, req.name, python)
        assert pin is not None, f"{req} ({where}) is not in {RUNTIME_LOCK.name}"
        assert req.specifier.contains(pin.version, prereleases=True)
    for pin in runtime:
        if not applies(pin, python):
            continue
        same = pinned_for(dev, pin.name, python)
        assert same is not None and same.version == pin.version, (
            f"{pin.name}: runtime {pin.version}, dev {same and same.version}"
        )
        assert set(pin.hashes) == set(same.hashes), pin.name


def test_a_version_outside_a_range_is_caught():
    """The range check can fail: a pin below ``numpy>=1.26`` is outside it."""
    assert not Requirement("numpy>=1.26").specifier.contains(Version("1.25.2"))
    fake = [Pin("numpy", Version("1.25.2"), None, ("0" * 64,))]
    pin = pinned_for(fake, "numpy", "3.11.7")
    assert pin is not None and pin.version == Version("1.25.2")
