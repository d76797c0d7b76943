//! Binned SAH split search ([`BuildMethod::Binned`]).
//!
//! A binned build keeps, per node, a plain array of primitive references
//! (id + bounds clipped to the node) instead of three sorted event lists.
//! A node's plane is the best of:
//! - equally spaced planes per axis across the references' tight bounds
//!   (4 to [`BINS`] bins: about n/16, at least max(4, min(n, 32))), costed from two
//!   histograms (reference minima and maxima) filled in one pass over the
//!   array for all three axes;
//! - the two empty-space cuts at the tight bounds themselves (the planes
//!   that cut exactly down to the geometry, which binning alone would only
//!   approximate).
//!
//! The child of an empty-space cut has its parent's references and reuses
//! its histograms ([`Histograms`]): about a fifth of the build time on
//! bunny00.
//!
//! Both cost O(N) per node: no global sort and no sorted-list bookkeeping.
//! Partitioning is exact (float comparisons against the chosen plane;
//! straddlers are clipped, "perfect splits"), so the SAH estimate is the
//! only approximate part (figures on [`BuildMethod::Binned`]).
//!
//! [`BuildMethod::Binned`]: super::BuildMethod::Binned

use super::BuildPrim;
use super::build::{Builder, EMPTY_MIN_FRACTION, Split};
use super::clip::split_prim_bounds;
use super::events::pos_key;
use crate::math::{Aabb, Vec3};

/// Most bins per axis (nodes of 65,536 or more references).
pub const BINS: usize = 4096;

/// Most bins per axis of nodes up to 512 references (`max(4, n)` below 32).
const SMALL_BINS: usize = 32;

/// A primitive reference of a binned node: the part of the primitive inside
/// the node has bounds `bounds` (always non-empty, inside the node box).
#[derive(Clone, Copy, Debug)]
pub(super) struct PrimRef {
    pub bounds: Aabb,
    pub prim: u32,
}

/// A binned node's references and their union.
pub(super) type RefList = (Vec<PrimRef>, Aabb);

/// The union of the references' bounds.
pub(super) fn tight_bounds(refs: &[PrimRef]) -> Aabb {
    refs.iter().fold(Aabb::EMPTY, |b, r| b.union(&r.bounds))
}

/// The per-axis histograms of reference minima (`starts`) and maxima
/// (`ends`) of the node the builder binned last. A node made by an
/// empty-space cut has exactly its parent's references, hence the same tight
/// bounds, bin count and histograms (binning depends on those alone, not on
/// the node box): it reuses them instead of binning again. Empty-space cuts
/// are about half of all splits, and a node is often trimmed on several
/// sides in a row.
#[derive(Default)]
pub(super) struct Histograms {
    /// `starts` of axis `a` at `[2·a·BINS..]`, `ends` at `[(2·a + 1)·BINS..]`.
    counts: Vec<u32>,
    bins: usize,
    /// The node (index in the node array) whose references they count.
    node: u32,
}

impl Histograms {
    pub(super) fn new() -> Self {
        Histograms {
            counts: vec![0; 6 * BINS],
            bins: 0,
            node: u32::MAX,
        }
    }

    /// Allocated for binning ([`Histograms::new`]), not the exact sweep's
    /// empty default.
    pub(super) fn is_allocated(&self) -> bool {
        !self.counts.is_empty()
    }

    /// Forgets which node was binned: node indices start again at 0 in each
    /// run of the build loop, so a cached histogram must not outlive one.
    pub(super) fn forget(&mut self) {
        self.node = u32::MAX;
    }
}

/// Fills the histograms of `refs` over `bins` bins per axis spanning
/// `tight` (`scale` = bins / extent, 0 on a flat axis) into `counts`
/// (layout of [`Histograms::counts`]).
#[inline(always)]
fn bin_refs(counts: &mut [u32], refs: &[PrimRef], tight: &Aabb, scale: Vec3, bins: usize) {
    let counts = &mut counts[..6 * BINS];
    for i in 0..6 {
        counts[i * BINS..i * BINS + bins].fill(0);
    }
    let offset = -tight.min;
    let top = (bins - 1) as i32;
    for r in refs {
        let lo = (r.bounds.min + offset) * scale;
        let hi = (r.bounds.max + offset) * scale;
        // `as i32` saturates (NaN → 0) and the clamp keeps the bin in range
        // (`% BINS`, a mask, lets the compiler drop the bounds checks).
        for a in 0..3 {
            counts[2 * a * BINS + (lo[a] as i32).clamp(0, top) as usize % BINS] += 1;
            counts[(2 * a + 1) * BINS + (hi[a] as i32).clamp(0, top) as usize % BINS] += 1;
        }
    }
}

impl Builder<'_> {
    /// Best binned SAH plane of node `node` with box `b` over `refs` (their
    /// union is `tight`), or `None` when no candidate beats the leaf cost less
    /// the `min_gain` margin ([`Builder::margin`]). Costs are those of the
    /// exact sweep ([`Builder::find_split`]) for the same counts.
    /// `same_prims_as` is the node whose references `refs` are unchanged
    /// (the parent of an empty-space cut), or `u32::MAX` (`NO_PARENT`).
    pub(super) fn find_split_binned(
        &mut self,
        refs: &[PrimRef],
        b: &Aabb,
        tight: &Aabb,
        area: f64,
        node: u32,
        same_prims_as: u32,
    ) -> Option<Split> {
        let sa = b.surface_area();
        if sa.is_nan() || sa <= 0.0 || !sa.is_finite() {
            return None;
        }
        // More bins than references would mostly evaluate empty bins;
        // large nodes get up to `BINS` (n/16, so evaluating the boundaries
        // stays cheaper than the binning pass).
        let n = refs.len();
        let bins = (n / 16).clamp(n.clamp(4, SMALL_BINS), BINS);
        let width = tight.max - tight.min;
        let scale = Vec3::select(width.cmpgt(Vec3::ZERO), bins as f32 / width, Vec3::ZERO);
        let h = &mut self.hist;
        if same_prims_as != u32::MAX && h.node == same_prims_as && h.bins == bins {
            // The parent's histograms (see `Histograms`); checked in debug
            // builds, which is every test build.
            #[cfg(debug_assertions)]
            {
                let mut fresh = vec![0; 6 * BINS];
                bin_refs(&mut fresh, refs, tight, scale, bins);
                debug_assert!(
                    (0..6).all(|i| fresh[i * BINS..i * BINS + bins] == h.counts[i * BINS..i * BINS + bins]),
                    "stale histograms reused"
                );
            }
        } else {
            bin_refs(&mut h.counts, refs, tight, scale, bins);
            h.bins = bins;
        }
        h.node = node;

        let n = n as u32;
        let inv_sa = 1.0 / sa;
        let ext = b.max - b.min;
        let (kt, ki, bonus) = (self.kt, self.ki, self.bonus);
        let mut best = self.leaf_bar(n, area);
        let mut found = false;
        // Per-axis terms: SA(child) / SA(node) = (d·sum2 + prod2) for a
        // child of extent d along the axis.
        let mut sum2 = [0f32; 3];
        let mut prod2 = [0f32; 3];
        for axis in 0..3 {
            let (e1, e2) = (ext[(axis + 1) % 3], ext[(axis + 2) % 3]);
            sum2[axis] = 2.0 * (e1 + e2) * inv_sa;
            prod2[axis] = 2.0 * e1 * e2 * inv_sa;
        }
        // Bin boundaries: a reference is counted below boundary `k` if its
        // minimum's bin is below `k`, above it if its maximum's is not
        // (estimates; the partition is exact). Interior boundaries always
        // have references on both sides (the extreme ones are in the first
        // and last bins), so no empty-space bonus applies: the cheapest
        // boundary per axis is found with the bare SAH formula, and only
        // that one goes through `consider` below. The three axes are swept
        // in lock step (lane = axis): three independent dependency chains
        // per boundary instead of one (10 % of the bunny00 build). A flat
        // axis' lane is computed and ignored.
        let step: [f32; 3] = std::array::from_fn(|a| (tight.max[a] - tight.min[a]) / bins as f32);
        let (tl, lo, hi) = (tight.min.to_array(), b.min.to_array(), b.max.to_array());
        let counts = &self.hist.counts[..6 * BINS];
        let (mut nl, mut nr) = ([0u32; 3], [n; 3]);
        let (mut best_k, mut best_c) = ([0u32; 3], [f32::INFINITY; 3]);
        for k in 1..bins {
            for a in 0..3 {
                nl[a] += counts[2 * a * BINS + k - 1];
                nr[a] -= counts[(2 * a + 1) * BINS + k - 1];
                let p = tl[a] + step[a] * k as f32;
                // (P_L·N_L + P_R·N_R) of `consider`, without K_T and K_I.
                let c = ((p - lo[a]) * sum2[a] + prod2[a]) * nl[a] as f32
                    + ((hi[a] - p) * sum2[a] + prod2[a]) * nr[a] as f32;
                let better = c < best_c[a];
                best_c[a] = if better { c } else { best_c[a] };
                best_k[a] = if better { k as u32 } else { best_k[a] };
            }
        }

        for axis in 0..3 {
            let (lo, hi) = (b.min[axis], b.max[axis]);
            if hi <= lo {
                continue;
            }
            let min_gap = EMPTY_MIN_FRACTION * (hi - lo);
            let (sum2, prod2) = (sum2[axis], prod2[axis]);
            let mut consider = |p: f32, nl: u32, nr: u32, planar_left: bool| {
                if !(p > lo && p < hi) {
                    return;
                }
                let (dl, dr) = (p - lo, hi - p);
                let mut c = kt + ki * ((dl * sum2 + prod2) * nl as f32 + (dr * sum2 + prod2) * nr as f32);
                if (nl == 0 && dl >= min_gap) || (nr == 0 && dr >= min_gap) {
                    c *= bonus;
                }
                if c < best.cost {
                    best = Split {
                        cost: c,
                        axis,
                        key: pos_key(p),
                        planar_left,
                        n_below: nl,
                        n_above: nr,
                    };
                    found = true;
                }
            };
            // Empty-space cuts down to the geometry. Every reference lies
            // on one side of them (planar ones in the plane go with the rest).
            let (tl, th) = (tight.min[axis], tight.max[axis]);
            consider(tl, 0, n, false);
            consider(th, n, 0, true);
            let k = best_k[axis] as usize;
            if scale[axis] == 0.0 || k == 0 {
                continue;
            }
            // The counts at the chosen boundary.
            let starts = &counts[2 * axis * BINS..2 * axis * BINS + k];
            let ends = &counts[(2 * axis + 1) * BINS..(2 * axis + 1) * BINS + k];
            let below: u32 = starts.iter().sum();
            let above = n - ends.iter().sum::<u32>();
            consider(tl + step[axis] * k as f32, below, above, false);
        }
        found.then_some(best)
    }

    /// Splits a binned node with box `b` at `s`: (below, above) references,
    /// straddlers clipped to each child ("perfect splits").
    /// `tight` is the union of `refs`' bounds.
    pub(super) fn split_binned(&mut self, refs: Vec<PrimRef>, tight: Aabb, b: &Aabb, s: &Split) -> (RefList, RefList) {
        let axis = s.axis;
        let p = super::events::key_pos(s.key);
        if s.n_below == 0 || s.n_above == 0 {
            // Empty-space cut at the tight bounds: nothing to move, and the
            // references (so their union) are the parent's.
            return if s.n_below == 0 {
                ((Vec::new(), Aabb::EMPTY), (refs, tight))
            } else {
                ((refs, tight), (Vec::new(), Aabb::EMPTY))
            };
        }
        let mut left = self.ref_pool.pop().unwrap_or_default();
        let mut right = self.ref_pool.pop().unwrap_or_default();
        let (mut tl, mut tr) = (Aabb::EMPTY, Aabb::EMPTY);
        for &r in &refs {
            let (a0, a1) = (r.bounds.min[axis], r.bounds.max[axis]);
            if a0 == a1 && a0 == p {
                if s.planar_left {
                    left.push(r);
                    tl = tl.union(&r.bounds);
                } else {
                    right.push(r);
                    tr = tr.union(&r.bounds);
                }
            } else if a1 <= p {
                left.push(r);
                tl = tl.union(&r.bounds);
            } else if a0 >= p {
                right.push(r);
                tr = tr.union(&r.bounds);
            } else {
                let prim: &BuildPrim = &self.prims[r.prim as usize];
                let (l, rr) = split_prim_bounds(prim, b, axis, p);
                if let Some(bounds) = l {
                    left.push(PrimRef { bounds, prim: r.prim });
                    tl = tl.union(&bounds);
                }
                if let Some(bounds) = rr {
                    right.push(PrimRef { bounds, prim: r.prim });
                    tr = tr.union(&bounds);
                }
            }
        }
        self.give_back_refs(refs);
        ((left, tl), (right, tr))
    }

    /// Returns a reference array to the pool (keeps its capacity).
    pub(super) fn give_back_refs(&mut self, mut v: Vec<PrimRef>) {
        if v.capacity() > 0 {
            v.clear();
            self.ref_pool.push(v);
        }
    }
}
