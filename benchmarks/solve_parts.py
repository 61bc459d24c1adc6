"""Where a Taichi short-term solve's time goes: host parts, kernel launches, the rest.

On ``benchmarks/mpc_solve.py``'s captured route19 problems (``$ECOTAI_CACHE/mpc_problems``,
captured on first use), each host part of ``ecotai.kernels.shortterm.solve_shortterm`` is timed
on its own (the same calls, in the same order): validation, used profiles, the sweep tables,
the gap mask, the reach set, allocating J and the policy, the pass that turns the kernels'
sentinel into +inf; then the whole solve, full and from the start. A probe times the Python
side of a Taichi launch: a kernel that does nothing, with 9 ndarray and 20 scalar arguments
(the slab kernel's signature) and with one ndarray and one scalar, and with its loop
serialized (the difference is the parallel loop's dispatch). A second process, with Taichi's
kernel profiler on, sums each solve's kernel task times (``kernel_ms``: the sweep's compute,
without the launches' Python side and dispatch), full and from the start; the profiler syncs
per task, so those solves are not the timed ones. Medians in ms (launches in µs); ratios only
within one run.

    python benchmarks/solve_parts.py --json
"""


import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from mpc_capture import capture, capture_dir, load_problems  # noqa: E402


def launch_probe(ti, repeats: int = 2000) -> dict:
    """µs per launch of empty kernels with the slab kernel's argument count, with one ndarray, and
    with one ndarray and the loop serialized."""
    nd = ti.types.ndarray

    @ti.kernel
    def wide(a: nd(ndim=2), b: nd(ndim=2), c: nd(ndim=4), d: nd(ndim=4), e: nd(ndim=3), f: nd(ndim=4),
             g: nd(ndim=2), h: nd(ndim=3), w: nd(ndim=2), x1: ti.i32, x2: ti.i32, x3: ti.i32, x4: ti.i32,
             x5: ti.i32, x6: ti.i32, x7: ti.i32, x8: ti.i32, y1: float, y2: float, x9: ti.i32, x10: ti.i32,
             y3: float, x11: ti.i32, x12: ti.i32, y4: float, x13: ti.i32, x14: ti.i32, x15: ti.i32,
             x16: ti.i32):
        for i in range(x10):
            a[0, i] = 1.0

    @ti.kernel
    def narrow(a: nd(ndim=2), n: ti.i32):
        for i in range(n):
            a[0, i] = 1.0

    @ti.kernel
    def serial(a: nd(ndim=2), n: ti.i32):
        ti.loop_config(serialize=True)
        for i in range(n):
            a[0, i] = 1.0

    f2, i2 = np.zeros((4, 4), np.float32), np.zeros((4, 4), np.int32)
    f4, i4, f3, i3 = (np.zeros((2,) * r, t) for r, t in ((4, np.float32), (4, np.int32), (3, np.float32),
                                                         (3, np.int32)))
    wargs = (f2, i2, f4, i4, f3, i4, i2, i3, i2, 1, 2, 3, 4, 5, 6, 7, 8, 1.0, 2.0, 0, 0, 1.0, 1, 1, 1.0,
             1, 1, 0, 0)
    out = {}
    for name, kern, args in (("launch_us_9_ndarrays_20_scalars", wide, wargs),
                             ("launch_us_1_ndarray", narrow, (f2, 0)),
                             ("launch_us_1_ndarray_serial", serial, (f2, 0))):
        for _ in range(20):
            kern(*args)
        ti.sync()
        t0 = time.perf_counter()
        for _ in range(repeats):
            kern(*args)
        ti.sync()
        out[name] = round((time.perf_counter() - t0) / repeats * 1e6, 1)
    return out




def kernel_times(probs) -> dict:
    """Median per problem of the summed kernel-task times [ms] (Taichi's kernel profiler), full
    and from the start; the first two problems are solved once before, to compile."""
    from ecotai.kernels import init_backend, solve_shortterm
    from ecotai.kernels.backend import import_taichi

    ti = import_taichi()
    init_backend("cpu", "f32", kernel_profiler=True)
    for p, i0, s0, _ in probs[:2]:
        solve_shortterm(p, start=(float(p.v_grid[i0]), s0, 0.0))
        solve_shortterm(p)
    out: dict[str, list[float]] = {"full": [], "reach": []}
    for p, i0, s0, _ in probs:
        for mode in ("full", "reach"):
            ti.profiler.clear_kernel_profiler_info()
            solve_shortterm(p, start=(float(p.v_grid[i0]), s0, 0.0) if mode == "reach" else None)
            out[mode].append(ti.profiler.get_kernel_profiler_total_time() * 1e3)
    return {k: round(statistics.median(v), 2) for k, v in out.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--count", type=int, default=50, help="captured problems")
    ap.add_argument("--kernel-profile", action="store_true",
                    help="(internal) print only the kernel-profiler medians, in a process of their own")
    a = ap.parse_args(argv)
    import os
    import subprocess

    from ecotai.kernels import init_backend, solve_shortterm
    from ecotai.kernels import shortterm as S
    from ecotai.kernels.backend import import_taichi

    folder = capture_dir()
    if len(list(folder.glob("p*.npz"))) < a.count:
        folder = capture(a.count, every=10)
    probs = load_problems(folder)[:a.count]
    if a.kernel_profile:
        print(json.dumps(kernel_times(probs)))
        return 0
    init_backend("cpu", "f32")
    for p, i0, s0, _ in probs[:2]:  # compile
        solve_shortterm(p, start=(float(p.v_grid[i0]), s0, 0.0))
        solve_shortterm(p)
    parts: dict[str, list[float]] = {}

    def timed(name, f, *args, **kw):
        t0 = time.perf_counter()
        r = f(*args, **kw)
        parts.setdefault(name, []).append((time.perf_counter() - t0) * 1e3)
        return r

    load0 = os.getloadavg()[0]
    for p, i0, s0, _ in probs:
        start = (float(p.v_grid[i0]), s0, 0.0)
        n, (nv, ns, nt) = p.n_stages, p.shape
        timed("validate", p.validate)
        q, _ = timed("used_profiles", S.used_profiles, p)
        tb = timed("sweep_tables", S.sweep_tables, q, np.float32, nt)
        lead_ok = timed("lead_ok_mask", S.lead_ok_mask, q)
        timed("reach_set", S.reachable_set, q, *start, lead_ok=lead_ok)
        J = timed("alloc_J", np.full, (n + 1, nv, ns, nt), tb.big, dtype=np.float32)
        pol = timed("alloc_policy", np.full, (n, nv, ns, nt), -1, dtype=np.int32)

        timed("inf_pass", S.sentinel_to_inf, J, tb.thresh, pol)
        timed("solve_full", solve_shortterm, p)
        timed("solve_reach", solve_shortterm, p, start=start)
    med = {k: round(statistics.median(v), 2) for k, v in parts.items()}
    host = sum(med[k] for k in ("validate", "used_profiles", "sweep_tables", "lead_ok_mask", "reach_set",
                                "alloc_J", "alloc_policy", "inf_pass"))
    launches = launch_probe(import_taichi())
    load1 = os.getloadavg()[0]
    out = subprocess.run([sys.executable, __file__, "--kernel-profile", "--count", str(a.count)],
                         capture_output=True, text=True, check=True)
    kern = json.loads(out.stdout.strip().splitlines()[-1])
    res = {"problems": len(probs), "median_ms": med, "host_parts_reach_ms": round(host, 2),
           "kernel_ms": kern, "kernel_ratio_full_over_reach": round(kern["full"] / kern["reach"], 2),
           **launches, "stages_median": statistics.median(p.n_stages for p, *_ in probs),
           "loadavg_start": load0, "loadavg_end": load1}
    print(json.dumps(res, indent=2 if a.json else None))
    return 0


if __name__ == "__main__":
    sys.exit(main())
