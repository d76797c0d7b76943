//! Small statistics helpers for the benchmarks: medians with spread, and
//! least-squares fits in log-log space.

/// Median and range of repeated measurements.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Summary {
    /// Median (mean of the two middle values for an even count).
    pub median: f64,
    /// Smallest measurement.
    pub min: f64,
    /// Largest measurement.
    pub max: f64,
    /// Number of measurements.
    pub n: usize,
}

impl Summary {
    /// Summarizes `xs` (non-finite values are ignored); `None` when nothing
    /// finite is left.
    pub fn of(xs: &[f64]) -> Option<Summary> {
        let mut v: Vec<f64> = xs.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let median = if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        };
        Some(Summary {
            median,
            min: v[0],
            max: v[n - 1],
            n,
        })
    }

    /// `median (min–max)` with `digits` decimals, e.g. `12.3 (11.9–13.0)`.
    pub fn fmt(&self, digits: usize) -> String {
        if self.n == 1 {
            format!("{:.digits$}", self.median)
        } else {
            format!("{:.digits$} ({:.digits$}–{:.digits$})", self.median, self.min, self.max)
        }
    }
}

/// Where one set of measurements lies against another, or against a
/// limit, judged by their min–max ranges (not by the medians alone: on a
/// shared machine two medians can swap places from one run to the next).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Order {
    /// Every measurement is above every one of the other (or the limit).
    Above,
    /// Every measurement is below every one of the other (or the limit).
    Below,
    /// The ranges overlap (or the limit lies within the range): which is
    /// larger is within the noise of these runs.
    Overlap,
}

impl Summary {
    /// How `self`'s range lies against `other`'s. Ranges that touch
    /// overlap; a single run on each side is a range of one value.
    pub fn order(&self, other: &Summary) -> Order {
        if self.min > other.max {
            Order::Above
        } else if self.max < other.min {
            Order::Below
        } else {
            Order::Overlap
        }
    }

    /// How `self`'s range lies against the fixed value `limit`.
    pub fn order_to(&self, limit: f64) -> Order {
        self.order(&Summary {
            median: limit,
            min: limit,
            max: limit,
            n: 1,
        })
    }
}

/// Least-squares line `log10 y = slope · log10 x + intercept` through the
/// points with positive finite coordinates; `None` with fewer than two such
/// points or when all `x` are equal.
pub fn fit_loglog(points: &[(f64, f64)]) -> Option<(f64, f64)> {
    let p: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0 && x.is_finite() && y.is_finite())
        .map(|(x, y)| (x.log10(), y.log10()))
        .collect();
    if p.len() < 2 {
        return None;
    }
    let n = p.len() as f64;
    let mx = p.iter().map(|q| q.0).sum::<f64>() / n;
    let my = p.iter().map(|q| q.1).sum::<f64>() / n;
    let sxx: f64 = p.iter().map(|q| (q.0 - mx).powi(2)).sum();
    let sxy: f64 = p.iter().map(|q| (q.0 - mx) * (q.1 - my)).sum();
    if sxx <= 1e-12 {
        return None;
    }
    let slope = sxy / sxx;
    Some((slope, my - slope * mx))
}

/// [`Summary::of`] of `xs`, or a NaN summary (n = 0) when nothing finite
/// is left: for figures a report prints either way.
pub fn summary_or_nan(xs: impl IntoIterator<Item = f64>) -> Summary {
    let v: Vec<f64> = xs.into_iter().collect();
    Summary::of(&v).unwrap_or(Summary {
        median: f64::NAN,
        min: f64::NAN,
        max: f64::NAN,
        n: 0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_and_range() {
        let s = Summary::of(&[3.0, 1.0, 2.0, f64::NAN]).unwrap();
        assert_eq!((s.median, s.min, s.max, s.n), (2.0, 1.0, 3.0, 3));
        assert_eq!(Summary::of(&[1.0, 2.0]).unwrap().median, 1.5);
        assert!(Summary::of(&[]).is_none());
    }

    #[test]
    fn ranges_order_or_overlap() {
        let s = |xs: &[f64]| Summary::of(xs).unwrap();
        assert_eq!(s(&[5.0, 6.0]).order(&s(&[3.0, 4.0])), Order::Above);
        assert_eq!(s(&[3.0, 4.0]).order(&s(&[5.0, 6.0])), Order::Below);
        // Medians 5 and 5.5: the ranges overlap, so neither is larger.
        assert_eq!(s(&[4.0, 5.0, 7.0]).order(&s(&[5.5, 6.0])), Order::Overlap);
        assert_eq!(s(&[4.0, 5.0]).order_to(4.5), Order::Overlap);
        assert_eq!(s(&[4.0, 5.0]).order_to(5.5), Order::Below);
    }

    #[test]
    fn fit_recovers_power_law() {
        let pts: Vec<(f64, f64)> = (1..6).map(|i| (i as f64, 3.0 * (i as f64).powf(-0.5))).collect();
        let (s, b) = fit_loglog(&pts).unwrap();
        assert!((s + 0.5).abs() < 1e-9 && (b - 3f64.log10()).abs() < 1e-9);
    }
}
