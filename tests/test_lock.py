"""environment.lock agrees with what it is compiled from: pyproject.toml (core + every extra), requirements.in
and the Makefile's pinned tools. ``make lock`` regenerates it; these checks need no network."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest

packaging = pytest.importorskip("packaging")
from packaging.requirements import Requirement  # noqa: E402
from packaging.utils import canonicalize_name  # noqa: E402
from packaging.version import Version  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
# The lock's target (its header): CPython 3.11 on Linux x86_64.
TARGET = {"python_version": "3.11", "python_full_version": "3.11.0", "sys_platform": "linux"}
TARGET |= {"platform_system": "Linux", "platform_machine": "x86_64", "os_name": "posix"}
TARGET |= {"implementation_name": "cpython", "platform_python_implementation": "CPython"}


def lock_pins(text: str) -> dict[str, tuple[Version, list[str]]]:
    """canonical name -> (pinned version, its sha256 hashes) from a pip-compile file with --hash lines."""
    pins: dict[str, tuple[Version, list[str]]] = {}
    name = None
    for line in text.splitlines():
        if m := re.match(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s\\;]+)", line):
            name = canonicalize_name(m.group(1))
            assert name not in pins, f"{name} pinned twice"
            pins[name] = (Version(m.group(2)), [])
        elif m := re.match(r"^\s+--hash=sha256:([0-9a-f]+)\s*\\?$", line):
            assert name is not None, line
            pins[name][1].append(m.group(1))
        elif line.strip() and not line.lstrip().startswith("#"):
            raise AssertionError(f"unexpected lock line: {line!r}")
    return pins


@pytest.fixture(scope="module")
def pins() -> dict[str, tuple[Version, list[str]]]:
    return lock_pins((ROOT / "environment.lock").read_text())


def test_lock_parser_reads_pins_and_hashes() -> None:
    text = "# c\nFoo_Bar==1.2 \\\n    --hash=sha256:" + "a" * 64 + "\n    # via x\nbaz==2.0rc1 \\\n"
    text += "    --hash=sha256:" + "b" * 64 + "\n"
    assert lock_pins(text) == {"foo-bar": (Version("1.2"), ["a" * 64]), "baz": (Version("2.0rc1"), ["b" * 64])}


def test_every_pin_has_one_sha256(pins) -> None:
    assert len(pins) > 100
    bad = {n: h for n, (_, h) in pins.items() if len(h) != 1 or len(h[0]) != 64}
    assert not bad


def test_every_declared_dependency_is_pinned_within_its_range(pins) -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = list(project["dependencies"])
    for extra in ("dicom", "notebooks", "bench", "cluster", "wandb", "dev"):
        declared += project["optional-dependencies"][extra]
    declared += [ln for ln in (ROOT / "requirements.in").read_text().splitlines() if ln and ln[0] != "#"]
    problems = []
    for spec in declared:
        req = Requirement(spec)
        if req.marker is not None and not req.marker.evaluate(TARGET):
            continue
        pin = pins.get(canonicalize_name(req.name))
        if pin is None:
            problems.append(f"{req.name}: not in the lock")
        elif not req.specifier.contains(pin[0], prereleases=True):
            problems.append(f"{req.name}: lock has {pin[0]}, pyproject/requirements.in say {req.specifier}")
    assert not problems


def test_lock_pins_the_target_torch_and_the_makefile_tools(pins) -> None:
    assert pins["torch"][0] == Version("2.14.1") and pins["torchvision"][0] == Version("0.29.1")
    make = (ROOT / "Makefile").read_text()
    tools = dict(re.findall(r"^(PIP_VERSION|PIP_TOOLS_VERSION)\s*:=\s*(\S+)", make, re.M))
    assert pins["pip"][0] == Version(tools["PIP_VERSION"])
    assert pins["pip-tools"][0] == Version(tools["PIP_TOOLS_VERSION"])
