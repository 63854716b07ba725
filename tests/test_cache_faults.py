"""A damaged compile cache costs a recompile or the CasADi VM, never the process.

Loading a truncated library maps pages beyond its end and dies with SIGBUS, so each damaged
library is loaded in a fresh subprocess and the test observes how that process ends.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import models

ROOT = Path(__file__).resolve().parents[1]

#: Compiles planar_2r's gravity with the cache given as argv[1]; prints "compiled, g(q)".
_CHILD = """
import sys, warnings
warnings.simplefilter("always")
import models
if len(sys.argv) > 2:  # a compiler that fails from now on
    from models import codegen

    def broken(*_a, **_k):
        raise codegen.CompilerUnavailable("the compiler broke")

    codegen._compile = broken
dyn = models.derive(models.planar_2r()).compile(["gravity"], cache_dir=sys.argv[1])
print(dyn.compiled, *dyn.gravity([0.1, 0.2]).tolist())
"""


def _child(cache: Path, *, compiler_broken: bool = False) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-c", _CHILD, str(cache), *(["broken"] if compiler_broken else [])],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )


def _expected() -> list[float]:
    return models.derive(models.planar_2r()).gravity([0.1, 0.2]).tolist()


@pytest.fixture
def cached(tmp_path):
    """A cache holding planar_2r's compiled gravity, and that library's path."""
    d = tmp_path / "robot-ocp"
    models.derive(models.planar_2r()).compile(["gravity"], cache_dir=d)
    (so,) = d.glob("*.so")
    return d, so


def _damage(so: Path, how: str, tmp_path: Path) -> None:
    """Damage the cached library as a new file renamed over it: this process has the
    library mapped (the fixture compiled it), and truncating a mapped file in place would
    kill this process with SIGBUS, not the child under test."""
    bad = so.with_name(so.name + ".damaged")
    if how == "truncated":
        data = so.read_bytes()
        bad.write_bytes(data[: len(data) // 2])
    elif how == "empty":
        bad.write_bytes(b"")
    elif how == "replaced":  # a valid library of other functions, under this name
        other = tmp_path / "other"
        models.derive(models.planar_2r()).compile(["mass_matrix"], cache_dir=other)
        (lib,) = other.glob("*.so")
        shutil.copyfile(lib, bad)
    os.chmod(bad, 0o700)
    os.replace(bad, so)


@pytest.mark.parametrize("how", ["truncated", "empty", "replaced"])
def test_damaged_library_is_recompiled_with_one_warning(cached, tmp_path, how):
    d, so = cached
    _damage(so, how, tmp_path)
    r = _child(d)
    assert r.returncode == 0, (r.returncode, r.stderr[-2000:])
    out = r.stdout.split()
    assert out[0] == "True"
    np.testing.assert_allclose([float(x) for x in out[1:]], _expected(), rtol=1e-12)
    warned = [ln for ln in r.stderr.splitlines() if "Warning:" in ln]
    assert len(warned) == 1 and "recompiled" in warned[0] and so.name in warned[0], r.stderr
    again = _child(d)  # repaired: the next run loads it silently
    assert again.returncode == 0 and "Warning" not in again.stderr, again.stderr
    assert again.stdout.split()[0] == "True"


def test_damaged_library_that_cannot_be_rebuilt_falls_back_to_the_vm(cached, tmp_path):
    d, so = cached
    _damage(so, "truncated", tmp_path)
    r = _child(d, compiler_broken=True)
    assert r.returncode == 0, (r.returncode, r.stderr[-2000:])
    out = r.stdout.split()
    assert out[0] == "False"
    np.testing.assert_allclose([float(x) for x in out[1:]], _expected(), rtol=1e-12)
    warned = [ln for ln in r.stderr.splitlines() if "Warning:" in ln]
    assert len(warned) == 1 and "CasADi VM" in warned[0] and so.name in warned[0], r.stderr
    assert "the compiler broke" in warned[0]


def test_cache_home_that_is_a_file_falls_back_to_the_vm(tmp_path, monkeypatch):
    home = tmp_path / "xdg"
    home.write_text("not a directory")
    monkeypatch.setenv("XDG_CACHE_HOME", str(home))
    dyn = models.derive(models.planar_2r())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        dyn.compile(["gravity"])
    assert len(caught) == 1, [str(w.message) for w in caught]
    assert "CasADi VM" in str(caught[0].message) and str(home) in str(caught[0].message)
    assert not dyn.compiled
    np.testing.assert_allclose(dyn.gravity([0.1, 0.2]), _expected())
