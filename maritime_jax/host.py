"""The host process: CPU devices, threads, XLA flags, the compile cache, ``jax.distributed``, machine info.

Everything here that changes JAX's setup must run before JAX's backend starts (the first computation,
``jax.devices()``, ...): the CLI calls :func:`configure` and :func:`setup_compile_cache` first thing.
Importing this module changes nothing, so library users keep their own JAX configuration.

- Threads: ``threads=n`` restricts the process to ``n`` of its CPU cores (affinity; XLA sizes its
  thread pools from it when the backend starts).
- CPU devices: XLA's CPU backend is one device by default, which can use several cores only by
  splitting each fusion into parallel tasks. Sweeps and ``bench sim`` shard over one host device per
  core instead (``jax_num_cpu_devices``).
- ``tune_cpu``: 512-bit vectors on AVX-512 CPUs (~12 % faster simulation here) and XLA's CPU
  parallel-task assigner off (with one device per core its fork/join only costs, up to 40 % at 4096
  ships), as ``bench sim`` measured them.

Nothing is changed once the backend has started, where the user already chose (the flag is in
``XLA_FLAGS``, or ``jax_compilation_cache_dir`` is set), or with ``MARITIME_JAX_NO_HOST_SETUP=1``
(the one opt-out of every host change but the compile cache, which has its own:
``MARITIME_JAX_COMPILE_CACHE``, see :func:`compile_cache_dir`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import os
import platform
import time
import sys

NO_SETUP_ENV = "MARITIME_JAX_NO_HOST_SETUP"
COMPILE_CACHE_ENV = "MARITIME_JAX_COMPILE_CACHE"
FORCE_DEVICES_FLAG = "--xla_force_host_platform_device_count"
VECTOR_WIDTH_FLAG = "--xla_cpu_prefer_vector_width"
DISABLE_PASSES_FLAG = "--xla_disable_hlo_passes"
MIN_CACHED_COMPILE_S = 0.2
"""Programs that compile faster than this are not written to the persistent cache (JAX's default is
1 s, which would leave ``train``'s ~0.5 s ``init`` program out; below 0.2 s a cache read saves little)."""
MIN_CACHED_COMPILE_ENV = "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"
"""JAX's own variable for that threshold: where it is set, :func:`setup_compile_cache` keeps its value."""
_OFF = ("0", "off", "false", "no", "none")


class HostError(ValueError):
    """A device request the host cannot meet (reported by the CLI as one line)."""


def backend_started() -> bool:
    """Whether JAX's backends (devices, thread pools) exist already.

    JAX has no public query for this: ``jax.devices()`` and ``jax.extend.backend.backends()`` start
    the backend themselves. This is the package's one private JAX call; if it moves in a later JAX
    the answer is "started", so nothing is reconfigured under a running backend.
    """
    try:
        from jax._src import xla_bridge

        return bool(xla_bridge.backends_are_initialized())
    except (ImportError, AttributeError):  # pragma: no cover - depends on the JAX version
        return True


def usable_cores() -> int:
    """CPU cores this process may run on (its affinity mask; ``os.cpu_count()`` where there is none)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def _cpu_has_avx512() -> bool:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("flags"):
                    return " avx512f " in f" {line.split(':', 1)[1].strip()} "
    except OSError:
        pass
    return False


def _cpu_busy_ticks() -> dict[int, int]:
    """Busy jiffies per CPU from ``/proc/stat`` (empty where it cannot be read)."""
    out = {}
    try:
        with open("/proc/stat") as f:
            for line in f:
                name, *vals = line.split()
                if name.startswith("cpu") and name[3:].isdigit():
                    v = [int(x) for x in vals]
                    out[int(name[3:])] = sum(v) - v[3] - (v[4] if len(v) > 4 else 0)  # minus idle, iowait
    except (OSError, ValueError, IndexError):
        return {}
    return out


def idlest_cores(cores, k: int, sample_s: float = 0.1, ticks=_cpu_busy_ticks) -> list[int]:
    """The ``k`` of ``cores`` that were least busy over the next ``sample_s`` seconds (Linux
    ``/proc/stat``; elsewhere the first ``k``), so that concurrent one-thread runs take different cores.
    ``ticks() -> {cpu: busy jiffies}`` is the sampler (replaceable for tests)."""
    cores = sorted(cores)
    before = ticks()
    if not before:
        return cores[:k]
    time.sleep(sample_s)
    after = ticks()
    busy = {c: after.get(c, 0) - before.get(c, 0) for c in cores}
    return sorted(sorted(cores, key=lambda c: (busy[c], c))[:k])


def configure(threads: int | None = None, cpu_devices: bool | int = False, tune_cpu: bool = False) -> dict:
    """Set up this process before JAX's backend starts (module docstring); returns what it changed.

    ``threads``: keep only ``threads`` CPU cores, the least busy ones (:func:`idlest_cores`). ``cpu_devices``: ``True`` for one CPU
    device per usable core, an int for that many, ``False`` to leave JAX's default. ``tune_cpu``:
    the ``bench sim`` XLA flags. The result has one key per change, None where nothing was changed:
    ``{"threads", "num_cpu_devices", "vector_width", "parallel_task_assigner"}``.
    """
    done = {"threads": None, "num_cpu_devices": None, "vector_width": None, "parallel_task_assigner": None}
    if os.environ.get(NO_SETUP_ENV) == "1" or backend_started():
        return done
    if threads is not None and hasattr(os, "sched_setaffinity"):
        cores = sorted(os.sched_getaffinity(0))
        if threads < len(cores):
            os.sched_setaffinity(0, set(idlest_cores(cores, threads)))
            done["threads"] = threads
    flags = os.environ.get("XLA_FLAGS", "")
    if tune_cpu:
        extra = []
        if VECTOR_WIDTH_FLAG not in flags and _cpu_has_avx512():
            extra.append(f"{VECTOR_WIDTH_FLAG}=512")
            done["vector_width"] = 512
        if DISABLE_PASSES_FLAG not in flags:
            extra.append(f"{DISABLE_PASSES_FLAG}=cpu-parallel-task-assigner")
            done["parallel_task_assigner"] = "disabled"
        if extra:
            os.environ["XLA_FLAGS"] = " ".join([flags, *extra]).strip()
    if cpu_devices is not False and FORCE_DEVICES_FLAG not in flags:
        import jax

        n = usable_cores() if cpu_devices is True else int(cpu_devices)
        if n > 1:
            jax.config.update("jax_num_cpu_devices", n)
            done["num_cpu_devices"] = n
    return done


def select_devices(n: int | None = None) -> list:
    """The first ``n`` devices of every process (all of ``jax.devices()`` when None); ``HostError`` if fewer."""
    import jax

    devs = jax.devices()
    if n is None:
        return list(devs)
    out = []
    for p in range(jax.process_count()):
        local = [d for d in devs if d.process_index == p]
        if n > len(local):
            raise HostError(f"--devices {n}: only {len(local)} device(s) available ({devs[0].platform}); "
                            "on CPU the device count is fixed when JAX starts (XLA_FLAGS)")
        out += local[:n]
    return out


def initialize_distributed(flag: bool = False, num_processes: int | None = None,
                           process_id: int | None = None) -> bool:
    """``jax.distributed.initialize()`` when ``flag`` or ``JAX_COORDINATOR_ADDRESS`` is set.

    JAX reads the coordinator from ``JAX_COORDINATOR_ADDRESS`` and detects the process count and id
    on SLURM, Open MPI, MPICH, Kubernetes and TPU pods; ``num_processes``/``process_id`` give them by
    hand. On CPU, cross-process gathers use JAX's gloo collectives (``jax_cpu_collectives_implementation``,
    set here unless already chosen).
    """
    if not (flag or os.environ.get("JAX_COORDINATOR_ADDRESS")):
        return False
    import jax

    if jax.config.jax_cpu_collectives_implementation is None:
        jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(num_processes=num_processes, process_id=process_id)
    return True


# ----------------------------------------------------------------------------- persistent compile cache


def compile_cache_dir() -> str | None:
    """Where the CLI keeps JAX's persistent compilation cache; None when it is turned off.

    ``MARITIME_JAX_COMPILE_CACHE``: ``0``/``off``/``false``/``no`` turns it off, any other value is
    the directory; unset, it is ``$XDG_CACHE_HOME/maritime-jax/xla`` (``~/.cache/maritime-jax/xla``).
    """
    value = os.environ.get(COMPILE_CACHE_ENV, "").strip()
    if value.lower() in _OFF:
        return None
    if value:
        return os.path.abspath(os.path.expanduser(value))
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "maritime-jax", "xla")


def setup_compile_cache(enabled: bool = True) -> str | None:
    """Turn on JAX's persistent compilation cache in :func:`compile_cache_dir`; returns the directory.

    A second run of the same program then loads the compiled executable instead of compiling it.
    Entries are keyed by a hash of the program, the compile options, the backend and the JAX
    version, so runs of other configs or versions never share one. JAX writes an entry with a plain
    (non-atomic) write, but a process that reads a half-written entry fails to decompress it, which
    JAX catches: it warns and compiles; two writers write the same bytes. A directory the user set
    (``JAX_COMPILATION_CACHE_DIR``) is kept, and so is a threshold set by :data:`MIN_CACHED_COMPILE_ENV`
    (:func:`cached_compile_min_s`); ``enabled=False`` (or the variable set to ``0``) turns
    the cache off altogether. Takes effect only before the process's first compilation. There is no
    eviction (JAX's needs the ``filelock`` package): delete the directory to reclaim the space.
    """
    import jax

    directory = compile_cache_dir() if enabled else None
    if directory is None:  # off: JAX then does not even compute cache keys
        jax.config.update("jax_enable_compilation_cache", False)
        return None
    if jax.config.jax_compilation_cache_dir:
        return jax.config.jax_compilation_cache_dir
    try:
        os.makedirs(directory, exist_ok=True)
    except OSError as e:
        print(f"maritime-jax: warning: compile cache off, cannot create {directory}: {e.strerror or e}",
              file=sys.stderr)
        return None
    jax.config.update("jax_compilation_cache_dir", directory)
    threshold = cached_compile_min_s()
    if threshold is not None:
        jax.config.update("jax_persistent_cache_min_compile_time_secs", threshold)
    return directory


def cached_compile_min_s() -> float | None:
    """The compile time below which :func:`setup_compile_cache` leaves a program out of the cache:
    :data:`MIN_CACHED_COMPILE_S`, or None where :data:`MIN_CACHED_COMPILE_ENV` is set (JAX read it)."""
    return None if MIN_CACHED_COMPILE_ENV in os.environ else MIN_CACHED_COMPILE_S


@dataclasses.dataclass
class CacheEvents:
    """Persistent-cache events counted by :func:`count_cache_events`: compilations that asked the
    cache (``requests``), found their executable there (``hits``) and wrote one (``writes``)."""

    requests: int = 0
    hits: int = 0
    writes: int = 0

    def record(self) -> dict:
        """``{"requests", "hits", "writes", "hit"}``; ``hit``: every request was served from the cache."""
        return {**dataclasses.asdict(self), "hit": self.requests > 0 and self.hits == self.requests}


_EVENTS = {"/jax/compilation_cache/compile_requests_use_cache": "requests",
           "/jax/compilation_cache/cache_hits": "hits", "/jax/compilation_cache/cache_misses": "writes"}


@contextlib.contextmanager
def count_cache_events():
    """Count the persistent-cache events of the compilations in the block (``jax.monitoring``)."""
    import jax

    events = CacheEvents()

    def listener(event: str, **kwargs) -> None:
        name = _EVENTS.get(event)
        if name:
            setattr(events, name, getattr(events, name) + 1)

    jax.monitoring.register_event_listener(listener)
    try:
        yield events
    finally:
        jax.monitoring.unregister_event_listener(listener)


# ----------------------------------------------------------------------------- machine info


def load_average() -> list[float] | None:
    """The 1, 5 and 15 minute load averages (None where the OS has none)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except (OSError, AttributeError):
        return None


def machine_info() -> dict:
    """What a timing or a result was measured on: OS, CPU, cores, JAX devices, flags, load, date."""
    import jax

    devices = jax.devices()
    return {
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "os": platform.platform(),
        "machine": platform.machine(),
        "processor": platform.processor() or None,
        "python": sys.version.split()[0],
        "jax": jax.__version__,
        "cpu_count": os.cpu_count(),
        "cpu_affinity": usable_cores(),
        "device_platform": devices[0].platform,
        "devices": [str(d) for d in devices],
        "device_count": len(devices),
        "process_count": jax.process_count(),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "compile_cache_dir": jax.config.jax_compilation_cache_dir or None,
        "load_average": load_average(),
    }
