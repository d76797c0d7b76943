//! Every BSDF's sampling routine against its own density
//! (`cpu::bsdf::sample` against `cpu::bsdf::pdf`), as pbrt-v4's and
//! Mitsuba 3's BSDF tests check theirs:
//!
//! - **χ² goodness of fit**: the directions of [`SAMPLES`] samples are
//!   histogrammed over (θ, φ) (16 bands of θ, 32 sectors of φ, z = the
//!   shading normal) and compared with the density integrated over each
//!   cell (adaptive Simpson, `support::chi2`); cells expecting fewer than 5
//!   samples are pooled. Each test passes at the Sidak-corrected
//!   significance of 1 % over all of them, so a correct sampler fails the
//!   whole file with probability 1 % for a random seed (the seeds are
//!   fixed: it passes or fails deterministically; printed p-values show
//!   the margin).
//! - **The density integrates to the fraction sampled**: the integral of
//!   `pdf` over the sphere equals the fraction of draws that returned a
//!   direction, within 5 binomial standard deviations (plus the
//!   quadrature's error, 1e-4).
//! - **The sample weights average to the albedo**: the mean of
//!   `f·|cos|/pdf` over the draws (0 for a draw without a direction)
//!   equals `∫ f |cos θ_i| dω` by quadrature of `eval`, within 5 standard
//!   errors (plus 2e-4 for the quadrature): what a sample whose density is
//!   not `pdf`'s (kept where `pdf` drops its lobe) biases, even when it is
//!   too rare to move the histogram.
//!
//! Power: with 200,000 samples a cell expecting `e` counts detects a
//! relative density error `δ` once `δ² e` is of the order of the critical
//! χ² increment; for the cells of a lobe (e ≈ 10⁴) that is δ ≈ 3 %, and a
//! density wrong over a whole lobe by 1 % moves the integral check by
//! ≈ 1 % (≈ 9 σ where the fraction is near 1/2). Deliberate breaks tried:
//! the Blinn-Phong half-vector density without its `1/(4 wo·h)` Jacobian
//! (p ≈ 0 in every glossy test), the visible-normal sampler's cap with
//! `1 + wh.z` → `1 − wh.z` (p ≈ 0 in every rough metal and glass test),
//! pbr's density without the diffuse lobe's `1 − p_s` (p ≤ 1.6e-153,
//! integral 1.07–1.94 and the mean weight off in all nine pbr tests).
//! Not detected at this power: the glossy sample kept where `wo·h ≤ 0`
//! (issue 30's second bug; fixed in `bsdf::sample_lobes`): it can only
//! happen behind a back-facing shading normal, in a sliver of directions
//! (the two back-facing configurations moved by 1–2 σ with it).
//!
//! pbr transmission (`KHR_materials_transmission`): the thin-walled
//! lobe's density with the half vector of the unmirrored `wi`: p = 0 and
//! the integral and mean weight off (e.g. integral 0.078 for 0.624 of the
//! draws) in all eight thin-walled tests, the volume ones unchanged.
//!
//! Configurations: diffuse; glossy (exponents 20 and 200) at near-normal,
//! oblique and grazing incidence; rough metal (Schlick) and mirror at
//! roughness 0.15–1 at normal, oblique and grazing incidence; rough glass
//! (IOR 1.5 from both sides, so total internal reflection occurs, and 3
//! and 1.33) at roughness 0.3–1; glossy behind a back-facing shading
//! normal (on a geometric normal `wo` is above).

mod support;

use kdray::cpu::SceneHit;
use kdray::cpu::bsdf;
use kdray::math::Vec3;
use kdray::rng::SampleStream;
use kdray::scene::Bsdf;
use rayon::prelude::*;
use support::chi2;

/// Samples per test.
const SAMPLES: usize = 200_000;
/// θ bands of the histogram (φ has twice as many sectors).
const THETA_RES: usize = 16;

/// A frame with the shading normal +z and the geometric one `n_g`;
/// `front`: `wo` comes from outside.
fn hit(front: bool, n_g: Vec3) -> SceneHit {
    SceneHit {
        t: 1.0,
        prim: 0,
        material: 0,
        n_geom: n_g,
        n_shading: Vec3::Z,
        front_face: front,
        p_err: 0.0,
        uv: None,
    }
}

struct Config {
    name: String,
    bsdf: Bsdf,
    front: bool,
    /// The polar angle of `wo` (rad).
    theta_o: f64,
    /// The geometric normal (the shading normal is +z).
    n_g: Vec3,
}

fn configs() -> Vec<Config> {
    let mut v = Vec::new();
    let mut add = |name: &str, bsdf: Bsdf, front: bool, thetas: &[f64]| {
        for &t in thetas {
            v.push(Config {
                name: format!("{name}, theta_o {t}"),
                bsdf,
                front,
                theta_o: t,
                n_g: Vec3::Z,
            });
        }
    };
    add(
        "diffuse",
        Bsdf::Diffuse {
            albedo: Vec3::new(0.8, 0.5, 0.2),
        },
        true,
        &[0.3, 1.3],
    );
    for e in [20.0, 200.0] {
        add(
            &format!("glossy {e}"),
            Bsdf::Glossy {
                albedo: Vec3::splat(0.3),
                specular: Vec3::splat(0.6),
                exponent: e,
            },
            true,
            &[0.2, 1.0, 1.5],
        );
    }
    for r in [0.15, 0.3, 0.6, 1.0] {
        add(
            &format!("rough metal {r}"),
            Bsdf::Metal {
                reflectance: Vec3::new(0.95, 0.64, 0.54),
                fresnel: true,
                roughness: r,
            },
            true,
            &[0.0, 0.7, 1.45],
        );
    }
    add(
        "rough mirror 0.4",
        Bsdf::Metal {
            reflectance: Vec3::splat(0.9),
            fresnel: false,
            roughness: 0.4,
        },
        true,
        &[0.5],
    );
    for r in [0.3, 0.6, 1.0] {
        for front in [true, false] {
            add(
                &format!("rough glass 1.5 {r} {}", if front { "outside" } else { "inside" }),
                Bsdf::Glass {
                    ior: 1.5,
                    tint: Vec3::ONE,
                    roughness: r,
                },
                front,
                &[0.2, 1.0, 1.45],
            );
        }
    }
    // glTF's metallic-roughness BRDF: the lobe mixture (GGX visible
    // normals with the Fresnel-estimated probability, cosine otherwise).
    for (metallic, r, thetas) in [
        (0.0, 0.2, &[0.2, 1.0, 1.45][..]),
        (0.0, 0.6, &[0.2, 1.0, 1.45][..]),
        (0.5, 0.35, &[0.6][..]),
        (1.0, 0.5, &[0.0, 1.2][..]),
    ] {
        add(
            &format!("pbr metallic {metallic} roughness {r}"),
            Bsdf::Pbr {
                base_color: Vec3::new(0.8, 0.5, 0.2),
                metallic,
                roughness: r,
                ior: 1.5,
                transmission: 0.0,
                thin_walled: true,
            },
            true,
            thetas,
        );
    }
    // KHR_materials_transmission: thin-walled (the specular lobe mirrored
    // through the surface plane) at transmission 0.5 and 1, roughness from
    // near-delta to 1; a half-metallic one; the volume's refracting
    // dielectric mixed in, from both sides.
    for (t, r, metallic, thin, front, thetas) in [
        (0.5, 0.2, 0.0, true, true, &[0.2, 1.0, 1.45][..]),
        (1.0, 0.2, 0.0, true, true, &[0.2, 1.0, 1.45][..]),
        (1.0, 0.05, 0.0, true, true, &[0.6][..]),
        (0.5, 0.6, 0.0, true, true, &[0.6][..]),
        (1.0, 1.0, 0.0, true, true, &[0.6, 1.45][..]),
        (0.7, 0.4, 0.3, true, true, &[0.6][..]),
        (0.5, 0.4, 0.0, false, true, &[0.2, 1.2][..]),
        (1.0, 0.4, 0.0, false, false, &[0.6][..]),
    ] {
        add(
            &format!(
                "pbr transmission {t} roughness {r} metallic {metallic} {}",
                if thin {
                    "thin"
                } else if front {
                    "volume outside"
                } else {
                    "volume inside"
                }
            ),
            Bsdf::Pbr {
                base_color: Vec3::new(0.8, 0.5, 0.2),
                metallic,
                roughness: r,
                ior: 1.5,
                transmission: t,
                thin_walled: thin,
            },
            front,
            thetas,
        );
    }
    for ior in [3.0, 1.33] {
        add(
            &format!("rough glass {ior} 0.4"),
            Bsdf::Glass {
                ior,
                tint: Vec3::ONE,
                roughness: 0.4,
            },
            true,
            &[0.6],
        );
    }
    // A shading normal facing away from `wo` (+z, `wo` just below it) on a
    // geometric normal `wo` is above: what a smooth-shaded silhouette
    // gives. Samples below the geometric surface are rejected, and the
    // densities integrated here leave those directions out too.
    for (e, t) in [(20.0, 1.8), (200.0, 1.8)] {
        v.push(Config {
            name: format!("glossy {e}, back-facing n_s, theta_o {t}"),
            bsdf: Bsdf::Glossy {
                albedo: Vec3::splat(0.3),
                specular: Vec3::splat(0.6),
                exponent: e,
            },
            front: true,
            theta_o: t,
            n_g: Vec3::new(0.0, 0.6, 0.8),
        });
    }
    v
}

/// What one configuration's test found.
struct Outcome {
    name: String,
    result: chi2::Chi2,
    /// The mean sample weight (channel mean; 0 for a draw without a
    /// direction), its standard error, and `∫ f |cos θ_i| dω` by quadrature.
    weight: (f64, f64, f64),
}

fn run(c: &Config, seed: u32) -> Outcome {
    let h = hit(c.front, c.n_g);
    let wo = Vec3::new(
        c.theta_o.sin() as f32 * 0.8,
        c.theta_o.sin() as f32 * 0.6,
        c.theta_o.cos() as f32,
    )
    .normalize();
    let mut observed = vec![0.0; THETA_RES * 2 * THETA_RES];
    let mut sampled = 0usize;
    let (mut sw, mut sw2) = (0.0f64, 0.0f64);
    for i in 0..SAMPLES {
        let mut rng = SampleStream::new(i as u32, 0, seed);
        if let Some(s) = bsdf::sample(&c.bsdf, &h, wo, &mut rng) {
            assert!(
                s.wi.is_finite() && s.weight.is_finite() && s.pdf.is_finite() && s.pdf > 0.0,
                "{}: {s:?}",
                c.name
            );
            sampled += 1;
            observed[chi2::cell(s.wi.as_dvec3().to_array(), THETA_RES)] += 1.0;
            let w = s.weight.as_dvec3().element_sum() / 3.0;
            sw += w;
            sw2 += w * w;
        }
    }
    // Directions the sampler can return: on the side of the geometric
    // surface its flags give (both, for a transmitting BSDF).
    let possible = |wi: Vec3| bsdf::has_transmission(&c.bsdf) || wi.dot(h.n_geom) > 0.0;
    let pdf = |w: [f64; 3]| {
        let wi = Vec3::new(w[0] as f32, w[1] as f32, w[2] as f32);
        if possible(wi) {
            bsdf::pdf(&c.bsdf, &h, wo, wi) as f64
        } else {
            0.0
        }
    };
    // 1e-8 per sub-cell: at most 2048 · 1e-8 · SAMPLES ≈ 4 counts over
    // the whole sphere, below one count in any cell.
    let cells = chi2::integrate_cells(&pdf, THETA_RES, 2, 1e-8);
    let integral: f64 = cells.iter().sum();
    let expected: Vec<f64> = cells.iter().map(|p| p * SAMPLES as f64).collect();
    let (statistic, dof, p_value) = chi2::chi2(&observed, &expected, 5.0);
    let f_cos = |w: [f64; 3]| {
        let wi = Vec3::new(w[0] as f32, w[1] as f32, w[2] as f32);
        if !possible(wi) {
            return 0.0;
        }
        bsdf::eval(&c.bsdf, &h, wo, wi).as_dvec3().element_sum() / 3.0 * w[2].abs()
    };
    let albedo: f64 = chi2::integrate_cells(&f_cos, THETA_RES, 2, 1e-8).iter().sum();
    let n = SAMPLES as f64;
    let mean = sw / n;
    let se = ((sw2 / n - mean * mean).max(0.0) / n).sqrt();
    Outcome {
        weight: (mean, se, albedo),
        name: c.name.clone(),
        result: chi2::Chi2 {
            statistic,
            dof,
            p_value,
            drawn: SAMPLES,
            sampled,
            integral,
        },
    }
}

#[test]
fn every_bsdf_samples_its_density() {
    let configs = configs();
    let outcomes: Vec<Outcome> = configs
        .par_iter()
        .enumerate()
        .map(|(k, c)| run(c, 1000 + k as u32))
        .collect();
    let alpha = chi2::sidak(0.01, outcomes.len());
    let mut failures = Vec::new();
    for o in &outcomes {
        let r = &o.result;
        let frac = r.sampled as f64 / r.drawn as f64;
        let sigma = (frac * (1.0 - frac) / r.drawn as f64).sqrt();
        let (mean, se, albedo) = o.weight;
        println!(
            "{:40} chi2 {:8.1} dof {:4} p {:.3e}  sampled {:.5} integral {:.5}  weight {mean:.5} ± {se:.5} albedo {albedo:.5}",
            o.name, r.statistic, r.dof, r.p_value, frac, r.integral
        );
        // The estimator f·cos/pdf is unbiased only where the sampler's
        // density is the one `pdf` returns for every direction it makes.
        if (mean - albedo).abs() > 5.0 * se + 2e-4 {
            failures.push(format!(
                "{}: the mean sample weight {mean:.5} ± {se:.5} is not the albedo {albedo:.5} (quadrature of f·cos)",
                o.name
            ));
        }
        if r.p_value < alpha {
            failures.push(format!("{}: p = {:.3e} < {alpha:.3e}", o.name, r.p_value));
        }
        if (r.integral - frac).abs() > 5.0 * sigma + 1e-4 {
            failures.push(format!(
                "{}: the density integrates to {:.5}, but {frac:.5} of the draws gave a direction",
                o.name, r.integral
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
