"""Shared fixtures: one standalone EGL context for the session, GL error checks around each test,
renderers on that context, the shared datasets folder, and an Xvfb display for the window
tests."""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

from mspp.gpu.context import create_context
from mspp.renderer import Renderer

# The same hypothesis examples on every run (no test depends on chance); MSPP_HYPOTHESIS=random
# explores new ones locally.
settings.register_profile("mspp", derandomize=True, print_blob=True)
settings.register_profile("random", derandomize=False, print_blob=True)
settings.load_profile("random" if os.environ.get("MSPP_HYPOTHESIS") == "random" else "mspp")

DATASETS = Path(__file__).resolve().parents[1].parent / "shared" / "datasets"


@pytest.fixture(scope="session")
def ctx():
    """The session's standalone OpenGL context (EGL, llvmpipe here)."""
    c = create_context()
    yield c
    c.release()


@pytest.fixture
def gl(ctx):
    """The context, with ``GL_NO_ERROR`` asserted before and after the test."""
    assert ctx.error == "GL_NO_ERROR"
    yield ctx
    assert ctx.error == "GL_NO_ERROR"


@pytest.fixture
def make_renderer(gl):
    """Factory for renderers on the shared context; all are released after the test."""
    made: list[Renderer] = []

    def make(size=(64, 64), **kwargs) -> Renderer:
        r = Renderer(size=size, ctx=gl, **kwargs)
        made.append(r)
        return r

    yield make
    for r in made:
        r.release()


@pytest.fixture(scope="session")
def datasets() -> Path:
    """``../shared/datasets`` beside the checkout (tests that need it skip without it)."""
    if not DATASETS.is_dir():
        pytest.skip(f"shared datasets not found at {DATASETS}")
    return DATASETS


@pytest.fixture(scope="session")
def is_llvmpipe(ctx) -> bool:
    """Whether the context is Mesa's llvmpipe (tolerances below were measured on it)."""
    return "llvmpipe" in ctx.info["GL_RENDERER"]


@pytest.fixture
def rng():
    """A seeded generator: no test depends on chance."""
    return np.random.default_rng(20211)


@pytest.fixture(scope="session")
def headsq(datasets):
    """The headsq_quarter volume (int16, spacing 3.2 x 3.2 x 1.5)."""
    from mspp import load

    return load(datasets / "headsq_quarter.nrrd")


@pytest.fixture(scope="session")
def dicom_series(tmp_path_factory, headsq):
    """headsq_quarter written as a CT series (intercept -1024, shuffled file names)."""
    from .volume_writers import write_dicom_series

    folder = tmp_path_factory.mktemp("dicom") / "series"
    write_dicom_series(folder, np.asarray(headsq.data), spacing=headsq.spacing)
    return folder


@pytest.fixture(scope="session")
def xvfb():
    """Environment with ``DISPLAY`` set to a fresh Xvfb server, shared by the window tests
    (stopped at the end of the session)."""
    exe = shutil.which("Xvfb")
    if exe is None:
        pytest.skip("Xvfb not installed (Debian: apt-get install xvfb; ./do installs it)")
    n = next(n for n in range(90, 200) if not Path(f"/tmp/.X{n}-lock").exists())
    proc = subprocess.Popen(
        [exe, f":{n}", "-screen", "0", "1280x1024x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    socket = Path(f"/tmp/.X11-unix/X{n}")
    for _ in range(100):  # up to 10 s for the server to listen
        if socket.exists() or proc.poll() is not None:
            break
        time.sleep(0.1)
    if not socket.exists():
        proc.kill()
        pytest.skip(f"Xvfb :{n} did not start (exit status {proc.poll()})")
    yield {**os.environ, "DISPLAY": f":{n}"}
    proc.terminate()
    proc.wait(timeout=10)
