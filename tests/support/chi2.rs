//! χ² goodness-of-fit of a direction sampler against its density, as
//! pbrt-v4's `BSDFChiSquareTest` and Mitsuba 3's `ChiSquareTest` do it: a
//! (θ, φ) histogram of the sampled directions against the density
//! integrated over each cell, cells with a small expected count pooled,
//! and the p-value of Pearson's statistic; tests combine their
//! significance with Sidak's correction.
#![allow(dead_code)]

use std::f64::consts::PI;

/// What one χ² test found.
#[derive(Clone, Debug)]
pub struct Chi2 {
    pub statistic: f64,
    pub dof: usize,
    pub p_value: f64,
    /// Samples drawn, and how many gave a direction.
    pub drawn: usize,
    pub sampled: usize,
    /// The density integrated over the whole sphere (the fraction of
    /// draws it claims give a direction).
    pub integral: f64,
}

/// The histogram cell of the unit direction `w` (z up): `theta_res` bands
/// of equal angle in θ ∈ [0, π], `2·theta_res` sectors in φ.
pub fn cell(w: [f64; 3], theta_res: usize) -> usize {
    let theta = w[2].clamp(-1.0, 1.0).acos();
    let mut phi = w[1].atan2(w[0]);
    if phi < 0.0 {
        phi += 2.0 * PI;
    }
    let phi_res = 2 * theta_res;
    let i = ((theta / PI * theta_res as f64) as usize).min(theta_res - 1);
    let j = ((phi / (2.0 * PI) * phi_res as f64) as usize).min(phi_res - 1);
    i * phi_res + j
}

/// The unit direction at spherical coordinates `(θ, φ)`.
pub fn direction(theta: f64, phi: f64) -> [f64; 3] {
    [theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos()]
}

/// `∫∫ f(θ, φ) sin θ dθ dφ` over a rectangle, by adaptive 2-D Simpson:
/// a cell is split in four until the four halves' sum agrees with the
/// whole to `tol` (absolute), at most `depth` times.
fn adaptive(f: &dyn Fn(f64, f64) -> f64, t0: f64, t1: f64, p0: f64, p1: f64, tol: f64, depth: u32) -> f64 {
    let whole = simpson(f, t0, t1, p0, p1);
    let (tm, pm) = (0.5 * (t0 + t1), 0.5 * (p0 + p1));
    let parts = simpson(f, t0, tm, p0, pm)
        + simpson(f, tm, t1, p0, pm)
        + simpson(f, t0, tm, pm, p1)
        + simpson(f, tm, t1, pm, p1);
    if depth == 0 || (parts - whole).abs() <= 15.0 * tol {
        return parts + (parts - whole) / 15.0;
    }
    let t = tol / 4.0;
    adaptive(f, t0, tm, p0, pm, t, depth - 1)
        + adaptive(f, tm, t1, p0, pm, t, depth - 1)
        + adaptive(f, t0, tm, pm, p1, t, depth - 1)
        + adaptive(f, tm, t1, pm, p1, t, depth - 1)
}

/// Tensor Simpson rule (3 × 3 points) of `f(θ, φ) sin θ`.
fn simpson(f: &dyn Fn(f64, f64) -> f64, t0: f64, t1: f64, p0: f64, p1: f64) -> f64 {
    let w = [1.0, 4.0, 1.0];
    let mut s = 0.0;
    for (a, wa) in w.iter().enumerate() {
        let t = t0 + (t1 - t0) * a as f64 / 2.0;
        for (b, wb) in w.iter().enumerate() {
            let p = p0 + (p1 - p0) * b as f64 / 2.0;
            s += wa * wb * f(t, p) * t.sin();
        }
    }
    s * (t1 - t0) * (p1 - p0) / 36.0
}

/// The density `pdf(w)` integrated over every histogram cell (each split
/// in `sub × sub` before the adaptive rule, so a narrow lobe is not
/// stepped over), each sub-cell to the absolute tolerance `tol`.
pub fn integrate_cells(pdf: &(dyn Fn([f64; 3]) -> f64 + Sync), theta_res: usize, sub: usize, tol: f64) -> Vec<f64> {
    let phi_res = 2 * theta_res;
    let (dt, dp) = (PI / theta_res as f64, 2.0 * PI / phi_res as f64);
    let f = |t: f64, p: f64| pdf(direction(t, p));
    (0..theta_res * phi_res)
        .map(|c| {
            let (i, j) = (c / phi_res, c % phi_res);
            let mut s = 0.0;
            for a in 0..sub {
                for b in 0..sub {
                    let t0 = (i as f64 + a as f64 / sub as f64) * dt;
                    let p0 = (j as f64 + b as f64 / sub as f64) * dp;
                    s += adaptive(&f, t0, t0 + dt / sub as f64, p0, p0 + dp / sub as f64, tol, 8);
                }
            }
            s
        })
        .collect()
}

/// Pearson's χ² of `observed` against `expected` (same cells), pooling the
/// cells whose expected count is below `min_expected` (pbrt-v4's rule:
/// they are summed, in order of increasing expectation, into one cell
/// until it reaches `min_expected`), and its p-value.
pub fn chi2(observed: &[f64], expected: &[f64], min_expected: f64) -> (f64, usize, f64) {
    let mut idx: Vec<usize> = (0..expected.len()).collect();
    idx.sort_by(|&a, &b| expected[a].partial_cmp(&expected[b]).unwrap());
    let (mut pooled_o, mut pooled_e) = (0.0, 0.0);
    let mut stat = 0.0;
    let mut cells = 0usize;
    for &i in &idx {
        if expected[i] == 0.0 {
            if observed[i] > 0.0 {
                // A sample where the density is 0: infinitely unlikely.
                return (f64::INFINITY, 1, 0.0);
            }
            continue;
        }
        if expected[i] < min_expected {
            pooled_o += observed[i];
            pooled_e += expected[i];
            continue;
        }
        stat += (observed[i] - expected[i]).powi(2) / expected[i];
        cells += 1;
    }
    if pooled_e > 0.0 {
        stat += (pooled_o - pooled_e).powi(2) / pooled_e;
        cells += 1;
    }
    let dof = cells.saturating_sub(1).max(1);
    (stat, dof, gamma_q(dof as f64 / 2.0, stat / 2.0))
}

/// The regularized upper incomplete gamma function `Q(a, x)` (Numerical
/// Recipes: the series for `x < a + 1`, the continued fraction otherwise),
/// so `Q(k/2, χ²/2)` is the p-value of χ² with k degrees of freedom.
pub fn gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    if !x.is_finite() {
        return 0.0;
    }
    let gln = ln_gamma(a);
    if x < a + 1.0 {
        let (mut ap, mut sum) = (a, 1.0 / a);
        let mut del = sum;
        for _ in 0..10_000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-15 {
                break;
            }
        }
        1.0 - sum * (-x + a * x.ln() - gln).exp()
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-15 {
                break;
            }
        }
        (-x + a * x.ln() - gln).exp() * h
    }
}

/// `ln Γ(x)` (Lanczos, g = 7, 9 terms; |error| < 1e-13 for x > 0).
pub fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        return (PI / (PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = G[0];
    let t = x + 7.5;
    for (i, g) in G.iter().enumerate().skip(1) {
        a += g / (x + i as f64);
    }
    0.5 * (2.0 * PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Sidak's per-test significance for `tests` tests at overall `alpha`.
pub fn sidak(alpha: f64, tests: usize) -> f64 {
    1.0 - (1.0 - alpha).powf(1.0 / tests as f64)
}
