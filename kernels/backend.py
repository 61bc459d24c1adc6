"""Taichi backend choice: probe GPUs in a subprocess, then ``ti.init`` once.

``ti.init(arch=ti.gpu)`` (or ``ti.opengl``) can segfault on a machine without
a GPU, so a GPU backend is first tried in a child process that runs a tiny
kernel; only if that child reports the requested arch does this process
initialise it. ``auto`` takes the first working of cuda, vulkan, metal, else
cpu. The offline kernel cache is on, so a second process reuses compiled
kernels.
"""

from __future__ import annotations

import contextlib
import ctypes.util
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass

from ecotai.errors import ConfigError, EcotaiError

BACKENDS = ("auto", "cpu", "cuda", "vulkan", "metal")
PRECISIONS = ("f32", "f64")

_PROBE = (
    "import taichi as ti\n"
    "ti.init(arch=getattr(ti, {arch!r}), offline_cache=False, log_level=ti.ERROR)\n"
    "a = ti.ndarray(ti.f32, 4)\n"
    "@ti.kernel\n"
    "def k(x: ti.types.ndarray()):\n"
    "    for i in x:\n"
    "        x[i] = i * 2.0\n"
    "k(a)\n"
    "assert float(a.to_numpy()[3]) == 6.0\n"
    "print('ARCH', ti.lang.impl.current_cfg().arch.name)\n"
)

_probe_cache: dict[str, bool] = {}


@dataclass(frozen=True)
class BackendState:
    """The backend this process initialised."""

    name: str
    """Requested name (cpu, cuda, vulkan, metal) after resolving auto."""
    arch: str
    """Taichi's arch name (x64, arm64, cuda, vulkan, metal)."""
    precision: str
    """f32 or f64."""
    kernel_profiler: bool = False
    """Whether Taichi's kernel profiler is on (benchmarks only)."""

    @property
    def is_cpu(self) -> bool:
        """True on a CPU arch (NumPy arrays are passed to kernels without copies)."""
        return self.arch in ("x64", "arm64")


_state: BackendState | None = None


def import_taichi():
    """``import taichi`` with its banner on stderr, not stdout (``--json`` output stays clean)."""
    if "taichi" in sys.modules:
        return sys.modules["taichi"]
    with contextlib.redirect_stdout(sys.stderr):
        import taichi
    return taichi


def _plausible(arch: str) -> bool:
    """Cheap check before spending a subprocess on a probe."""
    if arch == "cuda":
        return shutil.which("nvidia-smi") is not None or os.path.exists("/dev/nvidia0")
    if arch == "vulkan":
        return ctypes.util.find_library("vulkan") is not None
    if arch == "metal":
        return sys.platform == "darwin"
    return True


def probe(arch: str, timeout_s: float = 120.0) -> bool:
    """Whether Taichi's ``arch`` works here, tested in a child process (cached)."""
    if arch in _probe_cache:
        return _probe_cache[arch]
    ok = False
    if _plausible(arch):
        try:
            out = subprocess.run([sys.executable, "-c", _PROBE.format(arch=arch)],
                                 capture_output=True, text=True, timeout=timeout_s)
            ok = out.returncode == 0 and f"ARCH {arch}" in out.stdout
        except (subprocess.TimeoutExpired, OSError):
            ok = False
    _probe_cache[arch] = ok
    return ok


def init_backend(name: str = "auto", precision: str = "f32", kernel_profiler: bool = False) -> str:
    """Initialise Taichi on backend ``name`` with float ``precision``; return the arch name.

    name: auto | cpu | cuda | vulkan | metal. A GPU backend that is not present
    raises ``EcotaiError`` (auto falls back to cpu). Calling again with the same
    settings is a no-op; other settings re-initialise Taichi (arrays made by the
    old runtime are dead, so the kernels make theirs per call). ``kernel_profiler``:
    Taichi's kernel profiler records each task's device time
    (``ti.profiler.get_kernel_profiler_total_time``), for benchmarks that split a
    solve into kernel time and the rest; it adds a sync per task, so leave it off
    when timing whole solves.
    """
    global _state
    if name not in BACKENDS:
        raise ConfigError("backend", "name", f"unknown backend {name!r}", " | ".join(BACKENDS))
    if precision not in PRECISIONS:
        raise ConfigError("backend", "precision", f"unknown precision {precision!r}", " | ".join(PRECISIONS))
    if name == "auto":
        chosen = next((a for a in ("cuda", "vulkan", "metal") if probe(a)), "cpu")
    elif name == "cpu":
        chosen = "cpu"
    else:
        if not probe(name):
            raise EcotaiError(f"backend: {name} requested but no working {name} device was found "
                              "(probed in a subprocess); use --backend cpu or auto")
        chosen = name
    if (_state is not None and _state.name == chosen and _state.precision == precision
            and _state.kernel_profiler == bool(kernel_profiler)):
        return _state.arch
    ti = import_taichi()
    with contextlib.redirect_stdout(sys.stderr):  # "[Taichi] Starting on arch=..."
        ti.init(arch=getattr(ti, chosen), default_fp=ti.f64 if precision == "f64" else ti.f32,
                default_ip=ti.i32, offline_cache=True, log_level=ti.WARN, debug=False,
                kernel_profiler=bool(kernel_profiler))
    arch = ti.lang.impl.current_cfg().arch.name
    if chosen != "cpu" and arch != chosen:  # pragma: no cover - probe said yes, init fell back
        raise EcotaiError(f"backend: {chosen} failed to initialise (Taichi chose {arch})")
    _state = BackendState(name=chosen, arch=arch, precision=precision, kernel_profiler=bool(kernel_profiler))
    return arch


def current() -> BackendState:
    """The initialised backend; initialises ``auto``/f32 on first use."""
    if _state is None:
        init_backend()
    assert _state is not None
    return _state


def dtype_of(state: BackendState):
    """NumPy float dtype of the backend's precision."""
    import numpy as np

    return np.float64 if state.precision == "f64" else np.float32
