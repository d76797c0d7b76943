#!/usr/bin/env python3
"""The mutation table: deliberate breaks, one at a time, and the tests that catch them.

    python3 scripts/mutations.py                 # every mutation, writes docs/mutations.md
    python3 scripts/mutations.py --only env-pdf-both --no-write

For each mutation of MUTATIONS: replace its exact strings in the source
(each must occur exactly once), build its test binaries once
(`cargo test --no-run --test A ...`), run each binary's chosen tests
(`cargo test --test A -- FILTER ...`), restore the files (always, also on
Ctrl-C), and record which tests failed. A baseline run without any
mutation comes first and must pass. Every mutation must fail at least one
test that is not a golden, and one marked `both_backends` a CPU test and a
GPU test (the script exits non-zero otherwise); `docs/mutations.md` keeps
the table of the last full run with the command and the date.

The breaks cover what the GPU == CPU tests cannot see (issue 35): code both
backends share (the scene loader, the emitter table, the camera frame, the
k-d tree's build), a pdf changed on both backends at once, an uploaded
table (the GPU's light rows, the environment CDF), and one WGSL twin alone.
"""

import argparse
import datetime
import json
import os
import re
import shlex
import signal
import subprocess
import sys
import time

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

# Test binaries: golden tests are named so the table can tell "caught by a
# golden only" from "caught by an independent truth".
GOLDEN_BINARIES = {"golden", "golden_stats"}

# Each mutation's last result (a full run or an `--only` rerun), from which
# docs/mutations.md is written.
RESULTS = os.path.join(ROOT, "docs", "mutations.json")


def load_results():
    try:
        with open(RESULTS) as f:
            return json.load(f)
    except FileNotFoundError:
        return {}

MUTATIONS = [
    {
        "name": "lights-1pct-dimmer",
        "what": "every emitter 1 % dimmer in the scene loader (area and point lights, emissive materials, "
                "background, environment map): code both backends share",
        "edits": [(
            "src/scene/file/mod.rs",
            "    Ok(LoadedScene {\n        scene: Scene {\n            camera,\n",
            "    for m in &mut b.materials {\n"
            "        m.emission *= 0.99;\n"
            "    }\n"
            "    let lights: Vec<super::Light> = lights\n"
            "        .into_iter()\n"
            "        .map(|l| match l {\n"
            "            super::Light::Point { position, intensity } => super::Light::Point { position, intensity: intensity * 0.99 },\n"
            "            super::Light::Area(mut a) => {\n"
            "                a.radiance *= 0.99;\n"
            "                super::Light::Area(a)\n"
            "            }\n"
            "        })\n"
            "        .collect();\n"
            "    let mut settings = settings;\n"
            "    settings.background *= 0.99;\n"
            "    let environment = environment.map(|m| {\n"
            "        let mut m = (*m).clone();\n"
            "        m.texels.iter_mut().for_each(|t| *t *= 0.99);\n"
            "        std::sync::Arc::new(m)\n"
            "    });\n"
            "    Ok(LoadedScene {\n        scene: Scene {\n            camera,\n",
        )],
        "tests": {"mitsuba_reference": ["cornell_box", "environment_map"]},
        "both_backends": True,
    },
    {
        "name": "emitter-pdf-2pct-high",
        "what": "every emitter's selection probability 2 % high on both backends (lights::LightSampler: "
                "`pick` for the CPU's next events, `rows` for the GPU's uploaded table, the MIS-side "
                "probabilities of both)",
        "edits": [
            ("src/lights.rs",
             "                let prob = cdf[i] - if i > 0 { cdf[i - 1] } else { 0.0 };",
             "                let prob = 1.02 * (cdf[i] - if i > 0 { cdf[i - 1] } else { 0.0 });"),
            ("src/lights.rs",
             "        let prob = self.cdf[i] - if i > 0 { self.cdf[i - 1] } else { 0.0 };\n"
             "        (prob > 0.0).then_some((self.emitters[i], prob))",
             "        let prob = 1.02 * (self.cdf[i] - if i > 0 { self.cdf[i - 1] } else { 0.0 });\n"
             "        (prob > 0.0).then_some((self.emitters[i], prob))"),
            ("src/lights.rs",
             "            let prob = self.cdf[i] - if i > 0 { self.cdf[i - 1] } else { 0.0 };\n"
             "            (e, self.cdf[i], prob)",
             "            let prob = 1.02 * (self.cdf[i] - if i > 0 { self.cdf[i - 1] } else { 0.0 });\n"
             "            (e, self.cdf[i], prob)"),
        ],
        "tests": {"mitsuba_reference": ["cornell_box"],
                  "closed_forms": ["emissive_sphere_next_events"]},
        "both_backends": True,
    },
    {
        "name": "area-pdf-wgsl-twin",
        "what": "the area light's next-event density 2 % high in the WGSL twin only (path.wgsl sample_emitter)",
        "edits": [(
            "shaders/path.wgsl",
            "            o.pdf = prob * dist2 / (cos_l * light.area);",
            "            o.pdf = 1.02 * prob * dist2 / (cos_l * light.area);",
        )],
        "tests": {"gpu_path": ["cornell_box"]},
    },
    {
        "name": "light-rows-upload",
        "what": "the GPU's uploaded light rows: each scene light's probability 2 % high (gpu/arrays.rs "
                "emitter_table; the CPU's table is right)",
        "edits": [(
            "src/gpu/arrays.rs",
            "                lights[i as usize].prob = prob;",
            "                lights[i as usize].prob = prob * 1.02;",
        )],
        "tests": {"mitsuba_reference": ["cornell_box_gpu"]},
    },
    {
        "name": "env-pdf-both",
        "what": "the environment map's density 2 % high on both backends (EnvironmentMap::texel_pdf and "
                "environment.wgsl env_texel_pdf)",
        "edits": [
            ("src/scene/environment.rs",
             "        p * (self.width as f32 * self.height as f32) / (2.0 * PI * PI * sin)",
             "        1.02 * p * (self.width as f32 * self.height as f32) / (2.0 * PI * PI * sin)"),
            ("shaders/environment.wgsl",
             "    return p * (f32(U.env_width) * f32(U.env_height)) / (2.0 * PI * PI * t.sin_theta);",
             "    return 1.02 * p * (f32(U.env_width) * f32(U.env_height)) / (2.0 * PI * PI * t.sin_theta);"),
        ],
        "tests": {"closed_forms": ["environment_pdf_per_texel"],
                  "mitsuba_reference": ["environment_map"]},
        "both_backends": True,
    },
    {
        "name": "env-cdf-upload",
        "what": "the GPU's uploaded environment marginal CDF scaled by 0.98 (gpu/arrays.rs environment_rows; "
                "the row probabilities come out 2 % low, the CPU's map is right)",
        "edits": [(
            "src/gpu/arrays.rs",
            "    rows.extend(m.marginal.iter().map(|&c| [c, 0.0, 0.0, 0.0]));",
            "    rows.extend(m.marginal.iter().map(|&c| [c * 0.98, 0.0, 0.0, 0.0]));",
        )],
        "tests": {"mitsuba_reference": ["environment_map_gpu"]},
    },
    {
        "name": "sphere-area-both",
        "what": "the emissive sphere's area 2 % high in next-event sampling on both backends "
                "(PathTracer::sample_prim and path.wgsl sample_prim)",
        "edits": [
            ("src/cpu/path.rs",
             "            (s.center + s.radius * n, n, 4.0 * PI * s.radius * s.radius, s.material)",
             "            (s.center + s.radius * n, n, 1.02 * 4.0 * PI * s.radius * s.radius, s.material)"),
            ("shaders/path.wgsl",
             "        area = 4.0 * PI * sp.radius * sp.radius;\n        material = sp.material;",
             "        area = 1.02 * 4.0 * PI * sp.radius * sp.radius;\n        material = sp.material;"),
        ],
        "tests": {"closed_forms": ["emissive_sphere_next_events"]},
    },
    {
        "name": "tree-straddlers-left",
        "what": "the k-d tree's exact sweep sends a primitive that straddles the split plane to the left "
                "child only (kdtree/build.rs partition): both backends trace the CPU-built tree, the GPU "
                "an uploaded copy, so GPU == CPU cannot see it",
        "edits": [(
            "src/kdtree/build.rs",
            "                    } else if self.side[prim] == BOTH {\n"
            "                        self.straddlers.push(prim as u32);\n                    }",
            "                    } else if self.side[prim] == BOTH {\n"
            "                        self.side[prim] = LEFT;\n                        n_left += 1;\n                    }",
        )],
        # mitsuba_reference's cornell_box did not see it (observed; a box of
        # a few dozen large triangles has few straddlers, if any split), nor
        # its glass_sphere a 10 % smaller sphere bound: the tree's own tests
        # (against brute force) and `--accel none`'s (tree vs no tree, both
        # backends) are the checks of the tree both backends trace.
        "tests": {"kdtree": ["mixed_spheres_and_triangles_and_soup", "cow_queries"],
                  "cli_render": ["accel_none"]},
    },
    {
        "name": "camera-fov-1pct",
        "what": "the camera frame's tan(fov/2) 1 % wide (Camera::frame): computed on the CPU, uploaded to the GPU",
        "edits": [(
            "src/scene/mod.rs",
            "        let tan_half_h = (self.vfov_deg.to_radians() * 0.5).tan();",
            "        let tan_half_h = 1.01 * (self.vfov_deg.to_radians() * 0.5).tan();",
        )],
        "tests": {"mitsuba_reference": ["cornell_box"]},
    },
    {
        "name": "roulette-biased-both",
        "what": "Russian roulette divides by max(q, 0.9) instead of q on both backends (biased low)",
        "edits": [
            ("src/cpu/path.rs",
             "                    beta /= q;",
             "                    beta /= q.max(0.9);"),
            ("shaders/path.wgsl",
             "                beta = beta / q;",
             "                beta = beta / max(q, 0.9);"),
        ],
        "tests": {"path_closed_form": ["closed_emissive_box_furnace"],
                  "extreme_path": ["emissive_box_matches_its_closed_form_on_the_gpu"]},
    },
]


def apply(m):
    """Applies `m`'s edits; returns the original contents to restore."""
    originals = {}
    for path, find, replace in m["edits"]:
        full = os.path.join(ROOT, path)
        text = originals.get(full)
        if text is None:
            with open(full, encoding="utf-8") as f:
                text = f.read()
            originals[full] = text
        with open(full, encoding="utf-8") as f:
            current = f.read()
        n = current.count(find)
        if n != 1:
            restore(originals)
            sys.exit(f"mutation {m['name']}: {path}: the text to replace occurs {n} times, not once:\n{find}")
        with open(full, "w", encoding="utf-8") as f:
            f.write(current.replace(find, replace))
    return originals


def restore(originals):
    for full, text in originals.items():
        with open(full, "w", encoding="utf-8") as f:
            f.write(text)


def backend(test):
    """The backend a failing test speaks for, by its name: `gpu` or `cpu`
    in it, `GPU vs CPU` in a `gpu*` binary, else none said."""
    binary, name = test.split("::", 1)
    if "gpu" in name:
        return "GPU"
    if "cpu" in name:
        return "CPU"
    return "GPU vs CPU" if binary.startswith("gpu") else ""


def label(test):
    b = backend(test)
    return f"`{test}` ({b})" if b else f"`{test}`"


def cargo(args, log):
    p = subprocess.run(["cargo"] + args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    log.write(f"$ cargo {' '.join(args)}\n{p.stdout}\n")
    log.flush()
    return p


def run_tests(tests, log):
    """Builds the binaries of `tests` ({binary: [filters]}) once, then runs
    each binary's tests matching its filters; returns (failed tests as
    'binary::name', passed count, seconds, build ok)."""
    t0 = time.time()
    built = cargo(["test", "--no-run"] + [a for b in sorted(tests) for a in ("--test", b)], log).returncode == 0
    failed, passed = [], 0
    if built:
        for b in sorted(tests):
            out = cargo(["test", "--test", b, "--"] + tests[b], log).stdout
            for line in out.splitlines():
                r = re.match(r"test (\S+) \.\.\. (ok|FAILED)", line)
                if r:
                    if r.group(2) == "FAILED":
                        failed.append(f"{b}::{r.group(1)}")
                    else:
                        passed += 1
    return failed, passed, time.time() - t0, built


def main():
    # SIGTERM as Ctrl-C, so that `finally` restores a mutated tree.
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", action="append", help="run only these mutations (by name)")
    ap.add_argument("--no-write", action="store_true", help="do not rewrite docs/mutations.md")
    ap.add_argument("--log", default=os.path.join(ROOT, "target", "mutations.log"))
    ap.add_argument("--doc-only", action="store_true", help="only rewrite docs/mutations.md from docs/mutations.json")
    a = ap.parse_args()
    if a.doc_only:
        write_doc(load_results())
        return
    chosen = [m for m in MUTATIONS if not a.only or m["name"] in a.only]
    if a.only and len(chosen) != len(a.only):
        sys.exit(f"unknown mutation among {a.only}; known: {[m['name'] for m in MUTATIONS]}")
    os.makedirs(os.path.dirname(a.log), exist_ok=True)
    rows = []
    results = load_results()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip()
    t_start = time.time()
    with open(a.log, "w") as log:
        # The baseline: every chosen binary with the union of its filters.
        union = {}
        for m in chosen:
            for b, f in m["tests"].items():
                union.setdefault(b, set()).update(f)
        failed, passed, secs, built = run_tests({b: sorted(f) for b, f in union.items()}, log)
        print(f"baseline: {passed} passed, {len(failed)} failed in {secs:.0f} s", flush=True)
        if failed or not built or passed == 0:
            sys.exit(f"the baseline fails: {failed or 'build failed or no test ran'} (see {a.log})")
        for m in chosen:
            originals = apply(m)
            try:
                failed, passed, secs, built = run_tests(m["tests"], log)
            finally:
                restore(originals)
            independent = [f for f in failed if f.split("::")[0] not in GOLDEN_BINARIES]
            kinds = {backend(f) for f in independent}
            caught = built and bool(independent)
            if m.get("both_backends"):
                caught = caught and "CPU" in kinds and "GPU" in kinds
            rows.append((m, failed, passed, secs, built, caught))
            results[m["name"]] = {
                "failed": failed, "passed": passed, "secs": round(secs), "built": built, "caught": caught,
                "date": datetime.date.today().isoformat(), "commit": commit,
                "command": "python3 " + " ".join(shlex.quote(x) for x in ["scripts/mutations.py"] + sys.argv[1:]),
            }
            print(f"{m['name']}: {'CAUGHT' if caught else 'NOT CAUGHT'} by {len(failed)} of "
                  f"{len(failed) + passed} test(s), {secs:.0f} s", flush=True)
            for f in failed:
                print(f"    {label(f)}", flush=True)
    total = time.time() - t_start
    print(f"total {total / 60:.1f} min", flush=True)
    if not a.no_write:
        with open(RESULTS, "w") as f:
            json.dump(results, f, indent=1, sort_keys=True)
            f.write("\n")
        write_doc(results)
    if not all(r[5] for r in rows):
        sys.exit("some mutation was not caught")


def write_doc(results):
    lines = [
        "# The mutation table (issue 35)",
        "",
        "Generated by `scripts/mutations.py` from `docs/mutations.json` (do not edit",
        "by hand): each row is one deliberate break, applied alone, the tests named",
        "in its row built once and run (`cargo test --test BINARY -- FILTERS`), the",
        "tree restored; the row keeps the command, date and commit of its last run",
        "(`python3 scripts/mutations.py` runs them all, `--only NAME` one). A break",
        "is caught when a test that is not a golden fails; a break marked *both*",
        "must fail a test of the CPU and one of the GPU. A failing test is marked",
        "with the backend its name says (`cpu`, `gpu`; `GPU vs CPU`: a `gpu*` test",
        "comparing the two); the unmarked ones check the CPU (`closed_forms`: the",
        "CPU, then the GPU; a failure on the CPU stops it there).",
        "",
        "| mutation | what | tests run | failing tests | caught | run |",
        "|---|---|---|---|---|---|",
    ]
    for m in MUTATIONS:
        r = results.get(m["name"])
        run = "; ".join(f"`{b}`: " + ", ".join(f"`{f}`" for f in fs) for b, fs in sorted(m["tests"].items()))
        both = " *both*" if m.get("both_backends") else ""
        if r is None:
            lines.append(f"| `{m['name']}`{both} | {m['what']} | {run} | not run | **NO** | |")
            continue
        failed = r["failed"]
        fails = "<br>".join(label(f) for f in failed) if failed else (
            "(did not build)" if not r["built"] else "none")
        lines.append(
            f"| `{m['name']}`{both} | {m['what']} | {run} ({len(failed) + r['passed']} tests, {r['secs']} s) | "
            f"{fails} | {'yes' if r['caught'] else '**NO**'} | `{r['command']}`, {r['date']}, {r['commit']} |"
        )
    lines += [
        "",
        "The edits, exactly: `MUTATIONS` in `scripts/mutations.py`.",
        "",
    ]
    with open(os.path.join(ROOT, "docs", "mutations.md"), "w") as f:
        f.write("\n".join(lines))


if __name__ == "__main__":
    main()
