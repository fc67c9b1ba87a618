import atexit
import os
import shutil
import tempfile

# Compile-light XLA for the tests (set before JAX creates its CPU client). The suite's time is
# XLA's compilation of the rollouts, not their running: LLVM's optimisation level 0 and XLA's
# classic elemental emitters instead of its fusion emitters compile a rollout about twice as
# fast (`python benchmarks/compile_options.py`, its "O0, classic emitters" row against XLA's
# defaults: a first jaxtrack.simulate of the paper run 4.7 s against 9.4 s, its warm run 126
# against 93 ms). Neither changes the arithmetic (no fast-math either way): the same tests, with the
# same tolerances, pass under both. A user's XLA_FLAGS is kept; JAXTRACK_TEST_XLA_OPTIMIZE=1
# runs the tests with XLA's defaults.
if "XLA_FLAGS" not in os.environ and os.environ.get("JAXTRACK_TEST_XLA_OPTIMIZE") != "1":
    os.environ["XLA_FLAGS"] = ("--xla_backend_optimization_level=0 "
                               "--xla_cpu_use_fusion_emitters=false")

import pytest  # noqa: E402

# JAX itself is imported in pytest_configure, by the processes that run tests: not by
# pytest-xdist's controller, which only schedules them (its import was ~2 s of the default
# run's serial start). Nothing imports JAX before that hook: the test modules are imported at
# collection, after it.
# The command line's persistent compilation cache stays off in the tests (and in the commands
# they start): nothing is written to the user's cache directory (tests/test_cache.py turns it
# on in a temporary one).
os.environ["JAXTRACK_NO_CACHE"] = "1"

# XLA's compilation is most of the suite's time (a rollout: ~6 s tracing, ~25 s compiling, under
# load), and many tests compile the same program under different jit keys: SolverSettings that
# differ only in guide_force_tol (static, not read by the exponential rollout), the same run
# from another wrapper or a subprocess. A persistent compilation cache, empty at the start of
# each session (so a run measures a clean clone) and removed after it, compiles each program
# once (measured under load: 32 s, then 4 s for the second and third tolerance). Subprocesses
# inherit it through the environment; a JAX_COMPILATION_CACHE_DIR the user set is kept. One per
# pytest process: JAX writes entries in place, so parallel workers must not share one.
# JAXTRACK_TEST_XLA_CACHE_OFF=1 runs without it: CI's slow step does, since a slow-tier run
# (61 tests, one process) crashed with a segmentation fault inside JAX's cache write
# (compilation_cache.put_executable_and_time, at test_sweep's stiff-members test, which
# passes alone with the cache); the cause is not isolated.
if os.environ.get("JAXTRACK_TEST_XLA_CACHE_OFF") == "1":
    pass
elif os.environ.get("PYTEST_XDIST_WORKER") and "JAXTRACK_TEST_XLA_CACHE" in os.environ:
    pass  # an xdist worker: the controller's cache, shared under JAX's file lock (below)
elif "JAXTRACK_TEST_XLA_CACHE" in os.environ or not os.environ.get("JAX_COMPILATION_CACHE_DIR"):
    _xla_cache = tempfile.mkdtemp(prefix="jaxtrack-test-xla-")
    atexit.register(shutil.rmtree, _xla_cache, ignore_errors=True)
    os.environ["JAX_COMPILATION_CACHE_DIR"] = os.environ["JAXTRACK_TEST_XLA_CACHE"] = _xla_cache


def _configure_jax() -> None:
    import jax

    # float64 for every test, whatever the import order (jaxtrack also enables it on first use)
    jax.config.update("jax_enable_x64", True)
    if os.environ.get("JAX_COMPILATION_CACHE_DIR") and \
            os.environ.get("JAXTRACK_TEST_XLA_CACHE_OFF") != "1":
        jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])
        # a size limit turns on JAX's file lock around every read and write of the cache (the
        # filelock package): processes sharing it never read a half-written entry
        jax.config.update("jax_compilation_cache_max_size", 8 * 2**30)


# The 60 m test track (10 m straight, 20 m cubic parabola, 30 m of R = 720 m with 90 mm cant)
# as a track file, for the command-line tests that take --track.
SHORT_TRACK_TOML = """
name = "short"
cant_base_m = 1.7196590348367657
smoothing_m = 2.0

[[segment]]
type = "straight"
length_m = 10.0

[[segment]]
type = "transition"
kind = "cubic_parabola"
length_m = 20.0

[[segment]]
type = "arc"
length_m = 30.0
radius_m = 720.0
cant_m = 0.090
direction = "left"
"""


@pytest.fixture
def short_track_file(tmp_path):
    """The 60 m test track written as ``tmp_path / "short.toml"``."""
    path = tmp_path / "short.toml"
    path.write_text(SHORT_TRACK_TOML)
    return path


# ------------------------------------------------------------------ a line per finished file
# Under pytest-xdist the terminal shows dots only. The controller learns each worker's test ids
# at collection and every report as it comes; when a file's last test has reported, it prints
# that file's line: its outcome counts and the seconds its tests took. Without xdist (-n 0)
# pytest's own per-file lines stand.
class _FileProgress:
    def __init__(self, config):
        self.config = config
        self.left = None  # file -> test ids not yet reported
        self.counts = {}
        self.seconds = {}

    @pytest.hookimpl(optionalhook=True)
    def pytest_xdist_node_collection_finished(self, node, ids):
        if self.left is None:
            self.left = {}
            for nodeid in ids:
                self.left.setdefault(nodeid.split("::")[0], set()).add(nodeid)

    def pytest_runtest_logreport(self, report):
        if self.left is None:
            return
        path = report.nodeid.split("::")[0]
        self.seconds[path] = self.seconds.get(path, 0.0) + report.duration
        counts = self.counts.setdefault(path, {})
        outcome = None
        if report.when == "call":
            outcome = report.outcome
            if hasattr(report, "wasxfail"):
                outcome = "xfailed" if report.skipped else "xpassed"
        elif report.failed:
            outcome = "error"
        elif report.skipped:
            outcome = "skipped"
        if outcome is not None:
            counts[outcome] = counts.get(outcome, 0) + 1
        if report.when != "teardown":
            return
        left = self.left.get(path)
        if left is None:
            return
        left.discard(report.nodeid)
        if not left:
            del self.left[path]
            tr = self.config.pluginmanager.get_plugin("terminalreporter")
            if tr is not None:
                what = ", ".join(f"{n} {k}" for k, n in sorted(counts.items()))
                if getattr(tr._tw, "width_of_current_line", 0):
                    tr.write("\n")
                node = getattr(getattr(report, "node", None), "gateway", None)
                where = f", {node.id}" if node is not None else ""
                tr.write_line(f"{path}: {what} ({self.seconds[path]:.1f} s{where})")


# The default run's heaviest files (seconds of test time in one xdist worker, measured in the
# default run at 21186fa, 2 cores): collected first, so that xdist's file-by-file scheduling
# (--dist loadfile, in collection order) does not start one of them last while the other
# worker idles (longest first); the other files keep their order.
HEAVY_FIRST = ("test_rollout.py", "test_tuning.py", "test_sweep.py", "test_rails.py",
               "test_riccati.py", "test_track.py", "test_active.py", "test_simulate.py")


def pytest_collection_modifyitems(session, config, items):
    rank = {name: i for i, name in enumerate(HEAVY_FIRST)}
    key = {id(it): (rank.get(it.path.name, len(HEAVY_FIRST)), k) for k, it in enumerate(items)}
    items.sort(key=lambda it: key[id(it)])


def pytest_configure(config):
    if config.pluginmanager.hasplugin("xdist") and getattr(config.option, "numprocesses", None) \
            and not hasattr(config, "workerinput"):
        # the xdist controller: it runs no test and needs no JAX
        config.pluginmanager.register(_FileProgress(config), "jaxtrack-file-progress")
    else:
        _configure_jax()

