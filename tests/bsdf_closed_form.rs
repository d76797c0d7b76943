//! The BSDFs against closed forms that do not share the code's formulas:
//!
//! - **The Blinn-Phong lobe reflects exactly what it receives at normal
//!   incidence**: `∫ c(n) cos^n θ_h cos θ_i dω_i = 1`, by quadrature of the
//!   lobe's definition (`h = normalize(wi + wo)` computed here), for the
//!   normalization `c(n)` the code uses, and the code's `eval` integrated
//!   the same way. The `(n+8)/(8π)` the code used before reflects 1.075 at
//!   n = 10 and fails this (tried).
//! - **A rough white mirror reflects the single-scattering GGX albedo**:
//!   `A(θ_o) = ∫ D(h) G2(wo, wi) / (4 cos θ_o) dω_i` with D and the
//!   height-correlated G2 written here from their definitions (Walter et
//!   al. 2007; Heitz 2014), in f64; the code's `eval` integrates to it, it
//!   is at most 1 and falls with roughness.
//! - **Furnaces, at the worst pixel**: a convex sphere under a uniform
//!   white environment seen head on (a 1e-4° field of view: every camera
//!   ray meets the sphere at normal incidence), path traced on both
//!   backends: a specular-only glossy sphere shows exactly 1; a rough white
//!   mirror shows `A(0)`. The mean of 256² one-sample pixels is compared
//!   with the closed form; its error bar is the per-sample standard
//!   deviation (all pixels see the same point, so their spread is the
//!   estimator's own) over √N.
//! - **Reciprocity** of `eval`: `f(wo, wi) = f(wi, wo)` for every
//!   reflection; `f(wo, wi)/η_i² = f(wi, wo)/η_o²` for a rough dielectric's
//!   transmission (`η` the index of each direction's medium: the code's
//!   `eval` leaves the radiance factor out).
//!
//! Power of the furnace checks (stated per test, from the observed
//! per-sample standard deviation): the smallest relative bias each detects
//! with 99 % probability at its 5σ limit.
//!
//! GPU tests fail, never skip, without an adapter (lavapipe in CI).

mod support;

use kdray::backend::open;
use kdray::cpu::SceneHit;
use kdray::cpu::bsdf;
use kdray::math::Vec3;
use kdray::render::{AccelKind, Backend, PreparedScene};
use kdray::scene::{Bsdf, Integrator, RenderSettings};
use std::f64::consts::PI;
use support::common::{add_sphere, camera, scene};

/// `∫ f(θ, φ) sin θ dθ dφ` over the upper hemisphere by the midpoint rule
/// on `nt × np` cells, refined towards θ = 0 (`θ = (π/2) s²`, so a lobe at
/// the normal gets most points); f64 throughout.
fn hemisphere(f: impl Fn(f64, f64) -> f64, nt: usize, np: usize) -> f64 {
    let mut sum = 0.0;
    for i in 0..nt {
        let s = (i as f64 + 0.5) / nt as f64;
        let theta = 0.5 * PI * s * s;
        let dtheta = PI * s / nt as f64;
        for j in 0..np {
            let phi = 2.0 * PI * (j as f64 + 0.5) / np as f64;
            sum += f(theta, phi) * theta.sin() * dtheta * (2.0 * PI / np as f64);
        }
    }
    sum
}

/// `∫ f(w) dω` over the sphere in a frame about the unit `axis`
/// (θ measured from it, refined towards it as [`hemisphere`]), for
/// integrands peaked around `axis`; `f` is 0 where it has no support.
fn about_axis(axis: [f64; 3], f: impl Fn([f64; 3]) -> f64, nt: usize, np: usize) -> f64 {
    // An orthonormal frame (t, b, axis).
    let a = axis;
    let helper = if a[2].abs() < 0.9 {
        [0.0, 0.0, 1.0]
    } else {
        [1.0, 0.0, 0.0]
    };
    let cross = |u: [f64; 3], v: [f64; 3]| {
        [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ]
    };
    let norm = |u: [f64; 3]| {
        let l = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
        [u[0] / l, u[1] / l, u[2] / l]
    };
    let t = norm(cross(helper, a));
    let b = cross(a, t);
    let mut sum = 0.0;
    for i in 0..nt {
        let s = (i as f64 + 0.5) / nt as f64;
        let theta = PI * s * s;
        let dtheta = 2.0 * PI * s / nt as f64;
        for j in 0..np {
            let phi = 2.0 * PI * (j as f64 + 0.5) / np as f64;
            let (st, ct) = theta.sin_cos();
            let (sp, cp) = phi.sin_cos();
            let w = [
                st * cp * t[0] + st * sp * b[0] + ct * a[0],
                st * cp * t[1] + st * sp * b[1] + ct * a[1],
                st * cp * t[2] + st * sp * b[2] + ct * a[2],
            ];
            sum += f(w) * st * dtheta * (2.0 * PI / np as f64);
        }
    }
    sum
}

fn dir(theta: f64, phi: f64) -> [f64; 3] {
    [theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos()]
}

fn hit(front: bool) -> SceneHit {
    SceneHit {
        t: 1.0,
        prim: 0,
        material: 0,
        n_geom: Vec3::Z,
        n_shading: Vec3::Z,
        front_face: front,
        p_err: 0.0,
        uv: None,
    }
}

fn v3(d: [f64; 3]) -> Vec3 {
    Vec3::new(d[0] as f32, d[1] as f32, d[2] as f32)
}

/// The Blinn-Phong normalization of the code ([`bsdf::blinn_phong_norm`])
/// integrated by the lobe's definition, and the code's `eval` integrated,
/// at normal incidence: both 1.
#[test]
fn blinn_phong_lobe_reflects_exactly_what_it_receives_at_normal_incidence() {
    for n in [1.0f64, 5.0, 10.0, 30.0, 60.0, 1000.0] {
        let c = bsdf::blinn_phong_norm(n as f32) as f64;
        // The definition: wo = the normal, h = normalize(wi + wo).
        let def = hemisphere(
            |t, p| {
                let wi = dir(t, p);
                let h = [wi[0], wi[1], wi[2] + 1.0];
                let cos_h = h[2] / (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt();
                c * cos_h.powf(n) * wi[2]
            },
            4000,
            8,
        );
        let glossy = Bsdf::Glossy {
            albedo: Vec3::ZERO,
            specular: Vec3::ONE,
            exponent: n as f32,
        };
        let code = hemisphere(
            |t, p| bsdf::eval(&glossy, &hit(true), Vec3::Z, v3(dir(t, p))).x as f64 * t.cos(),
            4000,
            8,
        );
        println!("exponent {n}: albedo by definition {def:.6}, by eval {code:.6}");
        // Quadrature error (midpoint, 4000 refined bands) < 1e-5; f32
        // rounding of `eval` < 1e-6 relative.
        assert!((def - 1.0).abs() < 1e-4, "exponent {n}: the lobe reflects {def}");
        assert!((code - 1.0).abs() < 1e-4, "exponent {n}: eval reflects {code}");
    }
}

/// GGX from its definition (f64): the distribution of normals and the
/// height-correlated Smith masking-shadowing.
fn ggx_d(alpha: f64, cos_h: f64) -> f64 {
    if cos_h <= 0.0 {
        return 0.0;
    }
    let a2 = alpha * alpha;
    let c2 = cos_h * cos_h;
    a2 / (PI * (c2 * (a2 - 1.0) + 1.0).powi(2))
}

fn ggx_lambda(alpha: f64, cos: f64) -> f64 {
    let c2 = cos * cos;
    let tan2 = (1.0 - c2) / c2;
    0.5 * ((1.0 + alpha * alpha * tan2).sqrt() - 1.0)
}

/// `A(θ_o) = ∫ D(h) G2 / (4 cos θ_o) dω_i` (F = 1) over the upper
/// hemisphere, `wo` at `theta_o` in the x–z plane; integrated about the
/// mirror direction, where the lobe is.
fn ggx_albedo(alpha: f64, theta_o: f64) -> f64 {
    let wo = dir(theta_o, 0.0);
    about_axis(
        [-wo[0], -wo[1], wo[2]],
        |wi| {
            if wi[2] <= 0.0 {
                return 0.0;
            }
            let h = [wi[0] + wo[0], wi[1] + wo[1], wi[2] + wo[2]];
            let len = (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt();
            let g2 = 1.0 / (1.0 + ggx_lambda(alpha, wo[2]) + ggx_lambda(alpha, wi[2]));
            ggx_d(alpha, h[2] / len) * g2 / (4.0 * wo[2])
        },
        3000,
        512,
    )
}

/// The code's rough white mirror integrates to the definition's albedo;
/// the albedo is at most 1 and falls with roughness.
#[test]
fn rough_white_mirror_reflects_the_single_scattering_ggx_albedo() {
    let mut last = 1.0f64;
    for r in [0.1f64, 0.3, 0.6, 1.0] {
        let alpha = r * r;
        for theta_o in [0.0f64, 0.6, 1.3] {
            let want = ggx_albedo(alpha, theta_o);
            let mirror = Bsdf::Metal {
                reflectance: Vec3::ONE,
                fresnel: false,
                roughness: r as f32,
            };
            let w = dir(theta_o, 0.0);
            let wo = v3(w);
            let code = about_axis(
                [-w[0], -w[1], w[2]],
                |wi| {
                    if wi[2] <= 0.0 {
                        return 0.0;
                    }
                    bsdf::eval(&mirror, &hit(true), wo, v3(wi)).x as f64 * wi[2]
                },
                3000,
                512,
            );
            println!("roughness {r}, theta_o {theta_o}: albedo {want:.5} (definition), {code:.5} (eval)");
            assert!(want <= 1.0 + 1e-4, "roughness {r}: albedo {want} above 1");
            // The quadrature of a lobe of α = 0.01 is good to ~1e-3 with
            // these cells (the two agree to 2e-4 at α ≥ 0.09).
            let tol = if r < 0.2 { 3e-3 } else { 1e-3 };
            assert!(
                (code - want).abs() < tol,
                "roughness {r}, theta_o {theta_o}: eval {code} vs {want}"
            );
            if theta_o == 0.0 {
                assert!(want < last + 1e-4, "roughness {r}: albedo {want} above rougher {last}");
                last = want;
            }
            if r == 1.0 && theta_o == 0.0 {
                // α = 1: D = 1/π and G2 = 2c/(1 + c) at normal incidence, so
                // A = ∫₀¹ 2c/(1 + c) dc = 1 − ln 2 (a closed form the
                // quadrature must meet).
                assert!((want - (1.0 - 2f64.ln())).abs() < 1e-5, "{want} vs 1 − ln 2");
            }
        }
    }
}

/// A convex sphere of `bsdf` under a uniform white environment, seen head
/// on through a 1e-4° field of view at 256² pixels, 1 sample each.
fn head_on_furnace(bsdf: Bsdf) -> PreparedScene {
    let settings = RenderSettings {
        width: 256,
        height: 256,
        spp: 1,
        max_depth: 8,
        seed: 5,
        light_samples: 1,
        shadows_through_glass: false,
        background: Vec3::ONE,
        integrator: Integrator::Path,
        sample_clamp: None,
    };
    let mut s = scene(
        camera(Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, Vec3::Y, 1e-4),
        settings,
        vec![bsdf],
    );
    add_sphere(&mut s, Vec3::ZERO, 1.0, 0);
    PreparedScene::new(s, AccelKind::Kd)
}

/// Mean and standard error of the image's red channel (one sample per
/// pixel, all at the same point: the spread is the estimator's).
fn mean_and_error(img: &kdray::image::Image) -> (f64, f64) {
    let v: Vec<f64> = img.pixels.iter().map(|p| p.x as f64).collect();
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// The centre of each furnace on both backends within 4.5 standard errors
/// of its closed form (a correct renderer fails one of the six checks with
/// probability 6 × 6.8e-6 for a random seed; the seed is fixed).
fn check_furnace(name: &str, bsdf: Bsdf, want: f64) {
    let ctx = support::context();
    let prepared = head_on_furnace(bsdf);
    for backend in [Backend::Cpu, Backend::Gpu] {
        let mut r = open(backend, &prepared, Some(&ctx)).unwrap().renderer;
        let img = r
            .render(&prepared, &prepared.scene.settings, &|_, _| {}, None)
            .unwrap()
            .image;
        assert_eq!(img.non_finite_count(), 0, "{name} on the {}", backend.name());
        let (mean, se) = mean_and_error(&img);
        // 99 % power at the 4.5σ limit: a bias of (4.5 + 2.33)·se.
        println!(
            "{name} ({}): {mean:.5} ± {se:.5}, closed form {want:.5}; detects a bias of {:.2} % with 99 % power",
            backend.name(),
            100.0 * 6.83 * se / want
        );
        assert!(
            (mean - want).abs() < 4.5 * se + 1e-6,
            "{name} on the {}: {mean} ± {se}, want {want}",
            backend.name()
        );
    }
}

/// A specular-only glossy sphere (albedo 0, specular 1, exponent 10) head
/// on in a white furnace shows exactly 1 (issue 30: the old normalization
/// showed 1.067 here). Power: printed (≈ 0.5 %).
#[test]
fn specular_only_glossy_furnace_is_one_at_normal_incidence() {
    check_furnace(
        "glossy furnace",
        Bsdf::Glossy {
            albedo: Vec3::ZERO,
            specular: Vec3::ONE,
            exponent: 10.0,
        },
        1.0,
    );
}

/// A rough white mirror sphere head on in a white furnace shows the
/// single-scattering GGX albedo at normal incidence. Power: printed.
#[test]
fn rough_white_mirror_furnace_shows_the_ggx_albedo() {
    for r in [0.3f64, 0.7] {
        check_furnace(
            &format!("rough mirror {r} furnace"),
            Bsdf::Metal {
                reflectance: Vec3::ONE,
                fresnel: false,
                roughness: r as f32,
            },
            ggx_albedo(r * r, 0.0),
        );
    }
}

/// `eval` is reciprocal: the same for swapped directions (reflection), and
/// with the media's indices squared for a rough dielectric's transmission.
#[test]
fn eval_is_reciprocal() {
    let u = |k: u32, d: u32| kdray::rng::to_unit_float(kdray::rng::hash4(k, 0, d, 3)) as f64;
    let bsdfs = [
        Bsdf::Diffuse {
            albedo: Vec3::splat(0.5),
        },
        Bsdf::Glossy {
            albedo: Vec3::splat(0.2),
            specular: Vec3::splat(0.7),
            exponent: 40.0,
        },
        Bsdf::Metal {
            reflectance: Vec3::new(0.9, 0.6, 0.4),
            fresnel: true,
            roughness: 0.4,
        },
        Bsdf::Glass {
            ior: 1.5,
            tint: Vec3::ONE,
            roughness: 0.5,
        },
        Bsdf::Pbr {
            base_color: Vec3::new(0.8, 0.5, 0.3),
            metallic: 0.3,
            roughness: 0.4,
            ior: 1.5,
            transmission: 0.0,
            thin_walled: true,
        },
    ];
    let mut checked = 0;
    let mut worst = [0.0f64; 2];
    for b in &bsdfs {
        for k in 0..2000 {
            let wo = v3(dir(0.5 * PI * u(k, 0), 2.0 * PI * u(k, 1)));
            let mut wi = v3(dir(0.5 * PI * u(k, 2), 2.0 * PI * u(k, 3)));
            let transmit = bsdf::has_transmission(b) && k % 2 == 0;
            if transmit {
                wi.z = -wi.z;
            }
            let (h_o, h_i) = if transmit {
                // wo outside (front), wi inside: from wi's side the frame
                // and the medium flip.
                let mut back = hit(false);
                back.n_geom = -Vec3::Z;
                back.n_shading = -Vec3::Z;
                (hit(true), back)
            } else {
                (hit(true), hit(true))
            };
            let a = bsdf::eval(b, &h_o, wo, wi).x as f64;
            let c = bsdf::eval(b, &h_i, wi, wo).x as f64;
            let (a, c) = if transmit {
                let Bsdf::Glass { ior, .. } = *b else { unreachable!() };
                // f(wo, wi)/η_i² vs f(wi, wo)/η_o²: η_o = 1, η_i = ior.
                (a / (ior as f64).powi(2), c)
            } else {
                (a, c)
            };
            if a.max(c) < 1e-6 {
                continue;
            }
            checked += 1;
            let rel = (a - c).abs() / a.max(c);
            worst[transmit as usize] = worst[transmit as usize].max(rel);
            // f32 rounding: reflection pairs agree to 9e-7 (observed);
            // transmission to 4.9e-4 (observed: its denominator
            // (η_i wi·m + η_o wo·m)² cancels where wi ≈ −wo); 4× margins.
            let tol = if transmit { 2e-3 } else { 4e-6 };
            assert!(
                rel <= tol,
                "{b:?}: f(wo, wi) = {a}, f(wi, wo) = {c} (wo {wo}, wi {wi}, transmission {transmit})"
            );
        }
    }
    println!(
        "{checked} pairs; worst relative difference: reflection {:.2e}, transmission {:.2e}",
        worst[0], worst[1]
    );
    assert!(checked > 4000, "only {checked} pairs with a value");
}

/// glTF's BRDF with metallic 1 is the rough conductor with Schlick F0 =
/// base colour (`Bsdf::Metal { fresnel: true }`), value by value: `eval`
/// and `pdf` bit for bit (its specular F0 is `0·f0 + 1·base`, its diffuse
/// weight `0·…`, its lobe choice 1), the sample's direction bit for bit
/// for the same two numbers (pbr draws its lobe choice first), its
/// density to rounding, its weight (`f·cos/pdf` against the conductor's `F·G2/G1`) to f32
/// rounding (observed worst 2.7e-6; 1e-5 allows ~80 ulps).
#[test]
fn pbr_with_metallic_one_is_the_rough_conductor() {
    use kdray::rng::SampleStream;
    let u = |k: u32, d: u32| kdray::rng::to_unit_float(kdray::rng::hash4(k, 1, d, 9)) as f64;
    let base = Vec3::new(0.95, 0.64, 0.54);
    let mut worst = 0.0f64;
    let mut sampled = 0;
    for r in [1e-4f32, 0.2, 0.6, 1.0] {
        let pbr = Bsdf::Pbr {
            base_color: base,
            metallic: 1.0,
            roughness: r,
            ior: 1.5,
            transmission: 0.0,
            thin_walled: true,
        };
        let metal = Bsdf::Metal {
            reflectance: base,
            fresnel: true,
            roughness: r,
        };
        for k in 0..4000 {
            let wo = v3(dir(0.5 * PI * u(k, 0), 2.0 * PI * u(k, 1)));
            let wi = if k % 4 == 0 {
                // The mirror direction, where a narrow lobe has its value.
                Vec3::new(-wo.x, -wo.y, wo.z)
            } else {
                v3(dir(PI * u(k, 2), 2.0 * PI * u(k, 3)))
            };
            let h = hit(k % 2 == 0);
            let (a, b) = (bsdf::eval(&pbr, &h, wo, wi), bsdf::eval(&metal, &h, wo, wi));
            assert_eq!(
                a.to_array().map(f32::to_bits),
                b.to_array().map(f32::to_bits),
                "eval, roughness {r}, wo {wo}, wi {wi}"
            );
            let (a, b) = (bsdf::pdf(&pbr, &h, wo, wi), bsdf::pdf(&metal, &h, wo, wi));
            assert_eq!(
                a.to_bits(),
                b.to_bits(),
                "pdf, roughness {r}, wo {wo}, wi {wi}: {a} vs {b}"
            );
            let mut rp = SampleStream::new(k, 0, 3);
            let mut rm = SampleStream::new(k, 0, 3);
            rm.next_1d();
            let (sp, sm) = (
                bsdf::sample(&pbr, &h, wo, &mut rp),
                bsdf::sample(&metal, &h, wo, &mut rm),
            );
            match (sp, sm) {
                (Some(p), Some(m)) => {
                    assert_eq!(p.wi, m.wi, "roughness {r}");
                    // pbr's density is `pdf` of the direction (its half
                    // vector recomputed from `wi`), the conductor's that of
                    // the sampled normal: the same to rounding of the
                    // normal, which a lobe of α = 1e-8 amplifies (its `D`
                    // cancels in the weight).
                    let rel_pdf = ((p.pdf - m.pdf) / m.pdf).abs();
                    assert!(r < 0.1 || rel_pdf < 1e-3, "roughness {r}: pdf {} vs {}", p.pdf, m.pdf);
                    assert!(!p.delta && !p.transmission);
                    let rel =
                        ((p.weight - m.weight).abs() / m.weight.abs().max(Vec3::splat(1e-30))).max_element() as f64;
                    worst = worst.max(rel);
                    assert!(rel < 1e-5, "roughness {r}: weight {} vs {}", p.weight, m.weight);
                    sampled += 1;
                }
                (None, None) => {}
                (p, m) => panic!("roughness {r}, wo {wo}: pbr {p:?}, metal {m:?}"),
            }
        }
    }
    println!("{sampled} samples; worst relative weight difference {worst:.2e}");
    assert!(sampled > 10_000, "only {sampled} samples");
}

/// `∫ f(wo, wi) cos θ_i dω_i` of `b` for `wo` at `theta_o` by quadrature of
/// the code's `eval` (about the mirror direction, where a narrow lobe is;
/// the quadrature covers the whole sphere).
fn albedo_of(b: &Bsdf, theta_o: f64) -> f64 {
    let w = dir(theta_o, 0.0);
    let wo = v3(w);
    about_axis(
        [-w[0], -w[1], w[2]],
        |wi| {
            if wi[2] <= 0.0 {
                return 0.0;
            }
            bsdf::eval(b, &hit(true), wo, v3(wi)).x as f64 * wi[2]
        },
        2000,
        256,
    )
}

/// A white pbr BSDF (`base_color` 1) of `metallic` and `roughness`.
fn white_pbr(metallic: f32, roughness: f32) -> Bsdf {
    Bsdf::Pbr {
        base_color: Vec3::ONE,
        metallic,
        roughness,
        ior: 1.5,
        transmission: 0.0,
        thin_walled: true,
    }
}

/// The white furnace of glTF's BRDF over a grid of metallic × roughness:
/// at normal incidence its albedo (quadrature of `eval`; roughness 0 adds
/// its one-direction mirror lobe, `F(1) = F0` with `G2/G1 = 1`, which no
/// quadrature resolves) is at most 1, and a head-on furnace rendered on
/// the CPU by BSDF sampling alone (`Strategy::BsdfOnly`, as
/// tests/extreme_rough.rs) shows it within 4.5 standard errors at every
/// pixel's mean (256² one-sample pixels, all at the sphere's centre). At
/// grazing incidence the specification's Fresnel mix gains energy (its
/// diffuse weight `1 − F(v·h)` does not fall with `F(v·n)`): printed, not
/// asserted (`cpu::pbr`, "Energy"; observed 1.22 at roughness 0.3,
/// metallic 0, θ_o = 1.4).
#[test]
fn pbr_white_furnace_is_at_most_one_at_normal_incidence() {
    use kdray::cpu::{CpuRenderer, Strategy};
    use kdray::render::Renderer;
    for metallic in [0.0f32, 0.5, 1.0] {
        for roughness in [0.0f32, 0.3, 0.6, 1.0] {
            let b = white_pbr(metallic, roughness);
            let spike = if roughness == 0.0 {
                // Schlick at v·h = 1 is F0 exactly.
                (1.0 - metallic as f64) * 0.04 + metallic as f64
            } else {
                0.0
            };
            let want = albedo_of(&b, 0.0) + spike;
            let grazing = albedo_of(&b, 1.4) + if roughness == 0.0 { f64::NAN } else { 0.0 };
            let prepared = head_on_furnace(b);
            let img = CpuRenderer {
                strategy: Strategy::BsdfOnly,
                ..Default::default()
            }
            .render(&prepared, &prepared.scene.settings, &|_, _| {}, None)
            .unwrap()
            .image;
            assert_eq!(img.non_finite_count(), 0);
            let (mean, se) = mean_and_error(&img);
            println!(
                "pbr metallic {metallic} roughness {roughness}: albedo {want:.5} at normal incidence \
                 (rendered {mean:.5} ± {se:.5}), {grazing:.4} at theta_o 1.4"
            );
            assert!(
                want <= 1.0 + 1e-4,
                "metallic {metallic} roughness {roughness}: albedo {want} > 1"
            );
            assert!(
                (mean - want).abs() < 4.5 * se + 1e-4,
                "metallic {metallic} roughness {roughness}: rendered {mean} ± {se}, quadrature {want}"
            );
        }
    }
}

/// Head-on white furnaces of glTF's BRDF on both backends (the default
/// strategy, MIS with the environment light) show the quadrature's
/// albedo. Power: printed.
#[test]
fn pbr_furnace_on_both_backends_shows_the_albedo() {
    for (metallic, roughness) in [(0.0f32, 0.5f32), (0.5, 0.3), (1.0, 0.8)] {
        let b = white_pbr(metallic, roughness);
        check_furnace(
            &format!("pbr metallic {metallic} roughness {roughness} furnace"),
            b,
            albedo_of(&b, 0.0),
        );
    }
}

/// A white pbr BSDF with `KHR_materials_transmission` `t`, thin-walled.
fn white_thin(t: f32, roughness: f32) -> Bsdf {
    Bsdf::Pbr {
        base_color: Vec3::ONE,
        metallic: 0.0,
        roughness,
        ior: 1.5,
        transmission: t,
        thin_walled: true,
    }
}

/// `∫ f(wo, wi) |cos θ_i| dω_i` over the whole sphere: the reflection by
/// quadrature about the mirror direction (upper hemisphere), the
/// transmission about `−wo` (the thin-walled lobe's axis; lower
/// hemisphere). Returns (reflection, transmission).
fn sphere_albedo_of(b: &Bsdf, theta_o: f64) -> (f64, f64) {
    let w = dir(theta_o, 0.0);
    let wo = v3(w);
    let side = |up: bool| {
        move |wi: [f64; 3]| {
            if (wi[2] > 0.0) != up || wi[2] == 0.0 {
                return 0.0;
            }
            bsdf::eval(b, &hit(true), wo, v3(wi)).x as f64 * wi[2].abs()
        }
    };
    (
        about_axis([-w[0], -w[1], w[2]], side(true), 2000, 256),
        about_axis([-w[0], -w[1], -w[2]], side(false), 2000, 256),
    )
}

/// The thin-walled transmission is the specular reflection lobe mirrored
/// through the surface plane with weight `1 − F` where the reflection has
/// `F`: so for a white base at transmission 1 the reflection plus the
/// transmission at every direction is the single-scattering albedo of a
/// white GGX mirror without Fresnel (`Bsdf::Metal { fresnel: false }`),
/// ≤ 1, and → 1 as α → 0. Checked at every (roughness, θ_o) of a grid by
/// quadrature of `eval`: the two quadratures sample mirrored grids of the
/// same integrand, so they agree to f32 rounding summed over the grid
/// (observed worst printed; 1e-4 relative allows the sum's rounding with
/// a wide margin and is 100× below a lobe weighted by F instead of 1 − F,
/// which moves it by ≥ 1 % wherever F ≥ 0.01). The worst direction over
/// the grid is asserted ≤ 1. At transmission 0.5 the diffuse half keeps
/// the specification's grazing gain (`cpu::pbr`, "Energy"): ≤ 1 asserted
/// at normal incidence only, the worst direction printed. Deliberate break
/// tried: the thin lobe weighted by `F` instead of `1 − F`: R + T 0.08
/// against 0.99999 at roughness 0.05.
#[test]
fn thin_transmission_white_furnace_is_the_ggx_albedo() {
    let mut worst_rel = 0.0f64;
    for roughness in [0.05f32, 0.3, 0.6, 1.0] {
        let mirror = Bsdf::Metal {
            reflectance: Vec3::ONE,
            fresnel: false,
            roughness,
        };
        let mut worst = [0.0f64; 2];
        for theta_o in [0.0, 0.4, 0.8, 1.2, 1.45, 1.55] {
            let (r, t) = sphere_albedo_of(&white_thin(1.0, roughness), theta_o);
            let want = albedo_of(&mirror, theta_o);
            let rel = (r + t - want).abs() / want;
            worst_rel = worst_rel.max(rel);
            worst[0] = worst[0].max(r + t);
            println!(
                "thin T 1 roughness {roughness} theta_o {theta_o}: R {r:.5} + T {t:.5} = {:.5}, GGX mirror {want:.5}",
                r + t
            );
            assert!(
                rel < 1e-4,
                "roughness {roughness} theta_o {theta_o}: R + T = {} but the white GGX mirror reflects {want}",
                r + t
            );
            if roughness == 0.05 && theta_o <= 1.2 {
                // α = 0.0025: the GGX single-scattering loss is below 1e-3
                // up to θ_o = 1.2 (Λ ≈ α tan θ_o / 2 ≤ 0.003).
                assert!((r + t - 1.0).abs() < 3e-3, "near-specular: R + T = {}", r + t);
            }
            let (r5, t5) = sphere_albedo_of(&white_thin(0.5, roughness), theta_o);
            worst[1] = worst[1].max(r5 + t5);
            if theta_o == 0.0 {
                assert!(r5 + t5 <= 1.0 + 1e-4, "T 0.5 roughness {roughness}: albedo {}", r5 + t5);
            }
        }
        println!(
            "roughness {roughness}: worst direction T 1 {:.5}, T 0.5 {:.5}",
            worst[0], worst[1]
        );
        assert!(
            worst[0] <= 1.0 + 1e-4,
            "roughness {roughness}: worst direction {}",
            worst[0]
        );
    }
    println!("worst relative difference from the GGX mirror: {worst_rel:.2e}");
}

/// α → 0 (roughness 0: `MIN_ALPHA`), transmission 1, thin-walled: a ray
/// through the surface goes on undeviated (`wi = −wo` to f32 rounding of
/// the sampled normal) with weight `(1 − F) base` in expectation over the
/// lobe choice, and is reflected with `F` (Schlick at `n·v`, F0 0.04;
/// the base colour does not tint the reflection). The expectation is
/// taken over a stratified lobe number (`uc = (j + ½)/N`, N = 20,000), so
/// each lobe's share is its probability to 1/N: the mean of the weights is
/// exact to 1/N = 5e-5 of the largest weight (≤ 25 here), 2e-3 absolute.
/// Grazing down to cos θ_o = 1e-6: every sample finite. Deliberate
/// breaks tried: the lobe weighted by `F` instead of `1 − F` (transmitted
/// 0.036 against 0.864); the mirror also flipping x (consistent in eval,
/// pdf and sample, so no χ² sees it): deviated by 0.72 rad.
#[test]
fn thin_slab_at_zero_roughness_passes_rays_undeviated_with_one_minus_fresnel() {
    use kdray::cpu::pbr::{Pbr, sample};
    let base = Vec3::new(0.9, 0.6, 0.3);
    let p = Pbr::new(base, 0.0, 0.0, 1.5).with_transmission(1.0, true);
    let n = 20_000;
    for cos_o in [1.0f32, 0.8, 0.5, 0.2, 0.05, 1e-3, 1e-6] {
        let sin_o = (1.0 - cos_o * cos_o).sqrt();
        let wo = Vec3::new(sin_o * 0.6, sin_o * 0.8, cos_o);
        let h = hit(true);
        let (mut trans, mut refl) = (Vec3::ZERO, Vec3::ZERO);
        let mut worst_angle = 0.0f32;
        for j in 0..n {
            let uc = (j as f32 + 0.5) / n as f32;
            let u = |d| kdray::rng::to_unit_float(kdray::rng::hash4(j, 7, d, 1));
            let Some(s) = sample(&p, &h, wo, uc, (u(0), u(1))) else {
                continue;
            };
            assert!(s.wi.is_finite() && s.weight.is_finite() && s.pdf > 0.0, "{s:?}");
            if s.transmission {
                assert_eq!(s.eta, 1.0);
                // |wi − (−wo)| (unit vectors): the angle, without acos's
                // f32 loss near 1 (3e-4 rad for a 1-ulp cosine).
                worst_angle = worst_angle.max((s.wi + wo).length());
                trans += s.weight;
            } else {
                refl += s.weight;
            }
        }
        let (trans, refl) = (trans / n as f32, refl / n as f32);
        let m = 1.0 - cos_o;
        let f = 0.04 + 0.96 * m.powi(5);
        println!(
            "cos theta_o {cos_o}: transmitted {trans} (closed form {}), reflected {refl} (F {f}), \
             worst deviation {worst_angle:.2e} rad",
            (1.0 - f) * base
        );
        // 1e-5 rad: a few f32 ulps of the sampled normal (α = 1e-12 puts
        // it on the normal to 1e-12).
        assert!(worst_angle < 1e-5, "deviated by {worst_angle} rad");
        assert!(
            ((trans - (1.0 - f) * base).abs()).max_element() < 2e-3,
            "transmitted {trans}"
        );
        assert!(((refl - Vec3::splat(f)).abs()).max_element() < 2e-3, "reflected {refl}");
    }
}

/// No NaN or infinity anywhere near the delta limit or at grazing angles:
/// eval, pdf and samples of transmissive pbr materials (thin and volume,
/// both sides, roughness 0 to 1) for `wo` from normal to cos θ = 1e-7.
#[test]
fn pbr_transmission_is_finite_at_grazing_and_near_delta() {
    use kdray::rng::SampleStream;
    let mut count = 0;
    for roughness in [0.0f32, 1e-4, 1e-3, 0.05, 0.5, 1.0] {
        for (t, thin) in [(0.5, true), (1.0, true), (0.5, false), (1.0, false)] {
            let b = Bsdf::Pbr {
                base_color: Vec3::new(0.9, 0.6, 0.3),
                metallic: 0.2,
                roughness,
                ior: 1.5,
                transmission: t,
                thin_walled: thin,
            };
            for cos_o in [1.0f32, 0.3, 1e-3, 1e-5, 1e-7] {
                let wo = Vec3::new((1.0 - cos_o * cos_o).sqrt(), 0.0, cos_o);
                for front in [true, false] {
                    let h = hit(front);
                    for k in 0..500u32 {
                        let mut rng = SampleStream::new(k, 0, 11);
                        if let Some(s) = bsdf::sample(&b, &h, wo, &mut rng) {
                            assert!(
                                s.wi.is_finite() && s.weight.is_finite() && s.pdf.is_finite() && s.pdf > 0.0,
                                "{b:?} cos {cos_o}: {s:?}"
                            );
                            let (f, pdf) = (bsdf::eval(&b, &h, wo, s.wi), bsdf::pdf(&b, &h, wo, s.wi));
                            assert!(f.is_finite() && pdf.is_finite(), "{b:?} cos {cos_o}: f {f} pdf {pdf}");
                            count += 1;
                        }
                        let wi = v3(dir(PI * (k as f64 + 0.5) / 500.0, 1.3 * k as f64));
                        let (f, pdf) = (bsdf::eval(&b, &h, wo, wi), bsdf::pdf(&b, &h, wo, wi));
                        assert!(
                            f.is_finite() && f.min_element() >= 0.0 && pdf.is_finite() && pdf >= 0.0,
                            "{b:?} cos {cos_o} wi {wi}: f {f} pdf {pdf}"
                        );
                        let wi = -wo;
                        let (f, pdf) = (bsdf::eval(&b, &h, wo, wi), bsdf::pdf(&b, &h, wo, wi));
                        assert!(
                            f.is_finite() && pdf.is_finite(),
                            "{b:?} cos {cos_o} -wo: f {f} pdf {pdf}"
                        );
                    }
                }
            }
        }
    }
    println!("{count} samples, all finite");
    assert!(count > 100_000);
}

/// With a volume (`thin_walled` false) at transmission 1, metallic 0, the
/// pbr material is the rough dielectric tinted by its base colour
/// (`Bsdf::Glass`): `eval` and `pdf` bit for bit (the other lobes' weights
/// are exactly 0 and the dielectric's 1), the sampled direction bit for
/// bit for the same numbers (the lobe choice's number rescaled by
/// probability 1 is the dielectric's own), the weight to f32 rounding
/// (`f·cos/pdf` against `G2/G1 · tint`; 1e-5 as for metallic 1).
/// Deliberate break tried: the dielectric's tint × 0.99: eval differs.
#[test]
fn pbr_volume_transmission_one_is_rough_glass() {
    use kdray::rng::SampleStream;
    let u = |k: u32, d: u32| kdray::rng::to_unit_float(kdray::rng::hash4(k, 2, d, 9)) as f64;
    let base = Vec3::new(0.9, 0.7, 0.5);
    let mut sampled = 0;
    for r in [0.05f32, 0.3, 0.7] {
        let pbr = Bsdf::Pbr {
            base_color: base,
            metallic: 0.0,
            roughness: r,
            ior: 1.5,
            transmission: 1.0,
            thin_walled: false,
        };
        let glass = Bsdf::Glass {
            ior: 1.5,
            tint: base,
            roughness: r,
        };
        for k in 0..4000 {
            let wo = v3(dir(0.5 * PI * u(k, 0), 2.0 * PI * u(k, 1)));
            let wi = v3(dir(PI * u(k, 2), 2.0 * PI * u(k, 3)));
            let h = hit(k % 2 == 0);
            let (a, b) = (bsdf::eval(&pbr, &h, wo, wi), bsdf::eval(&glass, &h, wo, wi));
            assert_eq!(
                a.to_array().map(f32::to_bits),
                b.to_array().map(f32::to_bits),
                "eval r {r}"
            );
            let (a, b) = (bsdf::pdf(&pbr, &h, wo, wi), bsdf::pdf(&glass, &h, wo, wi));
            assert_eq!(a.to_bits(), b.to_bits(), "pdf r {r}: {a} vs {b}");
            let (mut rp, mut rg) = (SampleStream::new(k, 0, 4), SampleStream::new(k, 0, 4));
            match (
                bsdf::sample(&pbr, &h, wo, &mut rp),
                bsdf::sample(&glass, &h, wo, &mut rg),
            ) {
                (Some(p), Some(g)) => {
                    assert_eq!(p.wi, g.wi, "r {r}");
                    assert_eq!((p.transmission, p.eta), (g.transmission, g.eta));
                    let rel = ((p.weight - g.weight).abs() / g.weight.abs().max(Vec3::splat(1e-30))).max_element();
                    assert!(rel < 1e-5, "r {r}: weight {} vs {}", p.weight, g.weight);
                    sampled += 1;
                }
                (None, None) => {}
                (p, g) => panic!("r {r}: pbr {p:?}, glass {g:?}"),
            }
        }
    }
    assert!(sampled > 10_000, "only {sampled}");
}

/// A thin-walled sphere of transmission 1, roughness 0 and base colour
/// `c` in a white furnace, seen head-on on both backends: the camera ray
/// meets the near wall at normal incidence (reflects `r = F0 = 0.04`,
/// transmits `τ = (1 − r) c`, undeviated), then the far wall, with
/// reflections between the two: the centre shows `r + τ²/(1 − r)` (the
/// geometric series of the inner bounces; depth 8 truncates it at
/// r⁶ ≈ 4e-9). White base: exactly 1, the furnace. Deliberate breaks
/// tried: the CPU lobe weighted by `F` (CPU 0.042 ± 0.0008, want 1); the
/// WGSL thin sample flagged as a reflection (GPU 0.040 ± 0.0008, CPU 1).
#[test]
fn thin_transmission_sphere_furnace_on_both_backends() {
    for c in [Vec3::ONE, Vec3::splat(0.5)] {
        let b = Bsdf::Pbr {
            base_color: c,
            metallic: 0.0,
            roughness: 0.0,
            ior: 1.5,
            transmission: 1.0,
            thin_walled: true,
        };
        let (r, tau) = (0.04f64, 0.96 * c.x as f64);
        check_furnace(
            &format!("thin transmission sphere base {}", c.x),
            b,
            r + tau * tau / (1.0 - r),
        );
    }
}
