//! The WGSL BSDF seam (`shaders/bsdf.wgsl`, `shaders/microfacet.wgsl`)
//! against its Rust twin (`cpu::bsdf`, `cpu::microfacet`), value by value,
//! through the probe kernel (`gpu::probe`): for many materials, frames and
//! direction pairs — diffuse, glossy, smooth and rough metal, mirror and
//! glass; roughness from 1e-4 to 1; IOR 1.0001, 1.5 and 3; grazing `wo`
//! (cos 1e-6); shading normals tilted far from the geometric one, some
//! facing away from `wo` — `eval`, `pdf` and `sample` (direction, weight,
//! density, flags, η, and the count of random numbers drawn) agree.
//!
//! Why value by value: an image test averages the BSDF over many
//! directions, so a twin that is wrong on a small set of them (a grazing
//! branch, a back-facing frame, the transmission side) can pass it.
//!
//! Tolerances (observed on lavapipe, printed by the test): the two sides
//! run the same operations on the same f32 inputs; they differ where the
//! driver's `sqrt`, division, `pow`, `cos` and `sin` round differently
//! from Rust's, and where the driver fuses multiply-adds. That moves a
//! result by a few ulp, except where the BSDF itself is ill-conditioned:
//! a lobe of α ≤ 1e-4 (roughness ≤ 1e-2) evaluated off its peak changes by
//! orders of magnitude for a 1-ulp change of its half vector, so `eval` and
//! `pdf` there are compared only for being finite and non-negative on both
//! sides; everywhere else they agree to [`REL`]. Sampled directions agree
//! to [`ANGLE`] radians; a sample that exists on one side only is allowed
//! only where the CPU's accept/reject decision was within rounding of its
//! boundary ([`MARGIN`]), and must be rare.
//!
//! Deliberate break tried for pbr transmission: the WGSL thin-walled
//! lobe weighted by `1 − T` instead of `T` (CPU intact): 725 failing
//! cases, eval and sample weight off by up to 100 %.
//!
//! Deliberate break tried for pbr (`shaders/pbr.wgsl`): the Fresnel
//! terms of `pbr_eval` at `lo.z` instead of `lo·h` (with the CPU's pbr
//! density broken as well): 2,407 failing cases, eval differing by up to
//! 95 %.
//!
//! GPU tests fail, never skip, without an adapter (lavapipe in CI).

mod support;

use kdray::cpu::SceneHit;
use kdray::cpu::bsdf;
use kdray::gpu::arrays::gpu_material;
use kdray::gpu::probe::{GpuBsdfProbe, GpuBsdfResult, probe_bsdf};
use kdray::math::Vec3;
use kdray::rng::{SampleStream, hash4, to_unit_float};
use kdray::scene::{Bsdf, Material};

/// Relative agreement of `eval`, `pdf` and the sample weight and density
/// where the BSDF is well conditioned. Observed worst on lavapipe (printed):
/// eval 6.8e-5, pdf 7.4e-5, sample weight or density 2.9e-4 (the driver's
/// `cos`/`sin`/`pow` rounding, amplified by a steep lobe at roughness 0.1).
/// 2e-3 is 7× that, for another driver's functions, and still 25× below
/// the smallest formula error the test is meant to catch (a cosine
/// dropped, a Fresnel term at the wrong angle: ≥ 5 %).
const REL: f64 = 2e-3;

/// Sampled directions agree to this angle (rad). Observed worst on
/// lavapipe: 2.5e-5 (the sampled microfacet normal's `cos`/`sin`); 1e-4.
const ANGLE: f64 = 1e-4;

/// A sample may exist on one side only when the quantity the CPU tested
/// (the sampled direction's cosine against the shading or geometric
/// normal) is within this of zero.
const MARGIN: f32 = 1e-4;

/// Random unit vector number `k` of stream `s`.
fn unit(s: u32, k: u32) -> Vec3 {
    let u = |d| to_unit_float(hash4(s, k, d, 77));
    let z = 1.0 - 2.0 * u(0);
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = 2.0 * std::f32::consts::PI * u(1);
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// The materials probed (name, BSDF).
fn materials() -> Vec<(&'static str, Bsdf)> {
    let mut m = vec![
        (
            "diffuse",
            Bsdf::Diffuse {
                albedo: Vec3::new(0.7, 0.5, 0.3),
            },
        ),
        (
            "glossy 20",
            Bsdf::Glossy {
                albedo: Vec3::splat(0.3),
                specular: Vec3::splat(0.6),
                exponent: 20.0,
            },
        ),
        (
            "glossy 1000",
            Bsdf::Glossy {
                albedo: Vec3::splat(0.1),
                specular: Vec3::splat(0.8),
                exponent: 1000.0,
            },
        ),
        ("metal", Bsdf::smooth_metal(Vec3::new(0.9, 0.6, 0.5), true)),
        ("mirror", Bsdf::smooth_metal(Vec3::splat(0.8), false)),
        ("glass", Bsdf::smooth_glass(1.5, Vec3::new(0.9, 1.0, 0.95))),
    ];
    for r in [1e-4, 0.1, 0.5, 1.0] {
        m.push((
            "rough metal",
            Bsdf::Metal {
                reflectance: Vec3::new(0.95, 0.64, 0.54),
                fresnel: true,
                roughness: r,
            },
        ));
        m.push((
            "rough glass",
            Bsdf::Glass {
                ior: 1.5,
                tint: Vec3::new(1.0, 0.9, 0.8),
                roughness: r,
            },
        ));
    }
    m.push((
        "rough mirror",
        Bsdf::Metal {
            reflectance: Vec3::splat(0.9),
            fresnel: false,
            roughness: 0.3,
        },
    ));
    // glTF's metallic-roughness BRDF (`cpu::pbr`, `shaders/pbr.wgsl`):
    // dielectric, half metal and metal; roughness 0 (the narrowest GGX
    // lobe) to 1; IOR 1 (no specular: only the diffuse lobe), 1.5 and 3;
    // a black base colour (only the dielectric's specular lobe).
    for (metallic, r, ior) in [
        (0.0, 0.0, 1.5),
        (0.0, 0.1, 1.5),
        (0.0, 0.5, 3.0),
        (0.0, 1.0, 1.0),
        (0.5, 0.3, 1.5),
        (1.0, 1e-4, 1.5),
        (1.0, 0.6, 1.5),
    ] {
        m.push((
            "pbr",
            Bsdf::Pbr {
                base_color: Vec3::new(0.9, 0.6, 0.3),
                metallic,
                roughness: r,
                ior,
                transmission: 0.0,
                thin_walled: true,
            },
        ));
    }
    m.push((
        "pbr black",
        Bsdf::Pbr {
            base_color: Vec3::ZERO,
            metallic: 0.0,
            roughness: 0.4,
            ior: 1.5,
            transmission: 0.0,
            thin_walled: true,
        },
    ));
    // KHR_materials_transmission: thin-walled (transmission 0.5 and 1,
    // roughness 0 to 1, half metallic), and the volume's refracting
    // dielectric mixed in (IOR 1.5 and 1.33).
    for (t, r, metallic, thin, ior) in [
        (1.0, 0.0, 0.0, true, 1.5),
        (1.0, 0.1, 0.0, true, 1.5),
        (0.5, 0.5, 0.0, true, 1.5),
        (0.8, 0.3, 0.4, true, 1.5),
        (1.0, 0.3, 0.0, false, 1.5),
        (0.5, 0.6, 0.2, false, 1.33),
    ] {
        m.push((
            if thin {
                "pbr thin transmission"
            } else {
                "pbr volume transmission"
            },
            Bsdf::Pbr {
                base_color: Vec3::new(0.9, 0.6, 0.3),
                metallic,
                roughness: r,
                ior,
                transmission: t,
                thin_walled: thin,
            },
        ));
    }
    for ior in [1.0001, 3.0] {
        m.push((
            "rough glass ior",
            Bsdf::Glass {
                ior,
                tint: Vec3::ONE,
                roughness: 0.3,
            },
        ));
    }
    m
}

fn roughness(b: &Bsdf) -> f32 {
    match *b {
        Bsdf::Metal { roughness, .. } | Bsdf::Glass { roughness, .. } | Bsdf::Pbr { roughness, .. } => roughness,
        _ => 1.0,
    }
}

/// One case: the material, its hit frame and the two directions.
struct Case {
    name: &'static str,
    bsdf: Bsdf,
    hit: SceneHit,
    wo: Vec3,
    wi: Vec3,
    pixel: u32,
    /// Values are compared (not only checked finite): the BSDF is well
    /// conditioned here (see the module doc).
    conditioned: bool,
}

/// `per` cases of every material: geometric normals anywhere, `wo` on their
/// side (grazing at cos 1e-6 one case in eight), shading normals equal to
/// the geometric one, tilted by up to ~60°, or turned so far that `wo` is
/// behind them; `wi` anywhere, or the mirror direction of `wo` (where a
/// narrow lobe has its value).
fn cases(per: u32) -> Vec<Case> {
    let mut out = Vec::new();
    for (mi, (name, bsdf)) in materials().into_iter().enumerate() {
        for k in 0..per {
            let s = mi as u32 * 100_000 + k;
            let n_g = unit(s, 0);
            let mut wo = unit(s, 1);
            if wo.dot(n_g) < 0.0 {
                wo = -wo;
            }
            if k % 8 == 1 {
                // Grazing: cos(wo, n_g) = 1e-6.
                let t = (wo - n_g * wo.dot(n_g)).normalize();
                wo = (t + n_g * 1e-6).normalize();
            }
            let n_s = match k % 4 {
                0 | 1 => n_g,
                2 => (n_g + 0.8 * unit(s, 2)).normalize_or(n_g),
                _ => (n_g - 1.5 * wo).normalize_or(n_g),
            };
            let n_s = if n_s.dot(n_g) < 0.0 { -n_s } else { n_s };
            let thin = matches!(bsdf, Bsdf::Pbr { transmission, .. } if transmission > 0.0);
            let wi = if k % 5 == 0 {
                2.0 * wo.dot(n_s) * n_s - wo
            } else if thin && k % 5 == 3 {
                // Straight through: where a thin-walled lobe of a flat
                // shading normal has its value.
                -wo
            } else {
                unit(s, 3)
            };
            // Ill-conditioned: a lobe of α ≤ 1e-4; a grazing `wo`, where the
            // Blinn-Phong density's 1/(wo·h) and the microfacet Jacobians
            // turn a 1-ulp change into any; glass of index ~1, whose
            // refraction Jacobian 1/(wi·m + η wo·m)² cancels (wi ≈ −wo).
            let near_one = matches!(bsdf, Bsdf::Glass { ior, .. } if (ior - 1.0).abs() < 0.01);
            let conditioned = roughness(&bsdf) >= 0.1 && k % 8 != 1 && !near_one;
            out.push(Case {
                conditioned,
                name,
                bsdf,
                hit: SceneHit {
                    t: 1.0,
                    prim: 0,
                    material: 0,
                    n_geom: n_g,
                    n_shading: n_s,
                    front_face: k % 3 != 0,
                    p_err: 0.0,
                    uv: None,
                },
                wo,
                wi,
                pixel: s,
            });
        }
    }
    out
}

fn probe_of(c: &Case) -> GpuBsdfProbe {
    let m = gpu_material(&Material::new("probe", c.bsdf));
    GpuBsdfProbe {
        n_s: c.hit.n_shading.to_array(),
        n_g: c.hit.n_geom.to_array(),
        front: c.hit.front_face as u32,
        wo: c.wo.to_array(),
        wi: c.wi.to_array(),
        pixel: c.pixel,
        sample: 3,
        ..GpuBsdfProbe::new(&m)
    }
}

/// The largest per-channel relative difference `|a − b| / max(|a|, |b|)`
/// (channels where both are below 1e-30 left out).
fn rel_diff(a: Vec3, b: Vec3) -> f64 {
    let mut worst = 0.0f64;
    for (x, y) in a.to_array().into_iter().zip(b.to_array()) {
        let (x, y) = (x as f64, y as f64);
        let scale = x.abs().max(y.abs());
        if scale < 1e-30 {
            continue;
        }
        worst = worst.max((x - y).abs() / scale);
    }
    worst
}

#[test]
fn wgsl_bsdf_matches_the_rust_bsdf_value_by_value() {
    let ctx = support::context();
    let cases = cases(400);
    let probes: Vec<GpuBsdfProbe> = cases.iter().map(probe_of).collect();
    let gpu: Vec<GpuBsdfResult> = probe_bsdf(&ctx, &probes).unwrap();
    assert_eq!(gpu.len(), cases.len());
    let (mut worst_f, mut worst_pdf, mut worst_w, mut worst_angle) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut one_sided = 0usize;
    let mut sampled = 0usize;
    let mut failures = Vec::new();
    for (i, (c, g)) in cases.iter().zip(&gpu).enumerate() {
        let what = format!("case {i} ({} {:?})", c.name, c.bsdf);
        let f = bsdf::eval(&c.bsdf, &c.hit, c.wo, c.wi);
        let pdf = bsdf::pdf(&c.bsdf, &c.hit, c.wo, c.wi);
        let (gf, gpdf) = (Vec3::from(g.f), g.pdf);
        for (label, x) in [
            ("cpu f", f.max_element()),
            ("gpu f", gf.max_element()),
            ("cpu pdf", pdf),
            ("gpu pdf", gpdf),
        ] {
            if !x.is_finite() || x < 0.0 || gf.min_element() < 0.0 || f.min_element() < 0.0 {
                failures.push(format!(
                    "{what}: {label} not finite and non-negative: cpu f {f} pdf {pdf}, gpu f {gf} pdf {gpdf}"
                ));
            }
        }
        let conditioned = c.conditioned;
        if conditioned {
            let ef = rel_diff(f, gf);
            let ep = rel_diff(Vec3::splat(pdf), Vec3::splat(gpdf));
            worst_f = worst_f.max(ef);
            worst_pdf = worst_pdf.max(ep);
            if ef > REL || ep > REL {
                failures.push(format!("{what}: eval/pdf cpu {f} {pdf} gpu {gf} {gpdf}"));
            }
        }
        let mut rng = SampleStream::new(c.pixel, 3, 0);
        let s = bsdf::sample(&c.bsdf, &c.hit, c.wo, &mut rng);
        if rng.dimension() != g.dims {
            failures.push(format!("{what}: cpu drew {} numbers, gpu {}", rng.dimension(), g.dims));
        }
        match (s, g.ok != 0) {
            (Some(s), true) => {
                sampled += 1;
                let gw = Vec3::from(g.wi);
                let angle = (s.wi.as_dvec3().cross(gw.as_dvec3()).length()).asin();
                worst_angle = worst_angle.max(angle);
                let ew = rel_diff(s.weight, Vec3::from(g.weight));
                let eps = rel_diff(Vec3::splat(s.pdf), Vec3::splat(g.sample_pdf));
                if conditioned {
                    worst_w = worst_w.max(ew.max(eps));
                }
                let flags = (s.delta as u32) | (s.transmission as u32) << 1;
                if angle > ANGLE || (conditioned && (ew > REL || eps > REL)) || flags != g.flags || s.eta != g.eta {
                    failures.push(format!(
                        "{what}: sample cpu {s:?}, gpu wi {gw} weight {:?} pdf {} flags {} eta {}",
                        g.weight, g.sample_pdf, g.flags, g.eta
                    ));
                }
                if !s.weight.is_finite() || s.weight.min_element() < 0.0 || s.pdf.is_nan() || s.pdf <= 0.0 {
                    failures.push(format!("{what}: cpu sample weight {} pdf {}", s.weight, s.pdf));
                }
            }
            (None, false) => {}
            (cpu, _) => {
                // One side only: allowed where a cosine the CPU tested is
                // within rounding of zero (the direction grazes a normal).
                let wi = cpu.map_or(Vec3::from(g.wi), |s| s.wi);
                let m = wi.dot(c.hit.n_geom).abs().min(wi.dot(c.hit.n_shading).abs());
                if m > MARGIN {
                    failures.push(format!(
                        "{what}: sample on one side only: cpu {cpu:?}, gpu ok {} wi {:?}",
                        g.ok, g.wi
                    ));
                }
                one_sided += 1;
            }
        }
        // A sample must leave on the side its flags say, by both normals.
        if let Some(s) = s {
            let side = if s.transmission { -1.0 } else { 1.0 };
            if s.wi.dot(c.hit.n_geom) * side <= 0.0 {
                failures.push(format!("{what}: cpu sample on the wrong side of the surface: {s:?}"));
            }
        }
    }
    println!(
        "{} cases, {sampled} sampled on both sides, {one_sided} on one side only; worst relative eval {worst_f:.2e}, \
         pdf {worst_pdf:.2e}, sample weight/pdf {worst_w:.2e}; worst angle {worst_angle:.2e} rad",
        cases.len()
    );
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures[..failures.len().min(20)].join("\n")
    );
    assert!(
        one_sided * 1000 <= cases.len(),
        "{one_sided} samples exist on one side only"
    );
    assert!(sampled * 2 > cases.len(), "too few samples to compare: {sampled}");
}
