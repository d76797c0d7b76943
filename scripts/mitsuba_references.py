#!/usr/bin/env python3
"""Render the reference images of tests/mitsuba_reference.rs with Mitsuba 3.

    python3 -m venv /work/venvs/mitsuba && /work/venvs/mitsuba/bin/pip install mitsuba numpy
    apt-get install -y libllvm19            # for the llvm_ad_rgb variant
    /work/venvs/mitsuba/bin/python scripts/mitsuba_references.py

For every kdray scene file `tests/data/mitsuba/NAME.toml` (or those named on
the command line) the scene is translated to Mitsuba
(`mitsuba_compare.to_mitsuba`, the translation `scripts/mitsuba_compare.py`
uses: box pixel filter, vertical fov, two-sided diffuse BSDFs, kdray
`max_depth = N` as Mitsuba `path` with `max_depth = N + 1`, an area light as
a one-sided rectangle emitter with a black BSDF, emissive quads, spheres and
flat OBJ meshes as area emitters on the shape, one-sided like kdray's, an
environment map as `envmap` turned half a turn and upsampled, see
`environment_bitmap`) and rendered as `--replicas` independent images
(seeds 0, 1, ...) of `--spp` samples each. Written beside the scene:

- `NAME-mean.exr`: per pixel and channel, the mean of the replicas (a
  `replicas × spp`-sample estimate);
- `NAME-var.exr`: per pixel and channel, the variance of that mean, from
  the replicas (their unbiased sample variance / replicas);
- `references.json`: per scene, Mitsuba's version and variant, spp,
  replicas, seeds, the exact command, the time and the image means.

It also writes `sky.exr` (the map of `envmap.toml`, made here, see `sky`)
before rendering. The references are independent of kdray: nothing of
kdray's code runs here (the scene files are read with Python's `tomllib`).
"""

import argparse
import json
import os
import shlex
import sys
import time
import tomllib

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from mitsuba_compare import to_mitsuba  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "tests", "data", "mitsuba")


def sky(width=32, height=16):
    """The environment map of envmap.toml, in kdray's orientation (top row
    +Y): a blue gradient above the horizon, a dark brown ground below, and a
    sun blob (a Gaussian of 1.5 texels, peak 20) at column 20, row 3 (behind
    the spheres, 39° from the zenith, so their shadows fall towards the
    camera). Smooth: neighbouring sky texels differ by a few per cent; the
    sun is broad enough (about 0.2 sr) that its caustic through the mirror
    sphere, found by BSDF sampling only, is not a rare bright sample."""
    img = np.zeros((height, width, 3), np.float32)
    for y in range(height):
        t = (y + 0.5) / height  # 0 at the zenith, 0.5 at the horizon
        for x in range(width):
            if t < 0.5:
                h = t / 0.5  # 0 at the zenith, 1 at the horizon
                c = np.array([0.25, 0.4, 0.85]) * (1 - h) + np.array([0.75, 0.8, 0.9]) * h
            else:
                c = np.array([0.25, 0.2, 0.15]) * (1.0 - 0.5 * (t - 0.5))
            r2 = (x - 20) ** 2 + (y - 3) ** 2
            c = c + np.array([1.0, 0.9, 0.7]) * 20.0 * np.exp(-0.5 * r2 / 1.5**2)
            img[y, x] = c
    return img


def environment_bitmap(texels, upsample):
    """Mitsuba's `envmap` bitmap showing kdray's map `texels` (H × W × 3).

    kdray maps a direction to `u = 1/2 + atan2(x, -z)/2π` and looks the
    texel up piecewise constant; Mitsuba 3.9 maps it to
    `u = atan2(x, -z)/2π` (mod 1) and interpolates bilinearly (measured:
    the centre of a 1-pixel camera looking along -Z, +X, -X lands on
    Mitsuba's u = 0, 1/4, 3/4; both put +Y on the top row, `v = θ/π`). So
    the columns are rolled by half the width, and every texel is repeated
    `upsample` × `upsample` times: the bilinear blend then covers only
    1/(2·upsample) of a texel on each side of an edge (antisymmetric about
    it, so an integral over the edge is unchanged to first order)."""
    w = texels.shape[1]
    assert w % 2 == 0, "the map's width must be even to roll it by half"
    rolled = np.roll(texels, -w // 2, axis=1)
    return np.repeat(np.repeat(rolled, upsample, axis=0), upsample, axis=1)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scenes", nargs="*", help="scene files (default: every tests/data/mitsuba/*.toml)")
    ap.add_argument("--spp", type=int, default=1024, help="samples per pixel of one replica")
    ap.add_argument("--replicas", type=int, default=16)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--upsample", type=int, default=32, help="environment map texel repeat (see environment_bitmap)")
    ap.add_argument("--light-bsdf", choices=["black", "null"], default="black",
                    help="the area light rectangle's BSDF: black (kdray's light reflects nothing; the default) or "
                         "null (transparent from both sides: brackets kdray's light, transparent from behind)")
    ap.add_argument("--out", default=DATA, help="where the EXRs and references.json go")
    a = ap.parse_args()
    import mitsuba as mi

    mi.set_variant(a.variant)
    os.makedirs(a.out, exist_ok=True)
    sky_path = os.path.join(DATA, "sky.exr")
    mi.util.write_bitmap(sky_path, sky(), write_async=False)

    scenes = a.scenes or sorted(os.path.join(DATA, f) for f in os.listdir(DATA) if f.endswith(".toml"))
    meta_path = os.path.join(a.out, "references.json")
    meta = {}
    if os.path.exists(meta_path):
        with open(meta_path) as f:
            meta = json.load(f)
    command = "python3 " + " ".join(shlex.quote(x) for x in [os.path.relpath(sys.argv[0])] + sys.argv[1:])
    meta.setdefault("scenes", {})
    for path in scenes:
        name = os.path.splitext(os.path.basename(path))[0]
        with open(path, "rb") as f:
            scene = tomllib.load(f)
        scene_dir = os.path.dirname(os.path.abspath(path))
        d, (w, h) = to_mitsuba(scene, a.spp, mi, scene_dir)
        env = scene.get("environment", {})
        if "map" in env:
            texels = np.array(mi.Bitmap(os.path.join(scene_dir, env["map"])), dtype=np.float32)[:, :, :3]
            if float(env.get("rotate", 0.0)) != 0.0:
                sys.exit(f"{path}: [environment] rotate is not translated")
            d["sky"] = {"type": "envmap", "bitmap": mi.Bitmap(environment_bitmap(texels, a.upsample)),
                        "scale": float(env.get("strength", 1.0))}
        elif "radiance" in env:
            r = env["radiance"]
            r = [float(r)] * 3 if isinstance(r, (int, float)) else [float(c) for c in r]
            d["sky"] = {"type": "constant", "radiance": {"type": "rgb", "value": r}}
        if a.light_bsdf == "null":
            for k, v in d.items():
                if k.startswith("light") and v.get("type") == "rectangle":
                    v["bsdf"] = {"type": "null"}
        s = mi.load_dict(d)
        t0 = time.perf_counter()
        reps = np.stack([np.array(mi.render(s, spp=a.spp, seed=r), dtype=np.float64)[:, :, :3]
                         for r in range(a.replicas)])
        secs = time.perf_counter() - t0
        mean = reps.mean(axis=0)
        var = reps.var(axis=0, ddof=1) / a.replicas
        assert np.isfinite(reps).all(), f"{name}: non-finite pixels"
        mi.util.write_bitmap(os.path.join(a.out, f"{name}-mean.exr"), mean.astype(np.float32), write_async=False)
        mi.util.write_bitmap(os.path.join(a.out, f"{name}-var.exr"), var.astype(np.float32), write_async=False)
        rel = np.sqrt(var.sum(axis=(0, 1))) / mean.sum(axis=(0, 1))
        meta["scenes"][name] = {
            "scene": os.path.basename(path),
            "command": command,
            "mitsuba": mi.__version__,
            "variant": a.variant,
            "width": w,
            "height": h,
            "spp": a.spp * a.replicas,
            "replicas": a.replicas,
            "spp_per_replica": a.spp,
            "seeds": f"0..{a.replicas - 1}",
            "light_bsdf": a.light_bsdf,
            "environment_upsample": a.upsample if "map" in env else None,
            "seconds": round(secs, 1),
            "channel_means": [round(float(x), 6) for x in mean.mean(axis=(0, 1))],
            "image_sum_relative_error": [float(f"{x:.2e}") for x in rel],
        }
        print(f"{name}: {w}×{h}, {a.replicas} × {a.spp} spp in {secs:.1f} s, means "
              f"{mean.mean(axis=(0, 1)).round(5).tolist()}, image-sum relative error {rel.round(6).tolist()}",
              flush=True)
        with open(meta_path, "w") as f:
            json.dump(meta, f, indent=2, sort_keys=True)
            f.write("\n")


if __name__ == "__main__":
    main()
