#!/usr/bin/env python3
"""Time Mitsuba 3 on a kdray scene, for `kdray bench --peers` (issue 21).

    python3 scripts/mitsuba_bench.py scenes/bench_direct.toml --spp 16 --runs 3 \
        --ref-spp 1024 --variant llvm_ad_rgb --out docs/bench/mitsuba

The scene is translated by `mitsuba_compare.to_mitsuba` (the same
translation the path-integrator check uses). Writes to `--out`:
`mitsuba_ref.exr` (a `--ref-spp` render, seed 0) and `mitsuba_spp_K.exr`
(the timed `--spp` renders, seeds K = 1, 2, ...), and prints one JSON
object on stdout: `version`, `variant`, `spp`, `ref_spp`, `load_s` (scene
load), `render_s` (each of `--runs` renders at `--spp`: render and
readback to numpy, after one untimed warm-up render that compiles and
caches the kernels), `spp_exrs` and `ref_exr`.

With `--process OUT.png` it instead does what a user's whole run does
(import, load, render at `--spp`, write the PNG) and exits; the caller
times the process. `--stats` adds, after the PNG, one warm render and
prints JSON: `load_s`, `render_s` (the warm render), `first_image_s`
(process start to PNG written) and `peak_rss_bytes` (the scale
benchmark, issue 29).
"""

import argparse
import json
import os
import resource
import sys
import time
import tomllib

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from mitsuba_compare import to_mitsuba  # noqa: E402


def since_process_start():
    """Seconds since this process started (Linux: /proc), interpreter
    start and imports included, at clock-tick resolution (10 ms)."""
    with open("/proc/self/stat") as f:
        start_ticks = int(f.read().rsplit(")", 1)[1].split()[19])
    with open("/proc/uptime") as f:
        uptime = float(f.read().split()[0])
    return uptime - start_ticks / os.sysconf("SC_CLK_TCK")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scene")
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--ref-spp", type=int, default=1024)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--out", default="target/mitsuba-bench")
    ap.add_argument("--process", metavar="OUT_PNG")
    ap.add_argument("--stats", action="store_true",
                    help="with --process: print JSON (load_s, render_s of a second, warm render, first_image_s "
                         "since the process started, peak_rss_bytes)")
    a = ap.parse_args()
    import mitsuba as mi
    import numpy as np

    mi.set_variant(a.variant)
    with open(a.scene, "rb") as f:
        scene = tomllib.load(f)
    scene_dir = os.path.dirname(os.path.abspath(a.scene))

    def load(spp):
        d, _ = to_mitsuba(scene, spp, mi, scene_dir)
        return mi.load_dict(d)

    if a.process:
        t0 = time.perf_counter()
        s = load(a.spp)
        load_s = time.perf_counter() - t0
        img = mi.render(s, spp=a.spp, seed=1)
        mi.util.write_bitmap(a.process, img, write_async=False)
        if a.stats:
            first_image_s = since_process_start()
            # A second render, its kernels compiled and cached: the render
            # time proper (the first includes Dr.Jit's compilation).
            t0 = time.perf_counter()
            np.array(mi.render(s, spp=a.spp, seed=2))
            render_s = time.perf_counter() - t0
            print(json.dumps({
                "version": mi.__version__,
                "variant": a.variant,
                "load_s": load_s,
                "render_s": render_s,
                "first_image_s": first_image_s,
                "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
            }))
        return

    os.makedirs(a.out, exist_ok=True)
    t0 = time.perf_counter()
    s = load(a.spp)
    load_s = time.perf_counter() - t0
    np.array(mi.render(s, spp=a.spp, seed=99))  # warm-up: kernel compilation
    times, images = [], []
    for k in range(a.runs):
        t0 = time.perf_counter()
        images.append(np.array(mi.render(s, spp=a.spp, seed=1 + k), dtype=np.float32))
        times.append(time.perf_counter() - t0)
    spp_exrs = []
    for k, img in enumerate(images):
        spp_exrs.append(os.path.join(a.out, f"mitsuba_spp_{k + 1}.exr"))
        mi.util.write_bitmap(spp_exrs[-1], img[:, :, :3], write_async=False)
    ref = np.array(mi.render(load(a.ref_spp), spp=a.ref_spp, seed=0), dtype=np.float32)
    ref_exr = os.path.join(a.out, "mitsuba_ref.exr")
    mi.util.write_bitmap(ref_exr, ref[:, :, :3], write_async=False)
    print(json.dumps({
        "version": mi.__version__,
        "variant": a.variant,
        "spp": a.spp,
        "ref_spp": a.ref_spp,
        "load_s": load_s,
        "render_s": times,
        "spp_exrs": spp_exrs,
        "ref_exr": ref_exr,
    }))


if __name__ == "__main__":
    main()
