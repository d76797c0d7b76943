//! SAH tree construction in O(N log N), by one of two split searches
//! ([`super::BuildMethod`]): the exact sweep of Wald & Havran, "On building
//! fast kd-trees for ray tracing, and on doing that in O(N log N)" (2006),
//! or binned SAH (`binned.rs`). The exact sweep is the default.
//!
//! Exact sweep, outline:
//! - Every primitive contributes, per axis, either a *start* and an *end*
//!   event at its bounds or one *planar* event when it is flat on that axis.
//!   Events are generated and sorted once per axis, at the root.
//! - Each node owns three sorted event lists (one per axis). The best plane
//!   is found by one linear sweep per axis (SAH with empty-space bonus;
//!   primitives lying in the plane go to whichever side is cheaper).
//! - Splitting classifies primitives as left-only, right-only or straddling
//!   from the split axis' events alone (a flag array indexed by primitive),
//!   then filters every list in order. Straddlers are clipped against each
//!   child box ("perfect splits"): only the children they really overlap
//!   get them, with their clipped bounds; their few new events are sorted
//!   and merged into the filtered lists. Lists therefore stay sorted without
//!   any per-node sort of the whole list.
//! - Empty-space cuts (the sweep puts no primitive on one side; about 58 %
//!   of all splits on bunny00) move the parent's lists to the non-empty
//!   child untouched.
//!
//! Both kinds of node:
//! - A node becomes a leaf when no plane beats the leaf cost
//!   `intersect_cost · N` by the `min_gain` margin (SAH termination); the
//!   depth bound is only a safety net.
//! - The build is iterative (explicit stack) and writes nodes directly in
//!   depth-first order: the below child is the next node, the above child's
//!   index is patched into the parent when that child is emitted.
//! - Parallel (rayon): the top of the tree is built on the calling thread
//!   until nodes hold at most N/64 primitives; those subtrees are built by
//!   the same loop on the worker threads (one builder each) and spliced
//!   into the depth-first layout. Scenes under 64 · 512 primitives are
//!   built on one thread. The split depends on N alone, and the result
//!   is the sequential build's, node for node and index for index
//!   (`parallel_build_equals_the_sequential_one`), on any number of cores.
//!
//! Cost: O(N log N) either way (measured exponent ≈ 1.05 for 10k–1.2M
//! triangles, `kdray bench`), but not at the 50 ms target for bunny00 on
//! the 2-core development machine. The time is spread evenly over the ~30
//! levels, not concentrated in the few large nodes; per node it goes to the
//! split search (binning or sweep), the partition, and clipping straddlers
//! (about a quarter of the binned build).

use super::binned::{Histograms, PrimRef, tight_bounds};
use super::clip::{prim_is_finite, split_prim_bounds};
use super::{BuildMethod, BuildOptions, BuildPrim, KdNode, KdTree, MAX_DEPTH};
use crate::math::{Aabb, Vec3};

/// Figures of a built tree (also reported by `--stats-json` and `kdray bench`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BuildStats {
    pub nodes: usize,
    pub leaves: usize,
    pub empty_leaves: usize,
    /// Total primitive references in leaves (≥ primitive count: straddlers
    /// are referenced once per leaf).
    pub prim_refs: usize,
    pub max_depth: u32,
    /// Expected cost of a ray query under the SAH model, in units of one
    /// primitive intersection (`intersect_cost`): Σ over leaves of
    /// `P(leaf)·N(leaf)` plus Σ over interior nodes of
    /// `P(node)·traversal_cost/intersect_cost`, with `P = SA(node)/SA(root)`.
    /// A single leaf over `N` primitives costs `N`.
    pub sah_cost: f64,
    /// Mean primitive count over non-empty leaves.
    pub mean_prims_per_leaf: f64,
}

/// Bounds of one build primitive.
pub fn prim_bounds(p: &BuildPrim) -> Aabb {
    match *p {
        BuildPrim::Triangle(v) => Aabb::from_points(&v),
        BuildPrim::Sphere { center, radius } => {
            let r = Vec3::splat(radius.max(0.0));
            Aabb::new(center - r, center + r)
        }
    }
}

use super::events::*;

// ---- Builder ----------------------------------------------------------------

/// Classification of a primitive against the chosen plane (flag array).
const LEFT: u8 = 0;
const RIGHT: u8 = 1;
const BOTH: u8 = 2;

const NO_PARENT: u32 = u32::MAX;

/// The empty-space bonus is granted only when the empty child spans at
/// least this fraction of the node along the split axis. Without it the
/// bonus makes cutting off an arbitrarily thin empty sliver cheaper than a
/// leaf (`(1 - bonus)·(K_T + K_I·N·P) < K_I·N` for `P → 1`), and since
/// perfect splits keep creating new positions just inside each child box
/// the build would cascade down to `MAX_DEPTH` in slivers.
pub(super) const EMPTY_MIN_FRACTION: f32 = 0.1;

/// A node's event lists and primitive count.
type EventLists = ([Vec<u64>; 3], u32);

/// A node waiting to be emitted: its box, depth, primitive count and its
/// three sorted event lists. `parent` is the interior node whose above-child
/// index must be patched when this node is emitted (`NO_PARENT` for the root
/// and for below children, which need no patch).
struct Task {
    prims: NodePrims,
    bounds: Aabb,
    depth: u32,
    n: u32,
    parent: u32,
    /// The node whose primitives this one has unchanged (the parent, for
    /// both children of an empty-space cut: the empty one never searches),
    /// else `NO_PARENT`.
    same_prims_as: u32,
}

/// Subtrees built in parallel: the top of the tree sets aside subtrees of
/// at most `N / PARALLEL_SUBTREES` primitives (at least
/// [`PARALLEL_MIN_PRIMS`]), about this many, for the worker threads.
const PARALLEL_SUBTREES: u32 = 64;
/// Smaller subtrees are built where they are met (not worth a task).
const PARALLEL_MIN_PRIMS: u32 = 512;

/// One run of the build loop ([`Builder::run`]): a subtree's nodes and
/// primitive indices (indices and offsets from 0), its figures, and the
/// tasks it set aside with the placeholder node each replaces.
struct Run {
    nodes: Vec<KdNode>,
    prim_indices: Vec<u32>,
    stats: BuildStats,
    sah: f64,
    deferred: Vec<(u32, Deferred)>,
}

/// A task set aside for a worker; the worker takes its primitives out (a
/// `Mutex` so that workers can share the list).
struct Deferred {
    prims: std::sync::Mutex<Option<NodePrims>>,
    bounds: Aabb,
    depth: u32,
    n: u32,
}

impl Deferred {
    fn new(t: Task) -> Self {
        Deferred {
            prims: std::sync::Mutex::new(Some(t.prims)),
            bounds: t.bounds,
            depth: t.depth,
            n: t.n,
        }
    }

    fn take(&self) -> NodePrims {
        self.prims
            .lock()
            .expect("no worker panicked holding it")
            .take()
            .expect("each deferred task is built once")
    }
}

/// The tree of `top` with each placeholder replaced by its subtree, in the
/// depth-first order the sequential build writes: node `i` of `top` moves
/// to the position after everything before it (subtrees included), child
/// indices and primitive offsets follow, and primitive indices are laid out
/// in node order, as the sequential build appends them.
fn assemble(top: &mut Run, subs: &[Run]) -> (Vec<KdNode>, Vec<u32>) {
    if subs.is_empty() {
        return (std::mem::take(&mut top.nodes), std::mem::take(&mut top.prim_indices));
    }
    let mut hole = vec![usize::MAX; top.nodes.len()];
    for (k, (slot, _)) in top.deferred.iter().enumerate() {
        hole[*slot as usize] = k;
    }
    let mut new_index = Vec::with_capacity(top.nodes.len());
    let mut pos = 0u32;
    for &h in &hole {
        new_index.push(pos);
        pos += if h == usize::MAX { 1 } else { subs[h].nodes.len() as u32 };
    }
    let mut nodes = Vec::with_capacity(pos as usize);
    let refs = top.prim_indices.len() + subs.iter().map(|s| s.prim_indices.len()).sum::<usize>();
    let mut prims = Vec::with_capacity(refs);
    for (i, n) in top.nodes.iter().enumerate() {
        if hole[i] != usize::MAX {
            let sub = &subs[hole[i]];
            let (base, pbase) = (nodes.len() as u32, prims.len() as u32);
            nodes.extend(sub.nodes.iter().map(|m| {
                if m.is_leaf() {
                    KdNode::leaf(m.prim_offset() + pbase, m.prim_count())
                } else {
                    KdNode::interior(m.axis() as u32, m.split(), m.above_child() + base)
                }
            }));
            prims.extend_from_slice(&sub.prim_indices);
        } else if n.is_leaf() {
            let (off, count) = (n.prim_offset() as usize, n.prim_count() as usize);
            nodes.push(KdNode::leaf(prims.len() as u32, count as u32));
            prims.extend_from_slice(&top.prim_indices[off..off + count]);
        } else {
            nodes.push(KdNode::interior(
                n.axis() as u32,
                n.split(),
                new_index[n.above_child() as usize],
            ));
        }
    }
    (nodes, prims)
}

/// The primitives of a node waiting to be emitted.
enum NodePrims {
    /// Three event lists sorted by (position, type), one per axis (the
    /// exact sweep).
    Events([Vec<u64>; 3]),
    /// References with clipped bounds, and their union (binned SAH).
    Refs(Vec<PrimRef>, Aabb),
}

#[derive(Clone, Copy, Debug)]
pub(super) struct Split {
    pub cost: f32,
    pub axis: usize,
    pub key: u32,
    pub planar_left: bool,
    /// The sweep's counts for the chosen side of planar primitives (before
    /// clipping: a straddler counts on both sides); for a binned node the
    /// histogram estimates, exact only at the tight-bound cuts. One of them
    /// 0 means an empty-space cut (binning only reports 0 for those cuts).
    pub n_below: u32,
    pub n_above: u32,
}

pub(super) struct Builder<'a> {
    pub prims: &'a [BuildPrim],
    pub kt: f32,
    pub ki: f32,
    pub bonus: f32,
    depth_limit: u32,
    min_gain: f64,
    side: Vec<u8>,
    /// Recycled event vectors (keep their capacity: no per-node allocation
    /// once the pool is warm).
    pool: Vec<Vec<u64>>,
    new_l: [Vec<u64>; 3],
    new_r: [Vec<u64>; 3],
    straddlers: Vec<u32>,
    /// Recycled reference arrays of binned nodes.
    pub ref_pool: Vec<Vec<PrimRef>>,
    /// The binned node histograms (kept for the child of an empty-space cut).
    pub hist: Histograms,
}

impl<'a> Builder<'a> {
    /// SAH termination: a split must beat the leaf cost by at least
    /// `min_gain / P(node)` (see `BuildOptions::min_gain`); `area` is `P(node)`.
    pub(super) fn margin(&self, area: f64) -> f32 {
        if area > 0.0 {
            (self.min_gain / area).min(f32::MAX as f64) as f32
        } else {
            f32::MAX
        }
    }

    /// The cost a split of a node with `n` primitives and probability
    /// `area` must beat (leaf cost less the margin), as a placeholder split.
    pub(super) fn leaf_bar(&self, n: u32, area: f64) -> Split {
        Split {
            cost: self.ki * n as f32 - self.margin(area),
            axis: 0,
            key: 0,
            planar_left: false,
            n_below: 0,
            n_above: 0,
        }
    }

    fn take_vec(&mut self) -> Vec<u64> {
        self.pool.pop().unwrap_or_default()
    }

    fn give_back(&mut self, mut v: Vec<u64>) {
        if v.capacity() > 0 {
            v.clear();
            self.pool.push(v);
        }
    }

    /// Best SAH plane of a node, or `None` when no plane beats the leaf
    /// cost. One sweep per axis over the sorted events: at each distinct
    /// position `p`, with `pe`/`pp`/`ps` end/planar/start events there,
    /// `N_R` drops by `pe + pp`, the plane is evaluated with `N_P = pp`
    /// primitives in it, then `N_L` grows by `ps + pp`. Only planes strictly
    /// inside the box are considered (a plane on a face cuts off nothing).
    fn find_split(&self, ev: &[Vec<u64>; 3], b: &Aabb, n_prims: u32, area: f64) -> Option<Split> {
        let sa = b.surface_area();
        if sa.is_nan() || sa <= 0.0 || !sa.is_finite() {
            return None;
        }
        let inv_sa = 1.0 / sa;
        let ext = b.max - b.min;
        let (kt, ki, bonus) = (self.kt, self.ki, self.bonus);
        let mut best = self.leaf_bar(n_prims, area);
        let mut found = false;
        for axis in 0..3 {
            let (lo, hi) = (b.min[axis], b.max[axis]);
            if hi <= lo {
                continue;
            }
            let (klo, khi) = (pos_key(lo), pos_key(hi));
            let min_gap = EMPTY_MIN_FRACTION * (hi - lo);
            let (e1, e2) = (ext[(axis + 1) % 3], ext[(axis + 2) % 3]);
            // SA(child) = 2·(d·(e1 + e2) + e1·e2) for extent d along `axis`.
            let sum2 = 2.0 * (e1 + e2) * inv_sa;
            let prod2 = 2.0 * e1 * e2 * inv_sa;
            let list = &ev[axis];
            let len = list.len();
            let mut nl = 0u32;
            let mut nr = n_prims;
            let mut i = 0;
            while i < len {
                let k = ev_key(list[i]);
                let (mut pe, mut pp, mut ps) = (0u32, 0u32, 0u32);
                while i < len && ev_key(list[i]) == k {
                    let ty = ev_type(list[i]);
                    pe += (ty == END) as u32;
                    pp += (ty == PLANAR) as u32;
                    ps += (ty == START) as u32;
                    i += 1;
                }
                nr -= pe + pp;
                if k > klo && k < khi {
                    let p = key_pos(k);
                    let (dl, dr) = (p - lo, hi - p);
                    let pl = dl * sum2 + prod2;
                    let pr = dr * sum2 + prod2;
                    let (fl, fr) = (nl as f32, nr as f32);
                    let (gap_l, gap_r) = (dl >= min_gap, dr >= min_gap);
                    if pp == 0 {
                        let mut c = kt + ki * (pl * fl + pr * fr);
                        if (nl == 0 && gap_l) || (nr == 0 && gap_r) {
                            c *= bonus;
                        }
                        if c < best.cost {
                            best = Split {
                                cost: c,
                                axis,
                                key: k,
                                planar_left: false,
                                n_below: nl,
                                n_above: nr,
                            };
                            found = true;
                        }
                    } else {
                        // Planar primitives on the left, then on the right.
                        let fp = pp as f32;
                        let mut cl = kt + ki * (pl * (fl + fp) + pr * fr);
                        if (nl + pp == 0 && gap_l) || (nr == 0 && gap_r) {
                            cl *= bonus;
                        }
                        let mut cr = kt + ki * (pl * fl + pr * (fr + fp));
                        if (nl == 0 && gap_l) || (nr + pp == 0 && gap_r) {
                            cr *= bonus;
                        }
                        let (c, planar_left) = if cl <= cr { (cl, true) } else { (cr, false) };
                        if c < best.cost {
                            let (n_below, n_above) = if planar_left { (nl + pp, nr) } else { (nl, nr + pp) };
                            best = Split {
                                cost: c,
                                axis,
                                key: k,
                                planar_left,
                                n_below,
                                n_above,
                            };
                            found = true;
                        }
                    }
                }
                nl += ps + pp;
            }
        }
        found.then_some(best)
    }

    /// Splits a node with box `bounds`, `n` primitives and event lists `ev`
    /// at `s`, returning the (below, above) lists and counts. Consumes the
    /// parent's lists (they go back to the pool or move to a child).
    fn split(&mut self, ev: [Vec<u64>; 3], bounds: &Aabb, n: u32, s: Split) -> (EventLists, EventLists) {
        let axis = s.axis;
        let kp = s.key;
        let p = key_pos(kp);
        if s.n_below == 0 || s.n_above == 0 {
            // Empty-space cut (about half of all splits on meshes): nothing
            // straddles, every primitive keeps its events, so the parent's
            // lists move to the non-empty child as they are.
            let full = (ev, n);
            let empty = (Default::default(), 0);
            return if s.n_below == 0 { (empty, full) } else { (full, empty) };
        }
        // 1. Classify from the split axis alone. A START precedes its END
        //    (strictly smaller position), so one pass suffices: START sets
        //    RIGHT or BOTH, a later END at or before the plane turns it LEFT.
        let mut n_left = 0u32;
        let mut n_right = 0u32;
        self.straddlers.clear();
        for &e in &ev[axis] {
            let k = ev_key(e);
            let prim = ev_prim(e);
            match ev_type(e) {
                START => {
                    if k >= kp {
                        self.side[prim] = RIGHT;
                        n_right += 1;
                    } else {
                        self.side[prim] = BOTH;
                    }
                }
                END => {
                    if k <= kp {
                        self.side[prim] = LEFT;
                        n_left += 1;
                    } else if self.side[prim] == BOTH {
                        self.straddlers.push(prim as u32);
                    }
                }
                _ => {
                    let left = k < kp || (k == kp && s.planar_left);
                    self.side[prim] = if left { LEFT } else { RIGHT };
                    if left {
                        n_left += 1;
                    } else {
                        n_right += 1;
                    }
                }
            }
        }
        // 2. Perfect splits: clip straddlers against the node box and split
        //    the polygon at the plane; each child gets the part inside it.
        for a in 0..3 {
            self.new_l[a].clear();
            self.new_r[a].clear();
        }
        for i in 0..self.straddlers.len() {
            let prim = self.straddlers[i];
            let (l, r) = split_prim_bounds(&self.prims[prim as usize], bounds, axis, p);
            if let Some(cb) = l {
                push_events(&mut self.new_l, &cb, prim);
                n_left += 1;
            }
            if let Some(cb) = r {
                push_events(&mut self.new_r, &cb, prim);
                n_right += 1;
            }
        }
        for a in 0..3 {
            self.new_l[a].sort_unstable();
            self.new_r[a].sort_unstable();
            // Sentinels: no event compares above u64::MAX.
            self.new_l[a].push(u64::MAX);
            self.new_r[a].push(u64::MAX);
        }
        // 3. Filter each list in order (branch-free: write to both outputs,
        //    advance the one the primitive belongs to), merging in the
        //    straddlers' new events on the way: a new event is emitted just
        //    before the first parent event above it, so both stay sorted.
        let parent_ev = ev;
        let mut left_ev: [Vec<u64>; 3] = [self.take_vec(), self.take_vec(), self.take_vec()];
        let mut right_ev: [Vec<u64>; 3] = [self.take_vec(), self.take_vec(), self.take_vec()];
        for (a, src) in parent_ev.into_iter().enumerate() {
            let (l, r) = (&mut left_ev[a], &mut right_ev[a]);
            let (nl, nr) = (&self.new_l[a][..], &self.new_r[a][..]);
            l.resize(src.len() + nl.len(), 0);
            r.resize(src.len() + nr.len(), 0);
            let (mut il, mut ir, mut jl, mut jr) = (0usize, 0usize, 0usize, 0usize);
            let side = &self.side[..];
            for &e in &src {
                while nl[jl] < e {
                    l[il] = nl[jl];
                    il += 1;
                    jl += 1;
                }
                while nr[jr] < e {
                    r[ir] = nr[jr];
                    ir += 1;
                    jr += 1;
                }
                let sd = side[ev_prim(e)];
                l[il] = e;
                r[ir] = e;
                il += (sd == LEFT) as usize;
                ir += (sd == RIGHT) as usize;
            }
            let (tl, tr) = (nl.len() - 1 - jl, nr.len() - 1 - jr);
            l[il..il + tl].copy_from_slice(&nl[jl..nl.len() - 1]);
            r[ir..ir + tr].copy_from_slice(&nr[jr..nr.len() - 1]);
            l.truncate(il + tl);
            r.truncate(ir + tr);
            self.give_back(src);
        }
        #[cfg(debug_assertions)]
        for a in 0..3 {
            let cl = left_ev[a].iter().filter(|&&e| ev_type(e) != END).count();
            let cr = right_ev[a].iter().filter(|&&e| ev_type(e) != END).count();
            debug_assert_eq!((cl, cr), (n_left as usize, n_right as usize), "axis {a}");
        }
        ((left_ev, n_left), (right_ev, n_right))
    }

    /// The sorted event lists of references (the root of an exact build).
    fn events_of(&mut self, refs: &[PrimRef]) -> [Vec<u64>; 3] {
        let mut ev = [self.take_vec(), self.take_vec(), self.take_vec()];
        for r in refs {
            push_events(&mut ev, &r.bounds, r.prim);
        }
        let mut tmp = self.take_vec();
        for l in ev.iter_mut() {
            if l.len() > 1024 {
                radix_sort_events(l, &mut tmp);
            } else {
                l.sort_unstable();
            }
        }
        self.give_back(tmp);
        ev
    }
}

impl KdTree {
    /// Builds the SAH tree over `prims` (primitive id = index in the slice).
    ///
    /// Primitives with non-finite coordinates are left out (no query can
    /// return them). Degenerate ones (zero-area triangles, radius-0 spheres)
    /// are kept; they cost a little and never hit.
    ///
    /// # Panics
    /// If `prims.len() ≥ 2^30` (the event and node encodings hold 30 bits).
    pub fn build(prims: &[BuildPrim], opts: &BuildOptions) -> KdTree {
        Self::build_impl(prims, opts, true)
    }

    /// [`KdTree::build`]; `parallel = false` builds everything on this
    /// thread in one run (the reference the parallel build must equal).
    fn build_impl(prims: &[BuildPrim], opts: &BuildOptions, parallel: bool) -> KdTree {
        assert!(prims.len() < (1 << PRIM_BITS), "too many primitives for the k-d tree");
        let depth_limit = opts.max_depth.min(MAX_DEPTH);
        let ki = if opts.intersect_cost > 0.0 {
            opts.intersect_cost
        } else {
            1.0
        };
        let kt = opts.traversal_cost.max(0.0);
        let bonus = 1.0 - opts.empty_bonus.clamp(0.0, 1.0);

        // Root references.
        let mut refs = Vec::with_capacity(prims.len());
        let mut bounds = Aabb::EMPTY;
        let mut prim_areas = Vec::with_capacity(prims.len());
        for (i, p) in prims.iter().enumerate() {
            if !prim_is_finite(p) {
                continue;
            }
            let b = prim_bounds(p);
            bounds = bounds.union(&b);
            refs.push(PrimRef {
                bounds: b,
                prim: i as u32,
            });
            let a = b.surface_area();
            if a > 0.0 && a.is_finite() {
                prim_areas.push(a);
            }
        }
        let n = refs.len() as u32;
        let root_sa = bounds.surface_area() as f64;
        let inv_root_sa = if root_sa > 0.0 && root_sa.is_finite() {
            1.0 / root_sa
        } else {
            0.0
        };
        // The probability of a typical leaf, the unit of `min_gain`: 1/N, or
        // the median primitive's box relative to the root box where that is
        // smaller. 1/N alone assumes the primitives tile the root box; one
        // huge primitive (a ground sphere of radius 1e6 under a 1 m scene)
        // makes every other node's probability ~1e-12 and the margin so
        // large that nothing splits: 6,600 primitives in 6 leaves,
        // tests/extreme_degenerate.rs.
        let typical_p = if prim_areas.is_empty() {
            1.0 / n.max(1) as f64
        } else {
            let mid = prim_areas.len() / 2;
            let (_, median, _) = prim_areas.select_nth_unstable_by(mid, f32::total_cmp);
            (1.0 / n.max(1) as f64).min(*median as f64 * inv_root_sa)
        };
        drop(prim_areas);

        let b = Builder {
            prims,
            kt,
            ki,
            bonus,
            depth_limit,
            min_gain: opts.min_gain.max(0.0) as f64 * ki as f64 * typical_p,
            side: if opts.method == BuildMethod::Exact {
                vec![BOTH; prims.len()]
            } else {
                Vec::new()
            },
            pool: Vec::new(),
            new_l: Default::default(),
            new_r: Default::default(),
            straddlers: Vec::new(),
            ref_pool: Vec::new(),
            hist: if opts.method == BuildMethod::Binned {
                Histograms::new()
            } else {
                Histograms::default()
            },
        };
        let mut b = b;
        let root = if opts.method == BuildMethod::Binned {
            let tight = tight_bounds(&refs);
            NodePrims::Refs(refs, tight)
        } else {
            NodePrims::Events(b.events_of(&refs))
        };
        let root = Task {
            prims: root,
            bounds,
            depth: 0,
            n,
            parent: NO_PARENT,
            same_prims_as: NO_PARENT,
        };
        // The top of the tree on this thread; subtrees of at most
        // `defer_below` primitives (but at least PARALLEL_MIN_PRIMS) are
        // set aside and built in parallel, each by the same loop. The split
        // depends on N only, never on the number of threads, and the
        // assembly reproduces the sequential depth-first layout exactly.
        // Below PARALLEL_SUBTREES · PARALLEL_MIN_PRIMS primitives the whole
        // tree is built here (its subtrees would be too small to share).
        let defer_below = n / PARALLEL_SUBTREES;
        let parallel = parallel && defer_below >= PARALLEL_MIN_PRIMS;
        let mut top = b.run(root, inv_root_sa, parallel.then_some(defer_below), n as usize);
        let subs: Vec<Run> = {
            use rayon::prelude::*;
            // One builder (with its N-byte scratch) per worker thread, not
            // per job.
            let threads = rayon::current_num_threads().max(1);
            let workers: Vec<std::sync::Mutex<Builder>> = if top.deferred.is_empty() {
                Vec::new()
            } else {
                (0..threads).map(|_| std::sync::Mutex::new(b.worker())).collect()
            };
            top.deferred
                .par_iter()
                .map(|(_, t)| {
                    let slot = rayon::current_thread_index().unwrap_or(0) % threads;
                    let mut w = workers[slot].lock().expect("no worker panicked holding it");
                    let t = Task {
                        prims: t.take(),
                        bounds: t.bounds,
                        depth: t.depth,
                        n: t.n,
                        parent: NO_PARENT,
                        // The parent's cached histograms are the top
                        // builder's: recomputed (the same figures).
                        same_prims_as: NO_PARENT,
                    };
                    let n = t.n as usize;
                    w.run(t, inv_root_sa, None, n)
                })
                .collect()
        };
        let (nodes, prim_indices) = assemble(&mut top, &subs);
        let mut stats = top.stats;
        let mut sah = top.sah;
        for r in &subs {
            stats.leaves += r.stats.leaves;
            stats.empty_leaves += r.stats.empty_leaves;
            stats.max_depth = stats.max_depth.max(r.stats.max_depth);
            sah += r.sah;
        }
        stats.nodes = nodes.len();
        stats.prim_refs = prim_indices.len();
        stats.sah_cost = sah;
        let full = stats.leaves - stats.empty_leaves;
        stats.mean_prims_per_leaf = if full > 0 {
            stats.prim_refs as f64 / full as f64
        } else {
            0.0
        };
        KdTree {
            nodes,
            prim_indices,
            bounds,
            max_depth: stats.max_depth,
            stats,
        }
    }
}

impl<'a> Builder<'a> {
    /// A builder with this one's parameters and fresh scratch space (one
    /// per worker thread).
    fn worker(&self) -> Builder<'a> {
        Builder {
            prims: self.prims,
            kt: self.kt,
            ki: self.ki,
            bonus: self.bonus,
            depth_limit: self.depth_limit,
            min_gain: self.min_gain,
            // The exact sweep's classification flags (binning has none).
            side: if self.side.is_empty() {
                Vec::new()
            } else {
                vec![BOTH; self.prims.len()]
            },
            pool: Vec::new(),
            new_l: Default::default(),
            new_r: Default::default(),
            straddlers: Vec::new(),
            ref_pool: Vec::new(),
            hist: if self.hist.is_allocated() {
                Histograms::new()
            } else {
                Histograms::default()
            },
        }
    }

    /// Builds the subtree of `root` depth first into its own arrays (node
    /// indices and primitive offsets from 0). With `defer`, a task of at
    /// most that many primitives (and at least PARALLEL_MIN_PRIMS) is not
    /// built: a placeholder node takes its place and the task is returned
    /// in [`Run::deferred`].
    fn run(&mut self, root: Task, inv_root_sa: f64, defer: Option<u32>, n_hint: usize) -> Run {
        let (kt, ki) = (self.kt, self.ki);
        self.hist.forget();
        let mut nodes: Vec<KdNode> = Vec::with_capacity(2 * n_hint / 3 + 1);
        let mut prim_indices: Vec<u32> = Vec::with_capacity(2 * n_hint);
        let mut stats = BuildStats::default();
        let mut sah = 0.0f64;
        let mut deferred = Vec::new();
        let mut stack = vec![root];
        while let Some(t) = stack.pop() {
            let idx = nodes.len() as u32;
            if t.parent != NO_PARENT {
                let pn = nodes[t.parent as usize];
                nodes[t.parent as usize] = KdNode::interior(pn.axis() as u32, pn.split(), idx);
            }
            if let Some(limit) = defer
                && t.n <= limit
                && t.n >= PARALLEL_MIN_PRIMS
            {
                nodes.push(KdNode::leaf(0, 0));
                deferred.push((idx, Deferred::new(t)));
                continue;
            }
            let area = if inv_root_sa > 0.0 {
                t.bounds.surface_area() as f64 * inv_root_sa
            } else {
                1.0
            };
            let split = if t.n > 0 && t.depth < self.depth_limit {
                match &t.prims {
                    NodePrims::Events(ev) => self.find_split(ev, &t.bounds, t.n, area),
                    NodePrims::Refs(refs, tight) => {
                        self.find_split_binned(refs, &t.bounds, tight, area, idx, t.same_prims_as)
                    }
                }
            } else {
                None
            };
            match split {
                Some(s) => {
                    nodes.push(KdNode::interior(s.axis as u32, key_pos(s.key), 0));
                    sah += area * (kt / ki) as f64;
                    let (mut lb, mut rb) = (t.bounds, t.bounds);
                    lb.max[s.axis] = key_pos(s.key);
                    rb.min[s.axis] = key_pos(s.key);
                    let (below, above) = match t.prims {
                        NodePrims::Events(ev) => {
                            let ((l, nl), (r, nr)) = self.split(ev, &t.bounds, t.n, s);
                            ((NodePrims::Events(l), nl), (NodePrims::Events(r), nr))
                        }
                        NodePrims::Refs(refs, tight) => {
                            let ((l, tl), (r, tr)) = self.split_binned(refs, tight, &t.bounds, &s);
                            let (nl, nr) = (l.len() as u32, r.len() as u32);
                            ((NodePrims::Refs(l, tl), nl), (NodePrims::Refs(r, tr), nr))
                        }
                    };
                    let empty_cut = s.n_below == 0 || s.n_above == 0;
                    let child = |(prims, n): (NodePrims, u32), bounds: Aabb, parent: u32| Task {
                        prims,
                        bounds,
                        depth: t.depth + 1,
                        n,
                        parent,
                        same_prims_as: if empty_cut { idx } else { NO_PARENT },
                    };
                    stack.push(child(above, rb, idx));
                    stack.push(child(below, lb, NO_PARENT));
                }
                None => {
                    let offset = prim_indices.len() as u32;
                    match t.prims {
                        NodePrims::Events(ev) => {
                            // Each primitive has exactly one START or
                            // PLANAR event per axis.
                            prim_indices
                                .extend(ev[0].iter().filter(|&&e| ev_type(e) != END).map(|&e| ev_prim(e) as u32));
                            for v in ev {
                                self.give_back(v);
                            }
                        }
                        NodePrims::Refs(refs, _) => {
                            prim_indices.extend(refs.iter().map(|r| r.prim));
                            self.give_back_refs(refs);
                        }
                    }
                    let count = prim_indices.len() as u32 - offset;
                    debug_assert_eq!(count, t.n);
                    nodes.push(KdNode::leaf(offset, count));
                    stats.leaves += 1;
                    stats.empty_leaves += (count == 0) as usize;
                    stats.max_depth = stats.max_depth.max(t.depth);
                    sah += area * count as f64;
                }
            }
        }
        Run {
            nodes,
            prim_indices,
            stats,
            sah,
            deferred,
        }
    }
}

impl KdTree {
    /// A tree of one leaf holding every primitive: brute force through the
    /// same interface (used for `--accel none` on the GPU).
    pub fn single_leaf(prims: &[BuildPrim]) -> KdTree {
        let bounds = prims.iter().fold(Aabb::EMPTY, |b, p| b.union(&prim_bounds(p)));
        let n = prims.len();
        KdTree {
            nodes: vec![KdNode::leaf(0, n as u32)],
            prim_indices: (0..n as u32).collect(),
            bounds,
            max_depth: 0,
            stats: BuildStats {
                nodes: 1,
                leaves: 1,
                empty_leaves: (n == 0) as usize,
                prim_refs: n,
                max_depth: 0,
                sah_cost: n as f64,
                mean_prims_per_leaf: n as f64,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parallel_build_equals_the_sequential_one() {
        // A soup of 40k small random triangles (subtrees of ≤ 625 set aside)
        // and the same in a few big planes (many planar events).
        let mut prims = Vec::new();
        let mut h = 1u32;
        let mut r = || {
            h = crate::rng::pcg_hash(h);
            crate::rng::to_unit_float(h)
        };
        for i in 0..40_000 {
            let c = Vec3::new(r(), r(), r()) * 10.0;
            let c = if i % 4 == 0 {
                Vec3::new(c.x, (c.y as i32) as f32, c.z)
            } else {
                c
            };
            let d = |r: &mut dyn FnMut() -> f32| Vec3::new(r(), r(), r()) * 0.3;
            prims.push(BuildPrim::Triangle([c, c + d(&mut r), c + d(&mut r)]));
        }
        for method in [BuildMethod::Exact, BuildMethod::Binned] {
            let opts = BuildOptions {
                method,
                ..Default::default()
            };
            let par = KdTree::build_impl(&prims, &opts, true);
            let seq = KdTree::build_impl(&prims, &opts, false);
            assert!(par.nodes.len() > 10_000, "{method:?}: {} nodes", par.nodes.len());
            assert!(par.nodes == seq.nodes, "{method:?}: nodes differ");
            assert!(
                par.prim_indices == seq.prim_indices,
                "{method:?}: primitive indices differ"
            );
            assert_eq!(
                (
                    par.stats.leaves,
                    par.stats.empty_leaves,
                    par.stats.max_depth,
                    par.stats.prim_refs
                ),
                (
                    seq.stats.leaves,
                    seq.stats.empty_leaves,
                    seq.stats.max_depth,
                    seq.stats.prim_refs
                )
            );
            assert!((par.stats.sah_cost - seq.stats.sah_cost).abs() <= 1e-9 * seq.stats.sah_cost);
            par.validate(&prims).unwrap();
        }
    }

    #[test]
    fn pos_key_preserves_order() {
        let xs = [-1e30f32, -2.0, -1.0, -1e-30, -0.0, 0.0, 1e-30, 1.0, 2.0, 1e30];
        for w in xs.windows(2) {
            assert!(pos_key(w[0]) <= pos_key(w[1]), "{w:?}");
            assert_eq!(key_pos(pos_key(w[0])), w[0]);
        }
        assert_eq!(pos_key(-0.0), pos_key(0.0));
    }

    #[test]
    fn radix_sort_sorts_by_position_and_type() {
        let mut s = 1u64;
        let mut v: Vec<u64> = (0..5000)
            .map(|i| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1);
                let pos = ((s >> 33) as f32 / 1e6) - 1000.0;
                event(pos_key(pos), (s >> 20) % 3, i)
            })
            .collect();
        let mut want: Vec<u64> = v.clone();
        want.sort_by_key(|e| e >> PRIM_BITS);
        radix_sort_events(&mut v, &mut Vec::new());
        let strip = |x: &Vec<u64>| x.iter().map(|e| e >> PRIM_BITS).collect::<Vec<_>>();
        assert_eq!(strip(&v), strip(&want));
    }
}
