//! Writing the bench's results: `report.md` (every figure the median
//! (min–max) of its runs, with the machine and the command), the CSV files
//! and the SVG plots. The measuring is in [`super::suite`].

use super::stats::{Order, Summary, fit_loglog};
use super::suite::*;
use super::svg::{LogLogPlot, Series, guide_through};
use crate::gpu::SpecializationFigures;
use anyhow::{Context, Result};
use std::fmt::Write;
use std::path::PathBuf;

/// A Markdown table's header and alignment rows: `columns` (`"a | b | c"`)
/// and one letter a column in `align` (`l` left, `r` right), so that the
/// two rows cannot disagree on the number of columns.
fn table_head(md: &mut String, columns: &str, align: &str) {
    debug_assert_eq!(columns.split(" | ").count(), align.len(), "{columns}");
    let seps: String = align.chars().map(|a| if a == 'r' { "---:|" } else { "---|" }).collect();
    let _ = writeln!(md, "| {columns} |\n|{seps}");
}

pub(super) fn fmt_int(n: usize) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

pub(super) fn csv_num(x: Option<f64>) -> String {
    x.map_or(String::new(), |v| format!("{v:.4}"))
}

/// The build-time exponent: least squares in log-log over the scenes with
/// at least 10k primitives.
pub(super) fn build_exponent(rows: &[Row]) -> Option<f64> {
    let big: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.prims >= 10_000)
        .map(|r| (r.prims as f64, r.build_ms.median))
        .collect();
    fit_loglog(&big).map(|f| f.0)
}

#[allow(clippy::too_many_arguments)]
pub(super) fn write_outputs(
    opts: &BenchOptions,
    hd: &Header,
    rows: &[Row],
    tp: Option<&Throughput>,
    special: &Result<Vec<SpecializationFigures>, String>,
    path: &[super::path::PathFigures],
    [bunny, bunny_full]: [Option<&Result<(f64, Summary), String>>; 2],
    targets: &[super::targets::Target],
    skipped: &[String],
) -> Result<PathBuf> {
    let out = &opts.out;
    let write = |name: &str, text: &str| -> Result<()> {
        let p = out.join(name);
        std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))
    };
    // CSV.
    let mut csv = String::from(
        "scene,prims,build_ms_median,build_ms_min,build_ms_max,nodes,leaves,max_depth,sah_cost,prims_per_leaf,binned_build_ms_median,binned_sah_cost,all_cores_build_ms_median\n",
    );
    for r in rows {
        let _ = writeln!(
            csv,
            "{},{},{:.4},{:.4},{:.4},{},{},{},{:.4},{:.4},{:.4},{:.4},{:.4}",
            r.name,
            r.prims,
            r.build_ms.median,
            r.build_ms.min,
            r.build_ms.max,
            r.nodes,
            r.leaves,
            r.depth,
            r.sah,
            r.prims_per_leaf,
            r.binned_ms.median,
            r.binned_sah,
            r.build_all_cores_ms.median
        );
    }
    write("build.csv", &csv)?;
    let mut csv = String::from(
        "scene,prims,width,height,spp,gpu_ms,cpu_ms,gpu_brute_ms,row_step,kernel_kd_ms,kernel_brute_ms,speedup\n",
    );
    for r in rows {
        let _ = writeln!(
            csv,
            "{},{},{W},{H},{},{},{:.4},{},{},{:.4},{:.4},{:.4}",
            r.name,
            r.prims,
            opts.spp,
            csv_num(r.gpu_ms.median()),
            r.cpu_ms.median,
            csv_num(r.gpu_brute_ms.median()),
            r.row_step,
            r.kernel_kd_ms.median,
            r.kernel_brute_ms.median,
            r.kernel_brute_ms.median / r.kernel_kd_ms.median
        );
    }
    write("render.csv", &csv)?;
    if let Some(t) = tp {
        let mut csv = String::from("backend,kind,mrays_per_s_median,min,max\n");
        for (k, s) in [
            ("primary", &t.cpu_primary),
            ("shadow", &t.cpu_shadow),
            ("random", &t.cpu_random),
        ] {
            let _ = writeln!(csv, "cpu,{k},{:.4},{:.4},{:.4}", s.median, s.min, s.max);
        }
        if let Ok(g) = &t.gpu {
            let mut rows = vec![
                ("primary_render", &g.render_primary),
                ("primary_shadow_render", &g.render_shadow),
            ];
            if let Ok((p, r)) = &g.kernel {
                rows.extend([("primary_kernel", p), ("random_kernel", r)]);
            }
            for (k, s) in rows {
                let _ = writeln!(csv, "gpu,{k},{:.4},{:.4},{:.4}", s.median, s.min, s.max);
            }
        }
        write("throughput.csv", &csv)?;
    }

    // Plots.
    let pts = |f: &dyn Fn(&Row) -> Option<f64>| -> Vec<(f64, f64)> {
        rows.iter().filter_map(|r| f(r).map(|y| (r.prims as f64, y))).collect()
    };
    let (nmin, nmax) = (
        rows.iter().map(|r| r.prims).min().unwrap_or(1) as f64,
        rows.iter().map(|r| r.prims).max().unwrap_or(10) as f64,
    );
    let build_pts = pts(&|r| Some(r.build_ms.median));
    let mut series = vec![
        Series::data("k-d tree build, exact (median)", build_pts.clone()),
        Series::data("k-d tree build, binned (median)", pts(&|r| Some(r.binned_ms.median))),
    ];
    if let Some(&(x, y)) = build_pts.last() {
        series.push(Series::guide(
            "N log N",
            guide_through(|n| n * n.ln(), nmin, nmax, x, y),
        ));
        series.push(Series::guide("N", guide_through(|n| n, nmin, nmax, x, y)));
    }
    let plot = LogLogPlot {
        title: "SAH k-d tree build time".into(),
        x_label: "primitives".into(),
        y_label: "build time (ms)".into(),
        series,
    };
    write("build_time.svg", &plot.to_svg())?;
    let mut series = vec![
        Series::data("GPU render (k-d)", pts(&|r| r.gpu_ms.median())),
        Series::data("CPU render (k-d)", pts(&|r| Some(r.cpu_ms.median))),
        Series::data("CPU kernel k-d", pts(&|r| Some(r.kernel_kd_ms.median))),
        Series::data(
            "CPU kernel brute force (extrapolated)",
            pts(&|r| Some(r.kernel_brute_ms.median)),
        ),
        Series::data("GPU render brute force", pts(&|r| r.gpu_brute_ms.median())),
    ];
    // Guides through the largest brute-force figure: brute force is linear
    // in N per ray; N log N is drawn as the reference.
    if let Some(r) = rows.last() {
        let (x, y) = (r.prims as f64, r.kernel_brute_ms.median);
        series.push(Series::guide(
            "N log N",
            guide_through(|n| n * n.ln(), nmin, nmax, x, y),
        ));
        series.push(Series::guide("N", guide_through(|n| n, nmin, nmax, x, y)));
    }
    let plot = LogLogPlot {
        title: format!("Render time, {W}×{H}"),
        x_label: "primitives".into(),
        y_label: "time (ms)".into(),
        series,
    };
    write("render_time.svg", &plot.to_svg())?;
    let plot = LogLogPlot {
        title: "Speed-up of the k-d tree over brute force".into(),
        x_label: "primitives".into(),
        y_label: "speed-up (×)".into(),
        series: vec![
            Series::data(
                "CPU kernel",
                pts(&|r| Some(r.kernel_brute_ms.median / r.kernel_kd_ms.median)),
            ),
            Series::data(
                "GPU render",
                pts(&|r| Some(r.gpu_brute_ms.median()? / r.gpu_ms.median()?)),
            ),
        ],
    };
    write("speedup.svg", &plot.to_svg())?;

    // Report.
    let m = hd.machine;
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# kdray benchmark report{}\n",
        if opts.quick { " (--quick)" } else { "" }
    );
    let _ = writeln!(md, "{}\n", preface(opts, &hd.date));
    let _ = writeln!(md, "- command: `{}`", hd.cmd);
    let _ = writeln!(md, "- build: {}", build_description());
    let _ = writeln!(md, "- CPU: {} ({} logical cores), {}", m.cpu_model, m.cores, m.os);
    let _ = writeln!(
        md,
        "- load average (1/5/15 min): {} at start, {} at end — other processes share these cores, so timings are noisy",
        m.loadavg, hd.end_load
    );
    if let Some((all, targets)) = hd.steal {
        let during = targets.map_or(String::new(), |t| {
            format!(", {t:.1} s of it during the GPU bunny targets")
        });
        let _ = writeln!(
            md,
            "- CPU steal (core time the hypervisor gave to other guests, all cores): {all:.1} s over the run{during}"
        );
    }
    let _ = writeln!(md, "- GPU adapter (name, backend, type, driver): {}", hd.adapter);
    let _ = writeln!(
        md,
        "- runs per figure: {} (`--runs`; see above for the sections that take more); total wall time {:.1} s",
        opts.runs, hd.total_s
    );
    for s in skipped {
        let _ = writeln!(md, "- skipped: {s}");
    }
    let _ = writeln!(
        md,
        "\n## Build (default SAH options; single-threaded unless the column says all cores)\n"
    );
    let _ = writeln!(
        md,
        "Primitives include the 2 ground triangles of the OBJ loader's default scene.\n"
    );
    table_head(
        &mut md,
        "scene | primitives | build ms | all-cores build ms | nodes | leaves | max depth | SAH cost | prims/leaf | µs/prim | binned build ms | binned SAH cost",
        "lrrrrrrrrrrr",
    );
    for r in rows {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {:.2} | {:.2} | {:.2} | {} | {:.2} |",
            r.name,
            fmt_int(r.prims),
            r.build_ms.fmt(1),
            r.build_all_cores_ms.fmt(1),
            fmt_int(r.nodes),
            fmt_int(r.leaves),
            r.depth,
            r.sah,
            r.prims_per_leaf,
            r.build_ms.median * 1e3 / r.prims as f64,
            r.binned_ms.fmt(1),
            r.binned_sah
        );
    }
    let _ = writeln!(
        md,
        "\nThe default build is the exact SAH sweep; the last two columns are `--kd-build binned` (binned SAH at every node, see `BuildMethod::Binned`)."
    );
    let exponent = build_exponent(rows);
    if let Some(e) = exponent {
        let _ = writeln!(
            md,
            "\nBuild time exponent (least squares, log-log, scenes with ≥ 10k primitives): **{e:.3}**"
        );
    }
    let _ = writeln!(md, "\n![build time](build_time.svg)\n");

    let _ = writeln!(md, "## Render, {W}×{H}, {} spp\n", opts.spp);
    let _ = writeln!(
        md,
        "GPU and CPU: the full renderers (default scene settings: max depth 8, 1 light sample), time of \
         `render()` only (the GPU's includes upload of the image buffers and read-back, not the scene upload).  \n\
         Brute force on the CPU is measured with a **ray kernel**, not the full renderer: one primary ray per \
         pixel centre plus one shadow ray to the light's centre per hit, on every k-th image row (column \"rows\"), \
         extrapolated to the full frame (× 240 / rows traced; parallel over the pixels). The same kernel over the \
         whole frame with the k-d tree gives the speed-up. GPU brute force is the full renderer with \
         `--accel none`. Per-ray columns: brute force in ns per pixel and primitive (the cost of one \
         ray–primitive test, shadow ray included), the k-d tree in µs per pixel.\n"
    );
    table_head(
        &mut md,
        "scene | primitives | GPU ms | CPU ms | GPU brute ms | rows | CPU kernel k-d ms | CPU kernel brute ms (extrap.) | speed-up | brute ns/(pixel·prim) | k-d µs/pixel",
        "lrrrrrrrrrr",
    );
    for r in rows {
        let traced = (r.row_step / 2..H).step_by(r.row_step as usize).count();
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {:.0}× | {:.2} | {:.2} |",
            r.name,
            fmt_int(r.prims),
            r.gpu_ms.cell(1),
            r.cpu_ms.fmt(1),
            r.gpu_brute_ms.cell(1),
            if r.row_step == 1 {
                "all".to_string()
            } else {
                format!("{traced} (every {})", r.row_step)
            },
            r.kernel_kd_ms.fmt(2),
            r.kernel_brute_ms.fmt(1),
            r.kernel_brute_ms.median / r.kernel_kd_ms.median,
            r.kernel_brute_ms.median * 1e6 / (W as f64 * H as f64 * r.prims as f64),
            r.kernel_kd_ms.median * 1e3 / (W as f64 * H as f64)
        );
    }
    let _ = writeln!(md, "\n![render time](render_time.svg)\n\n![speed-up](speedup.svg)\n");

    let _ = writeln!(md, "## Against the original report\n");
    let _ = writeln!(
        md,
        "The original report's figures (its own machine and scenes; different renderer settings) next to the closest scene here.\n"
    );
    table_head(
        &mut md,
        "original scene | original figures | here | build ms | GPU ms | CPU ms",
        "lllrrr",
    );
    for (orig, figs, ours) in [
        (
            "humanoid (106 objects)",
            "build 95 ms, render 37 s, unaccelerated 79 s",
            "dragknob",
        ),
        ("teddy (3,203)", "unaccelerated 2181 s", "cow"),
        ("bunny (69,676)", "build 4.6 s, render 49.9 s", "bunny00"),
        ("dragon (100k)", "build 10.9 s, render 139 s", "refined_elephant"),
    ] {
        if let Some(r) = rows.iter().find(|r| r.name == ours) {
            let _ = writeln!(
                md,
                "| {orig} | {figs} | {ours} ({}) | {:.1} | {} | {:.1} |",
                fmt_int(r.prims),
                r.build_ms.median,
                r.gpu_ms.cell(1),
                r.cpu_ms.median
            );
        }
    }

    if let Some(t) = tp {
        let _ = writeln!(
            md,
            "\n## Ray throughput ({}, {} primitives)\n",
            t.scene,
            fmt_int(t.prims)
        );
        let _ = writeln!(
            md,
            "CPU: `SceneQuery::intersect`/`occluded` over rayon on all cores, prebuilt ray sets: {} jittered \
             primary rays ({}×{}), {} shadow rays (primary hits → light centre, any-hit), {} random rays \
             (origins uniform in the model's bounds, uniform directions; closest hit).\n",
            fmt_int(t.counts.0),
            t.image.0,
            t.image.1,
            fmt_int(t.counts.1),
            fmt_int(t.counts.2)
        );
        table_head(&mut md, "backend | rays | Mrays/s", "llr");
        let _ = writeln!(md, "| CPU | primary | {} |", t.cpu_primary.fmt(2));
        let _ = writeln!(md, "| CPU | shadow | {} |", t.cpu_shadow.fmt(2));
        let _ = writeln!(md, "| CPU | random | {} |", t.cpu_random.fmt(2));
        match &t.gpu {
            Ok(g) => {
                let _ = writeln!(
                    md,
                    "| GPU | primary only (render, no lights) | {} |",
                    g.render_primary.fmt(2)
                );
                let _ = writeln!(
                    md,
                    "| GPU | primary + shadow (render, 1 point light) | {} |",
                    g.render_shadow.fmt(2)
                );
                let _ = writeln!(
                    md,
                    "| GPU | shadow (estimate: Δrays / Δ median time of the two; Δt includes the point-light code) | {} |",
                    g.shadow_estimate.map_or("n/a".into(), |v| format!("{v:.2}"))
                );
                let (kp, kr) = match &g.kernel {
                    Ok((p, r)) => (p.fmt(2), r.fmt(2)),
                    Err(e) => (e.clone(), e.clone()),
                };
                let _ = writeln!(md, "| GPU | primary (ray kernel) | {kp} |");
                let _ = writeln!(md, "| GPU | random (ray kernel) | {kr} |");
                let _ = writeln!(
                    md,
                    "\nGPU renders: 320×240, {} spp, max depth 1 (rays counted by the renderer / `render()` time, \
                     including dispatch and read-back overhead). GPU ray kernel: `GpuRenderer::trace_rays` on the \
                     CPU's primary and random ray sets, closest hit, traversal alone (no camera, no shading), \
                     including the hits' read-back but not the rays' upload.",
                    t.gpu_spp
                );
            }
            Err(e) => {
                let _ = writeln!(md, "| GPU | all | {e} |");
            }
        }
    }

    write_peers(&mut md, tp.map(|t| &t.peers));
    let _ = writeln!(md, "\n## Targets\n");
    table_head(&mut md, "target | measured | met?", "lll");
    match rows.iter().find(|r| r.name == "bunny00") {
        Some(r) => {
            let _ = writeln!(
                md,
                "| bunny00 build ≤ 50 ms single-threaded | {} ms (binned: {} ms) | {} |",
                r.build_ms.fmt(1),
                r.binned_ms.fmt(1),
                verdict(r.build_ms.order_to(50.0), Order::Below)
            );
        }
        None => {
            let _ = writeln!(
                md,
                "| bunny00 build ≤ 50 ms single-threaded | not measured in this run | — |"
            );
        }
    }
    write_peer_target(&mut md, tp.map(|t| &t.peers));
    match exponent {
        Some(e) if rows.iter().any(|r| r.prims >= 1_000_000) => {
            let _ = writeln!(
                md,
                "| build time exponent ≤ 1.15 over 10k–1.2M | {e:.3} | {} |",
                yes_no(e <= 1.15)
            );
        }
        Some(e) => {
            let _ = writeln!(
                md,
                "| build time exponent ≤ 1.15 over 10k–1.2M | {e:.3} (no 1.2M scene in this run) | — |"
            );
        }
        None => {
            let _ = writeln!(
                md,
                "| build time exponent ≤ 1.15 over 10k–1.2M | not measured in this run | — |"
            );
        }
    }
    let target = "GPU bunny 320×240 16 spp, one area light, direct lighting ≤ 0.12 s (`scenes/bunny_direct.toml`)";
    match bunny {
        Some(Ok((_, s))) => {
            let _ = writeln!(
                md,
                "| {target} | {} ms | {} |",
                s.fmt(1),
                verdict(s.order_to(120.0), Order::Below)
            );
        }
        Some(Err(e)) => {
            let _ = writeln!(md, "| {target} | {e} | — |");
        }
        None => {
            let _ = writeln!(md, "| {target} | not measured in this run | — |");
        }
    }
    if let Some(Ok((_, s))) = bunny_full {
        let _ = writeln!(
            md,
            "| (for comparison, not a target) `scenes/bunny.toml`: five spheres of every material, max depth 8, 3×3 light samples | {} ms | — |",
            s.fmt(1)
        );
    }
    super::targets::write_section(&mut md, targets);
    write(
        "targets.json",
        &(serde_json::to_string_pretty(targets).expect("targets serialize") + "\n"),
    )?;
    write_specialization(&mut md, special);
    write_path(&mut md, path);
    let _ = writeln!(
        md,
        "\nFiles: build.csv, render.csv, throughput.csv, targets.json, build_time.svg, render_time.svg, speedup.svg."
    );
    if let Some(r) = rows.first() {
        let _ = writeln!(md, "\nMesh sources: {} …", r.source);
    }
    write("report.md", &md)?;
    Ok(out.join("report.md"))
}

/// The "met?" cell of a target whose figure must lie `want` (above or
/// below) a limit or a peer's figure, from how their min–max ranges lie
/// ([`Summary::order`]): "yes", "**no**", or, where the ranges overlap,
/// that the comparison is within the noise of these runs.
pub fn verdict(order: Order, want: Order) -> &'static str {
    match order {
        Order::Overlap => "within noise (the min–max ranges overlap)",
        o if o == want => "yes",
        _ => "**no**",
    }
}

/// The report's opening paragraph: how it was made and what its figures
/// are. Every word of `report.md` comes from this module; nothing in it is
/// edited by hand (issue 17: a hand-written preface had picked one of
/// several runs).
pub fn preface(opts: &BenchOptions, date: &str) -> String {
    let runs = opts.runs;
    format!(
        "Written by `kdray bench` on {date} (UTC), entirely: no line of this file is edited by hand. It is \
         regenerated with `cargo run --release --features peers -- bench --peers --out docs/bench` (this run's own \
         command, machine and load are listed below). Each timing is the median (min–max) of runs timed one by one, \
         every run kept, none picked: {runs} (`--runs`) for the build and render tables and the build target; {} for \
         the ray throughput, the peers and the GPU scene targets. The shader specialization section is the \
         exception: it times each pipeline build once (from an empty shader cache) and gives the fastest of {} \
         renders. A cell with one figure gives the median (or the only run). A target's verdict compares the whole \
         min–max range with the target: where the range includes the limit, or overlaps the peer's range, the \
         verdict says the comparison is within the noise of these runs. Other processes share the machine, so \
         figures differ between reports by more than one report's ranges show.",
        runs.max(3),
        runs.max(2)
    )
}

/// The binary's build: profile, cargo features and version.
pub(super) fn build_description() -> String {
    format!(
        "kdray {}, {}, features: {}",
        env!("CARGO_PKG_VERSION"),
        if cfg!(debug_assertions) {
            "debug assertions on (not a `--release` build: timings are not representative)"
        } else {
            "release build"
        },
        if cfg!(feature = "peers") { "peers" } else { "none" }
    )
}

/// The peer comparison's line in the targets table.
pub(super) fn write_peer_target(md: &mut String, peers: Option<&Result<PeerTable, String>>) {
    let what = "CPU primary-ray throughput ≥ obvhs BVH on the same rays";
    match peers {
        None => {
            let _ = writeln!(md, "| {what} | not measured in this run | — |");
        }
        Some(Err(e)) => {
            let _ = writeln!(md, "| {what} | {e} | — |");
        }
        #[allow(unreachable_patterns)]
        Some(Ok(f)) => {
            #[cfg(feature = "peers")]
            {
                let (kd, bvh) = (&f.rows[0].primary_mrays, &f.rows[1].primary_mrays);
                let ratio = kd.median / bvh.median.max(1e-12);
                // ≥: a tie within the ranges is not a loss, but it is no
                // win either; say so rather than let noise decide.
                let _ = writeln!(
                    md,
                    "| {what} | {} vs {} Mrays/s (medians: {ratio:.2}×) | {} |",
                    kd.fmt(2),
                    bvh.fmt(2),
                    verdict(kd.order(bvh), Order::Above)
                );
            }
            #[cfg(not(feature = "peers"))]
            match *f {}
        }
    }
}

/// The "Peers" section of the report (only with `--peers`).
#[cfg(feature = "peers")]
pub(super) fn write_peers(md: &mut String, peers: Option<&Result<PeerTable, String>>) {
    let Some(Ok(f)) = peers else {
        return;
    };
    let runs = f.rows[0].build_ms.n;
    let _ = writeln!(
        md,
        "\n## Peers ({} triangles, single-threaded)\n\nThe model's triangles only; the primary rays above at every other \
         pixel in x and y (the whole view at half resolution) and as many of the random rays, closest hit, one thread on \
         each side; median (min–max) of {runs} runs, each timed on its own. Agreement (hit/miss and distance within 1e-4 \
         relative): {} of {} rays ({:.3} %); the triangle tests differ on exact edge hits.\n",
        f.triangles,
        f.agree,
        f.total,
        100.0 * f.agree as f64 / f.total.max(1) as f64
    );
    table_head(md, "structure | build ms | primary Mrays/s | random Mrays/s", "lrrr");
    for r in &f.rows {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} |",
            r.name,
            r.build_ms.fmt(1),
            r.primary_mrays.fmt(2),
            r.random_mrays.fmt(2)
        );
    }
    let (kd, bvh) = (&f.rows[0], &f.rows[1]);
    let overlap = |a: &Summary, b: &Summary| match a.order(b) {
        Order::Overlap => " (ranges overlap)",
        _ => "",
    };
    let _ = writeln!(
        md,
        "\nRatios of the medians, k-d tree / obvhs: build time {:.2}{}, primary throughput {:.2}{}, random throughput {:.2}{}.",
        kd.build_ms.median / bvh.build_ms.median.max(1e-9),
        overlap(&kd.build_ms, &bvh.build_ms),
        kd.primary_mrays.median / bvh.primary_mrays.median.max(1e-12),
        overlap(&kd.primary_mrays, &bvh.primary_mrays),
        kd.random_mrays.median / bvh.random_mrays.median.max(1e-12),
        overlap(&kd.random_mrays, &bvh.random_mrays)
    );
}

#[cfg(not(feature = "peers"))]
pub(super) fn write_peers(_: &mut String, _: Option<&Result<PeerTable, String>>) {}

/// The "Shader specialization" section of the report.
pub(super) fn write_specialization(md: &mut String, special: &Result<Vec<SpecializationFigures>, String>) {
    let _ = writeln!(md, "\n## Shader specialization\n");
    let figs = match special {
        Ok(f) => f,
        Err(e) => {
            let _ = writeln!(md, "Not measured: {e}");
            return;
        }
    };
    let _ = writeln!(
        md,
        "Each scene's own kernel (only the features it uses, `FeatureSet`) against the all-features kernel, \
         same scene, same settings. Build times are from scratch: compose + naga validation, \
         `create_shader_module`, `create_compute_pipeline` and one empty dispatch (the driver's compile: \
         llvmpipe compiles at the first dispatch; `kdray bench` starts Mesa's shader cache empty unless \
         `MESA_SHADER_CACHE_DIR` is set). Render: best of the runs, \
         the two kernels interleaved. *max |Δ|*: largest per-channel difference between the two images.\n"
    );
    table_head(
        md,
        "scene | features | compose ms (spec / all) | module ms | pipeline ms | pipeline ratio | render ms (spec / all) | render ratio | max abs diff",
        "llrrrrrrr",
    );
    for f in figs {
        let (s, a) = (&f.specialized_build, &f.all_build);
        let _ = writeln!(
            md,
            "| {} | {} | {:.1} / {:.1} | {:.1} / {:.1} | {:.0} / {:.0} | {:.2}× | {:.1} / {:.1} | {:.2}× | {:.1e} |",
            f.scene,
            f.features.names().join(", "),
            s.compose_ms,
            a.compose_ms,
            s.module_ms,
            a.module_ms,
            s.pipeline_ms,
            a.pipeline_ms,
            f.pipeline_ratio(),
            f.specialized_render_ms,
            f.all_render_ms,
            f.render_ratio(),
            f.max_abs_diff
        );
    }
}

/// The "Path-traced scenes" section of the report.
fn write_path(md: &mut String, figs: &[super::path::PathFigures]) {
    let _ = writeln!(md, "\n## Path-traced scenes (`integrator = \"path\"`)\n");
    if figs.is_empty() {
        let _ = writeln!(md, "Not measured (no scene found).");
        return;
    }
    let _ = writeln!(
        md,
        "Both backends at the same settings trace the same rays (the GPU's image is the CPU's to rounding, \
         `tests/gpu_path.rs`). Render ms: median (min–max) over the runs; Mrays/s: camera, bounce and shadow \
         rays at the median.\n"
    );
    table_head(
        md,
        "scene | primitives | size, spp, max_depth | GPU ms | GPU Mrays/s | CPU ms | CPU Mrays/s",
        "lrlrrrr",
    );
    let cells = |r: &Result<super::path::BackendFigures, String>| match r {
        Ok(f) => (f.ms.fmt(1), format!("{:.2}", f.mrays_per_s)),
        Err(e) => (e.clone(), "—".into()),
    };
    for f in figs {
        let ((gm, gr), (cm, cr)) = (cells(&f.gpu), cells(&f.cpu));
        let s = &f.settings;
        let _ = writeln!(
            md,
            "| {} | {} | {}×{}, {}, {} | {gm} | {gr} | {cm} | {cr} |",
            f.scene,
            fmt_int(f.prims),
            s.width,
            s.height,
            s.spp,
            s.max_depth
        );
    }
}

pub(super) fn yes_no(b: bool) -> &'static str {
    if b { "yes" } else { "**no**" }
}
