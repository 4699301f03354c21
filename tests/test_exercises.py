"""Exercise mode: the skeleton of every chapter is importable, matches the real API, and fails clearly."""

from __future__ import annotations

import importlib.util
import inspect
import subprocess
import sys
from pathlib import Path

import pytest

from sutton.exercises import chapters, skeleton_source, write_skeleton

ROOT = Path(__file__).resolve().parent.parent


def _load(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_chapter_module_has_exercises():
    assert "dp" in chapters()


@pytest.mark.parametrize("chapter", chapters())
def test_skeleton_has_the_real_signatures_and_docstrings(chapter, tmp_path):
    """A student's functions must be callable exactly like the real ones, so the same tests apply."""
    real = importlib.import_module(f"sutton.{chapter}")
    skeleton = _load(write_skeleton(chapter, tmp_path))
    assert skeleton.CHAPTER == chapter
    for name in real.EXERCISES:
        mine, theirs = getattr(skeleton, name), getattr(real, name)
        assert str(inspect.signature(mine)) == str(inspect.signature(theirs))
        assert inspect.getdoc(mine) == inspect.getdoc(theirs)
    for name in real.__all__:
        assert hasattr(skeleton, name), f"the skeleton lacks {name}"


@pytest.mark.parametrize("chapter", chapters())
def test_untouched_skeleton_fails_the_tests_clearly(chapter, tmp_path):
    """Running a chapter's tests against the empty skeleton fails, and says NotImplementedError."""
    path = write_skeleton(chapter, tmp_path)
    run = subprocess.run(
        [sys.executable, "-m", "pytest", str(ROOT / "tests" / f"test_{chapter}.py"), "--impl", str(path),
         "-x", "-q", "-m", "not slow", "-p", "no:cacheprovider"],
        capture_output=True, text=True, cwd=ROOT, timeout=300,
    )
    assert run.returncode == 1, run.stdout[-2000:] + run.stderr[-2000:]
    assert "NotImplementedError" in run.stdout


def test_write_skeleton_never_overwrites(tmp_path):
    write_skeleton("dp", tmp_path)
    with pytest.raises(FileExistsError):
        write_skeleton("dp", tmp_path)


def test_unknown_chapter_is_refused():
    with pytest.raises(ValueError, match="choose one of"):
        skeleton_source("chapter99")
