"""Shared fixtures: a small training config and a compile cache for in-process training runs.

The suite uses a persistent XLA compile cache of its own (a temporary directory, removed at exit),
holding every program however quick to compile, never the user's: ``MARITIME_JAX_COMPILE_CACHE``
points every in-process CLI call and every subprocess there, and the session turns it on for library
calls too, so a program compiled by one test (or an earlier ``pytest`` process of the same session) is
loaded, not recompiled, by the next.
"""

import atexit
import os
import shutil
import tempfile

import pytest

from maritime_jax import host  # does not import jax

# Every program the session compiles goes into its cache, however quick (JAX reads this at its import;
# CLI subprocesses inherit it): the suite compiles ~3000 programs, most of them small ones that other
# tests, the other worker and the subprocesses compile again.
os.environ.setdefault(host.MIN_CACHED_COMPILE_ENV, "0")

# pytest-xdist workers inherit the controller's environment: they share its cache directory, and
# only the process that made the directory removes it.
_SHARED = "MARITIME_JAX_TEST_SESSION_CACHE"
_CACHE = os.environ.get(_SHARED) if os.environ.get("PYTEST_XDIST_WORKER") else None
if not _CACHE:
    _CACHE = tempfile.mkdtemp(prefix="maritime-jax-test-cache-")
    os.environ[_SHARED] = _CACHE
    atexit.register(shutil.rmtree, _CACHE, ignore_errors=True)
os.environ[host.COMPILE_CACHE_ENV] = _CACHE
host.setup_compile_cache()

from maritime_jax.training import config as C
from maritime_jax.training import runs

# Files by their measured cost (``pytest --durations=0`` on the 2-core AMD EPYC VM), dearest first: with
# ``--dist loadfile --no-loadscope-reorder`` (test.sh) pytest-xdist hands them out in this order (longest
# first, so the two workers finish together); the rest follow in collection order.
DEAREST_FIRST = ("test_experiments.py", "test_reproduce_tasks.py", "test_sweep.py", "test_cli_train.py",
                 "test_td3.py", "test_disturbances.py", "test_vessels.py", "test_train.py", "test_reproduce_seeds.py",
                 "test_export.py", "test_selection.py", "test_distributed.py", "test_tasks.py",
                 "test_hardening.py", "test_sac.py", "test_target.py", "test_cli_property.py", "test_evaluate.py",
                 "test_env.py", "test_bench.py",
                 "test_presets.py", "test_dynamics.py", "test_tune.py", "test_gymnasium.py", "test_animate.py",
                 "test_tensorboard.py", "test_brax.py", "test_identify.py", "test_readers.py", "test_host.py")


def pytest_collection_modifyitems(items):
    rank = {name: i for i, name in enumerate(DEAREST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: a file keeps its order


SMALL = C.TrainConfig(episodes=20, pd_episodes=10, buffer_size=5000, batch_size=32)
"""The CLI tests' ``--episodes 20 --pd-episodes 10 --buffer-size 5000 --batch-size 32``."""



@pytest.fixture
def x64():
    """``jax_enable_x64`` on for one test (float64 gradient checks), restored after it."""
    import jax

    previous = jax.config.jax_enable_x64
    jax.config.update("jax_enable_x64", True)
    try:
        yield
    finally:
        jax.config.update("jax_enable_x64", previous)


def assert_one_line_error(rc, err, *fragments):
    """The CLI's bad-input contract: exit 2, one ``maritime-jax: error:`` line naming ``fragments``."""
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("maritime-jax: error: ") and "Traceback" not in err
    for f in fragments:
        assert f in lines[0], lines[0]


def run_cli(capsys, *argv):
    """``maritime_jax.cli.main(argv)`` in-process: ``(exit code, stdout, stderr)``."""
    from maritime_jax import cli

    rc = cli.main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


_COMPILED: dict = {}
_REAL_COMPILE_RUN = runs.compile_run


def cached_compile_run(config, hp):
    """``runs.compile_run``, reused across ``run_training`` calls of the same config.

    The compiled program depends on the config only (``chunk_episodes`` is read by the Python driver,
    not by ``make_train``), so a run with a cached program is the same run; this only saves the
    ~20-30 s XLA compile of each repeated call on a 2-core machine.
    """
    key = config.replace(chunk_episodes=1).to_json()
    if key not in _COMPILED:
        _COMPILED[key] = _REAL_COMPILE_RUN(config, hp)
    return _COMPILED[key]


@pytest.fixture
def compile_cache(monkeypatch):
    """Patch ``runs.compile_run`` with :func:`cached_compile_run` for one test."""
    monkeypatch.setattr(runs, "compile_run", cached_compile_run)
    return _COMPILED
