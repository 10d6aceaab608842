"""Test-wide settings: CPU JAX, persistent compile cache, off-screen GL, the shared data folder."""

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("MESA_SHADER_CACHE_DISABLE", "true")
os.environ.setdefault("JAX_PLATFORMS", "cpu")
ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(ROOT / ".cache" / "jax"))

import signal  # noqa: E402

# A test run started in the background (`make test &`, nohup) inherits SIGINT ignored, and so would every
# command the interrupt tests start; Python's own handler (what a foreground run has) makes SIGINT arrive
# as KeyboardInterrupt here and, reset to the default on exec, in the children too.
signal.signal(signal.SIGINT, signal.default_int_handler)

import jax  # noqa: E402
import pytest  # noqa: E402

jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)

SHARED_DATA = ROOT.parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The licensed reference data beside the checkout; tests that need it skip when it is absent."""
    if not (SHARED_DATA / "motions").is_dir():
        pytest.skip("../shared/data is not present")
    return SHARED_DATA


@pytest.fixture(scope="session")
def layout_smoke_run(tmp_path_factory) -> Path:
    """One uninterrupted smoke layout run (in this process), the reference of the layout and Table 1 interrupt tests."""
    from inferact.cli import main
    from run_outputs import LAYOUT_SMOKE_ARGS

    out = tmp_path_factory.mktemp("layout_smoke") / "run"
    assert main([*LAYOUT_SMOKE_ARGS, "--out", str(out)]) == 0
    return out
