#!/usr/bin/env python3
"""Render a kdray scene with Mitsuba 3 and with kdray, and compare them.

The independent check of kdray's path integrator (outside CI):

    pip install mitsuba
    cargo build --release
    python3 scripts/mitsuba_compare.py scenes/cornell_path.toml --spp 1024 \
        --out target/mitsuba

The kdray TOML scene is translated to a Mitsuba scene dict: the camera
(perspective, vertical fov), diffuse / mirror / glass materials with
`emission` (an area emitter on the shape), area lights (a one-sided
rectangle with a black BSDF), point lights, quads (rectangles), spheres, and
the background as a constant environment. kdray `max_depth = N` with `path`
is Mitsuba's `path` with `max_depth = N + 1`; `whitted` with `max_depth = 1`
(direct light) is Mitsuba's `direct` with light samples only. Mesh objects
(OBJ, with a `material`) become Mitsuba `obj` shapes under the same
transform, flat-shaded when `smooth = false` (Mitsuba computes smooth
normals its own way). Every BSDF is two-sided, as kdray's. What the
translation cannot express (glossy Blinn-Phong, metal's Schlick Fresnel,
MTL materials, textures, a whitted background, which lights nothing in
kdray) is refused. A rough `mirror` (roughness r > 0) is Mitsuba's
`roughconductor` (GGX, `material = "none"`, the reflectance as
`specular_reflectance`, alpha = r²), a rough `glass` its `roughdielectric`
(GGX, alpha = r², `int_ior`).

Prints, for the run at `--spp` and for both renderers' own noise at
`--noise-spp` (default 16): per-channel means, the relative mean
difference, and `kdray diff`'s metrics (RMSE, PSNR, FLIP) of kdray vs
Mitsuba; and each renderer's `--noise-spp` image (seed 1) against
Mitsuba's `--spp` image: FLIP and its ratio (kdray / Mitsuba). With
`--check`, exits 1 unless every channel mean agrees within 1 % and that
FLIP ratio is at most 1.5 (issue 30's criteria); writes both EXRs, the FLIP
map (`diff.png`) and a signed difference image (`signed.png`: red where
kdray is brighter, blue where Mitsuba is) to `--out`, and the times.
"""

import argparse
import json
import os
import subprocess
import sys
import time
import tomllib

import numpy as np


def v3(x):
    if isinstance(x, (int, float)):
        return [float(x)] * 3
    return [float(c) for c in x]


def to_mitsuba(scene, spp, mi, scene_dir="."):
    T = mi.ScalarTransform4f
    cam = scene["camera"]
    img = scene.get("image", {})
    ren = scene.get("render", {})
    width, height = img.get("width", 320), img.get("height", 240)
    max_depth = img.get("max_depth", 8)
    if ren.get("integrator", "whitted") == "path":
        integrator = {"type": "path", "max_depth": max_depth + 1}
    elif max_depth == 1:
        if max(v3(ren.get("background", 0.0))) > 0:
            sys.exit("a whitted background lights nothing in kdray (Mitsuba's constant emitter would): set it to 0")
        k = int(ren.get("light_samples", 1))
        integrator = {"type": "direct", "emitter_samples": k * k, "bsdf_samples": 0}
    else:
        sys.exit("whitted scenes translate only with max_depth = 1 (direct light); use integrator = \"path\"")
    d = {
        "type": "scene",
        "integrator": integrator,
        "sensor": {
            "type": "perspective",
            "fov_axis": "y",
            "fov": float(cam.get("fov", 40.0)),
            "to_world": T().look_at(origin=v3(cam["eye"]), target=v3(cam["look_at"]), up=v3(cam.get("up", [0, 1, 0]))),
            "film": {"type": "hdrfilm", "width": width, "height": height, "rfilter": {"type": "box"}},
            "sampler": {"type": "independent", "sample_count": spp},
        },
    }
    bg = v3(ren.get("background", 0.0))
    if max(bg) > 0:
        d["sky"] = {"type": "constant", "radiance": {"type": "rgb", "value": bg}}
    mats, emission = {}, {}
    for name, m in scene.get("materials", {}).items():
        t = m["type"]
        if t == "diffuse":
            mats[name] = {"type": "twosided",
                          "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": v3(m["albedo"])}}}
        elif t == "mirror":
            # kdray's roughness r is GGX alpha = r^2 (the glTF and Blender
            # convention); Mitsuba's `alpha` is alpha itself. Both use
            # height-correlated Smith masking and single scattering.
            r = float(m.get("roughness", 0.0))
            refl = {"type": "rgb", "value": v3(m["reflectance"])}
            if r > 0:
                mats[name] = {"type": "roughconductor", "distribution": "ggx", "alpha": r * r,
                              "material": "none", "specular_reflectance": refl}
            else:
                mats[name] = {"type": "conductor", "material": "none", "specular_reflectance": refl}
        elif t == "glass":
            if v3(m.get("tint", 1.0)) != [1.0, 1.0, 1.0]:
                sys.exit(f"material {name}: tinted glass has no exact Mitsuba equivalent here")
            r = float(m.get("roughness", 0.0))
            if r > 0:
                mats[name] = {"type": "roughdielectric", "distribution": "ggx", "alpha": r * r,
                              "int_ior": float(m["ior"]), "ext_ior": 1.0}
            else:
                mats[name] = {"type": "dielectric", "int_ior": float(m["ior"]), "ext_ior": 1.0}
        else:
            sys.exit(f"material {name}: type {t} has no exact Mitsuba equivalent (diffuse, mirror, glass only)")
        if "emission" in m:
            emission[name] = v3(m["emission"])

    def shape(name, base):
        base["bsdf"] = mats[name]
        if name in emission:
            base["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": emission[name]}}
        return base

    def rectangle(corner, eu, ev):
        corner, eu, ev = np.array(corner), np.array(eu), np.array(ev)
        n = np.cross(eu, ev)
        n /= np.linalg.norm(n)
        c = corner + 0.5 * (eu + ev)
        m = np.eye(4)
        m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = eu / 2, ev / 2, n, c
        return T(m.tolist())

    for i, light in enumerate(scene.get("lights", [])):
        if light["type"] == "point":
            d[f"light{i}"] = {"type": "point", "position": v3(light["position"]),
                              "intensity": {"type": "rgb", "value": v3(light["intensity"])}}
        else:
            d[f"light{i}"] = {
                "type": "rectangle",
                "to_world": rectangle(light["corner"], light["edge_u"], light["edge_v"]),
                "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.0, 0.0, 0.0]}},
                "emitter": {"type": "area", "radiance": {"type": "rgb", "value": v3(light["radiance"])}},
            }
    for i, o in enumerate(scene.get("objects", [])):
        if o["type"] == "quad":
            d[f"obj{i}"] = shape(o["material"], {"type": "rectangle",
                                                 "to_world": rectangle(o["corner"], o["edge_u"], o["edge_v"])})
        elif o["type"] == "mesh" and o["path"].lower().endswith(".obj") and "material" in o:
            if o.get("up", "y") != "y":
                sys.exit(f"object {i}: `up` is not translated")
            t, r, sc = v3(o.get("translate", 0.0)), v3(o.get("rotate", 0.0)), v3(o.get("scale", 1.0))
            # kdray: scale, then rotate about X, then Y, then Z, then translate.
            xf = (T().translate(t) @ T().rotate([0, 0, 1], r[2]) @ T().rotate([0, 1, 0], r[1])
                  @ T().rotate([1, 0, 0], r[0]) @ T().scale(sc))
            d[f"obj{i}"] = shape(o["material"], {"type": "obj", "filename": os.path.join(scene_dir, o["path"]),
                                                 "face_normals": not o.get("smooth", True), "to_world": xf})
        elif o["type"] == "sphere":
            d[f"obj{i}"] = shape(o["material"], {"type": "sphere", "center": v3(o["center"]),
                                                 "radius": float(o["radius"])})
        else:
            sys.exit(f"object {i}: type {o['type']} is not translated (quads, spheres and OBJ meshes with a material)")
    return d, (width, height)


def mitsuba_render(scene, spp, seed, mi, scene_dir="."):
    d, _ = to_mitsuba(scene, spp, mi, scene_dir)
    t0 = time.perf_counter()
    s = mi.load_dict(d)
    img = mi.render(s, spp=spp, seed=seed)
    arr = np.array(img, dtype=np.float32)[:, :, :3]
    return arr, time.perf_counter() - t0


def kdray_render(kdray, path, spp, seed, out):
    t0 = time.perf_counter()
    subprocess.run([kdray, "render", path, "--backend", "cpu", "--spp", str(spp), "--seed", str(seed),
                    "-q", "-o", out], check=True)
    return time.perf_counter() - t0


def diff(kdray, a, b, flip_png=None):
    args = [kdray, "diff", a, b, "--json"] + (["--out", flip_png] if flip_png else [])
    return json.loads(subprocess.run(args, check=True, capture_output=True, text=True).stdout)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scene")
    ap.add_argument("--spp", type=int, default=1024)
    ap.add_argument("--out", default="target/mitsuba")
    ap.add_argument("--kdray", default="target/release/kdray")
    ap.add_argument("--variant", default="scalar_rgb")
    ap.add_argument("--noise-spp", type=int, default=16)
    ap.add_argument("--check", action="store_true",
                    help="exit 1 unless means agree within 1 %% and the FLIP ratio is <= 1.5")
    a = ap.parse_args()
    import mitsuba as mi
    mi.set_variant(a.variant)
    os.makedirs(a.out, exist_ok=True)
    with open(a.scene, "rb") as f:
        scene = tomllib.load(f)

    def exr(name):
        return os.path.join(a.out, name)

    runs = {}
    n = a.noise_spp
    for spp, tag in [(a.spp, "ref"), (n, "na"), (n, "nb")]:
        seed = {"ref": 0, "na": 1, "nb": 2}[tag]
        arr, t_m = mitsuba_render(scene, spp, seed, mi, os.path.dirname(os.path.abspath(a.scene)))
        mi.util.write_bitmap(exr(f"mitsuba_{tag}.exr"), arr, write_async=False)
        t_k = kdray_render(a.kdray, a.scene, spp, seed, exr(f"kdray_{tag}.exr"))
        runs[tag] = (spp, t_m, t_k)

    ref_k, ref_m = exr("kdray_ref.exr"), exr("mitsuba_ref.exr")
    k = diff(a.kdray, ref_k, ref_m, exr("diff.png"))
    # Each renderer's own noise: one low-spp render against the other.
    noise_k = diff(a.kdray, exr("kdray_na.exr"), exr("kdray_nb.exr"))
    noise_m = diff(a.kdray, exr("mitsuba_na.exr"), exr("mitsuba_nb.exr"))
    # Each renderer's low-spp image against Mitsuba's high-spp one: kdray's
    # error includes any bias, Mitsuba's is its noise (and the reference's).
    low_k = diff(a.kdray, exr("kdray_na.exr"), ref_m)
    low_m = diff(a.kdray, exr("mitsuba_na.exr"), ref_m)
    flip_ratio = low_k["flip_mean"] / low_m["flip_mean"]

    import mitsuba as mi2  # noqa: F401  (bitmap reading through mitsuba)
    km = np.array(mi.Bitmap(ref_k), dtype=np.float64)[:, :, :3]
    mm = np.array(mi.Bitmap(ref_m), dtype=np.float64)[:, :, :3]
    mean_k, mean_m = km.mean(axis=(0, 1)), mm.mean(axis=(0, 1))
    rel = (mean_k - mean_m) / mean_m
    # Signed difference, blurred 4×4 to show structure rather than noise.
    dsig = (km - mm).mean(axis=2)
    h, w = dsig.shape
    blur = dsig[: h // 4 * 4, : w // 4 * 4].reshape(h // 4, 4, w // 4, 4).mean(axis=(1, 3))
    scale = max(np.abs(blur).max(), 1e-9)
    rgb = np.zeros(blur.shape + (3,), dtype=np.float32)
    rgb[:, :, 0] = np.clip(blur / scale, 0, 1)
    rgb[:, :, 2] = np.clip(-blur / scale, 0, 1)
    rgb = np.repeat(np.repeat(rgb, 4, axis=0), 4, axis=1)
    mi.util.write_bitmap(exr("signed.png"), rgb, write_async=False)

    print(f"scene {a.scene}, {a.spp} spp, Mitsuba {mi.__version__} {a.variant}")
    print(f"means  kdray {mean_k.round(5).tolist()}  mitsuba {mean_m.round(5).tolist()}  "
          f"relative difference {(rel * 100).round(3).tolist()} %")
    print(f"kdray vs mitsuba at {a.spp} spp: RMSE {k['rmse']:.5f}  PSNR {k['psnr']}  FLIP {k['flip_mean']:.4f}")
    print(f"own {n}-spp noise (two seeds): kdray FLIP {noise_k['flip_mean']:.4f}  mitsuba FLIP {noise_m['flip_mean']:.4f}")
    print(f"{n} spp against mitsuba at {a.spp} spp: kdray FLIP {low_k['flip_mean']:.4f}  "
          f"mitsuba FLIP {low_m['flip_mean']:.4f}  ratio {flip_ratio:.3f}")
    for tag, (spp, t_m, t_k) in runs.items():
        print(f"time {tag:5} {spp:5} spp: kdray {t_k:.2f} s (process, CPU backend)  mitsuba {t_m:.2f} s (load + render)")
    print(f"signed difference (4x4 blurred, scale ±{scale:.4f}): {exr('signed.png')}")
    if a.check:
        ok = bool(np.all(np.abs(rel) <= 0.01)) and flip_ratio <= 1.5
        print("check (means within 1 %, FLIP ratio <= 1.5):", "pass" if ok else "FAIL")
        if not ok:
            sys.exit(1)


if __name__ == "__main__":
    main()
