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
//! Both cost O(N) per node: no global sort and no sorted-list bookkeeping.
//! Partitioning is exact (float comparisons against the chosen plane;
//! straddlers are clipped, "perfect splits"), so the SAH estimate is the
//! only approximate part (figures on [`BuildMethod::Binned`]).
//!
//! [`BuildMethod::Binned`]: super::BuildMethod::Binned

use super::BuildPrim;
use super::build::{Builder, EMPTY_MIN_FRACTION, Split, pos_key};
use super::clip::split_prim_bounds;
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

impl Builder<'_> {
    /// Best binned SAH plane of a node with box `b` over `refs` (their union
    /// is `tight`), or `None` when no candidate beats the leaf cost less the
    /// `min_gain` margin ([`Builder::margin`]). Costs are those of the exact sweep
    /// ([`Builder::find_split`]) for the same counts.
    pub(super) fn find_split_binned(&self, refs: &[PrimRef], b: &Aabb, tight: &Aabb, area: f64) -> Option<Split> {
        // More bins than references would mostly evaluate empty bins;
        // large nodes get up to `BINS` (n/16, so evaluating the boundaries
        // stays cheaper than the binning pass). The histograms live on the
        // stack, sized for the common case of small nodes.
        let n = refs.len();
        let bins = (n / 16).clamp(n.clamp(4, SMALL_BINS), BINS);
        // Histogram arrays sized to the tier (zeroing 96 KB per node for
        // the largest would show in the build time).
        if bins <= SMALL_BINS {
            self.find_split_bins::<SMALL_BINS>(refs, b, tight, area, bins)
        } else if bins <= 256 {
            self.find_split_bins::<256>(refs, b, tight, area, bins)
        } else {
            self.find_split_bins::<BINS>(refs, b, tight, area, bins)
        }
    }

    /// [`Builder::find_split_binned`] with `bins ≤ B` bins per axis.
    #[inline(always)]
    fn find_split_bins<const B: usize>(
        &self,
        refs: &[PrimRef],
        b: &Aabb,
        tight: &Aabb,
        area: f64,
        bins: usize,
    ) -> Option<Split> {
        let sa = b.surface_area();
        if sa.is_nan() || sa <= 0.0 || !sa.is_finite() {
            return None;
        }
        let n = refs.len() as u32;
        let inv_sa = 1.0 / sa;
        let ext = b.max - b.min;
        let (kt, ki, bonus) = (self.kt, self.ki, self.bonus);
        let mut best = self.leaf_bar(n, area);
        let mut found = false;

        // Histograms of reference minima and maxima per axis, one pass.
        let width = tight.max - tight.min;
        let scale = Vec3::select(width.cmpgt(Vec3::ZERO), bins as f32 / width, Vec3::ZERO);
        let offset = -tight.min;
        let top = (bins - 1) as i32;
        let mut starts = [[0u32; B]; 3];
        let mut ends = [[0u32; B]; 3];
        for r in refs {
            let lo = (r.bounds.min + offset) * scale;
            let hi = (r.bounds.max + offset) * scale;
            // `as i32` saturates (NaN → 0) and the clamp keeps the bin in
            // range; `% B` (a mask) only lets the compiler drop the checks.
            for a in 0..3 {
                starts[a][(lo[a] as i32).clamp(0, top) as usize % B] += 1;
                ends[a][(hi[a] as i32).clamp(0, top) as usize % B] += 1;
            }
        }

        for axis in 0..3 {
            let (lo, hi) = (b.min[axis], b.max[axis]);
            if hi <= lo {
                continue;
            }
            let min_gap = EMPTY_MIN_FRACTION * (hi - lo);
            let (e1, e2) = (ext[(axis + 1) % 3], ext[(axis + 2) % 3]);
            let sum2 = 2.0 * (e1 + e2) * inv_sa;
            let prod2 = 2.0 * e1 * e2 * inv_sa;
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
            if scale[axis] == 0.0 {
                continue;
            }
            // Bin boundaries: a reference is counted below boundary `k` if
            // its minimum's bin is below `k`, above it if its maximum's is
            // not (estimates; the partition is exact).
            // Interior boundaries always have references on both sides (the
            // extreme ones are in the first and last bins), so no empty-space
            // bonus applies: the cheapest is found with the bare SAH formula
            // and only that one goes through `consider`.
            let step = (th - tl) / bins as f32;
            let (starts, ends) = (&starts[axis][..bins], &ends[axis][..bins]);
            let (mut nl, mut nr) = (0u32, n);
            let (mut best_k, mut best_c, mut best_n) = (0, f32::INFINITY, (0, 0));
            for k in 1..bins {
                nl += starts[k - 1];
                nr -= ends[k - 1];
                let p = tl + step * k as f32;
                let (fl, fr) = (nl as f32, nr as f32);
                // (P_L·N_L + P_R·N_R) of `consider`, without K_T and K_I.
                let c = ((p - lo) * sum2 + prod2) * fl + ((hi - p) * sum2 + prod2) * fr;
                if c < best_c {
                    best_c = c;
                    best_k = k;
                    best_n = (nl, nr);
                }
            }
            if best_k > 0 {
                consider(tl + step * best_k as f32, best_n.0, best_n.1, false);
            }
        }
        found.then_some(best)
    }

    /// Splits a binned node with box `b` at `s`: (below, above) references,
    /// straddlers clipped to each child ("perfect splits").
    pub(super) fn split_binned(&mut self, refs: Vec<PrimRef>, b: &Aabb, s: &Split) -> (RefList, RefList) {
        let axis = s.axis;
        let p = super::build::key_pos(s.key);
        if s.n_below == 0 || s.n_above == 0 {
            // Empty-space cut at the tight bounds: nothing to move.
            let tight = tight_bounds(&refs);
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
