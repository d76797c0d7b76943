//! Eight rays at a time through the k-d tree (issue 29): masked packet
//! traversal after Wald, Slusallek, Benthin & Wagner ("Interactive Rendering
//! with Coherent Ray Tracing", 2001), in `wide`'s `f32x8` (SSE2 on any
//! x86-64, NEON on aarch64; no `unsafe`).
//!
//! **Exactness.** A packet finds what each of its rays finds alone
//! ([`KdTree::intersect`] / [`KdTree::occluded`]), bit for bit. Every lane
//! makes the single-ray walk's decisions at every node ([`KdTree::walk`]'s
//! doc: the same `t_plane`, the same widened comparisons, the same child
//! intervals; `f32x8` arithmetic rounds as scalar f32 does), and a lane
//! takes part in a subtree exactly when its single walk would enter it; the
//! packet only visits, with that lane masked off, cells the lane would not.
//! What packets change is the order in which one lane meets cells its single
//! walk also meets, and so:
//! - **closest hit**: a lane's cells must come in its single walk's order,
//!   or ties (two primitives at the same `t`) could resolve differently.
//!   A lane that enters both children enters its origin's side first, which
//!   is the side its direction leaves, so if every lane's `1/d` has the same
//!   sign on each axis ([`Packet::coherent`]) one child order suits them
//!   all. A lane that starts exactly on a split plane (the single walk then
//!   visits the side its direction points to first, over the whole
//!   interval), or whose `t_plane` underflowed to 0, is dropped from the
//!   packet and traced alone: its bit comes back in [`Walk::retrace`].
//! - **any hit**: order does not matter (the answer is whether some tested
//!   primitive is hit, and the packet tests each lane on the same cells), so
//!   occlusion packets take any directions, and on-plane lanes stay in.
//!
//! Where packets pay (measured in `docs/bench/measurements.md`, issue 29):
//! on `scenes/bench_direct.toml` a camera packet visits 22 nodes where its
//! eight rays alone visit 86, yet the render is only about 8 % faster: each
//! packet node costs several scalar ones in SSE2, and leaf tests miss the
//! cache as often as before.

use super::KdTree;
use crate::math::{MIN_DIR_COMPONENT, Ray, SLAB_SHRINK, SLAB_WIDEN, safe_inverse};
use arrayvec::ArrayVec;
use wide::f32x8;

/// Lanes in a packet.
pub const LANES: usize = 8;

/// Bit `i` is lane `i`.
pub type LaneMask = u8;

/// Eight rays in structure-of-arrays form, each with its own `(0, t_max)`.
#[derive(Clone, Copy, Debug)]
pub struct Packet {
    pub rays: [Ray; LANES],
    pub t_max: [f32; LANES],
    /// Lanes that carry a ray (a partial packet leaves the others out).
    pub active: LaneMask,
}

impl Packet {
    /// True when the active lanes' `1/d` (as the walk computes it,
    /// [`safe_inverse`]) have one sign per axis: the condition for a
    /// closest-hit packet (module doc). A lane whose `|d|` is below
    /// [`MIN_DIR_COMPONENT`] on some axis does not qualify either: the single
    /// walk's root clip treats that axis apart.
    pub fn coherent(&self) -> bool {
        let mut pos = [0u8; 3];
        let mut neg = [0u8; 3];
        for (i, r) in self.rays.iter().enumerate() {
            if self.active & (1 << i) == 0 {
                continue;
            }
            let inv = safe_inverse(r.dir);
            for a in 0..3 {
                if r.dir[a].abs() < MIN_DIR_COMPONENT {
                    return false;
                }
                if inv[a] > 0.0 {
                    pos[a] |= 1 << i;
                } else {
                    neg[a] |= 1 << i;
                }
            }
        }
        (0..3).all(|a| pos[a] == 0 || neg[a] == 0)
    }
}

/// What a packet walk left to the caller.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Walk {
    /// Lanes dropped from a closest-hit packet (they started on a split
    /// plane, or their `t_plane` underflowed to 0; module doc): trace them
    /// alone. Always 0 for any-hit walks.
    pub retrace: LaneMask,
    /// Nodes the packet visited (once per packet, not per lane).
    pub nodes: u32,
}

/// The walk's stack (see [`KdTree::walk_packet`]).
type Stack = ArrayVec<Entry, { super::MAX_DEPTH as usize + 1 }>;

/// A subtree still to visit, with each lane's interval in it.
#[derive(Clone, Copy)]
struct Entry {
    node: u32,
    lanes: LaneMask,
    t_min: f32x8,
    t_max: f32x8,
}

/// `bool` lanes of a comparison as a bit mask.
#[inline(always)]
fn bits(m: f32x8) -> LaneMask {
    m.to_bitmask() as LaneMask
}

/// The lanes' inverse directions, [`safe_inverse`] lane by lane (the same
/// clamp and the same correctly rounded division).
#[inline(always)]
fn safe_inverse8(d: f32x8) -> f32x8 {
    let min = f32x8::splat(MIN_DIR_COMPONENT);
    let small = d.abs().simd_lt(min);
    // `safe_inverse`: −MIN for negative nonzero components, +MIN for ±0.
    let neg = d.simd_lt(f32x8::ZERO);
    let clamped = small.select(neg.select(-min, min), d);
    f32x8::ONE / clamped
}

/// The single walk's root clip ([`super::traverse`]'s `clip_root`) on all
/// lanes at once: the same products and widenings, so the same intervals.
/// Returns the lanes of `active` that enter the box, and their intervals.
#[inline(always)]
fn clip8(
    tree: &KdTree,
    o: &[f32x8; 3],
    d: &[f32x8; 3],
    inv: &[f32x8; 3],
    t_max: f32x8,
    active: LaneMask,
) -> (LaneMask, f32x8, f32x8) {
    let (shrink, widen) = (f32x8::splat(SLAB_SHRINK), f32x8::splat(SLAB_WIDEN));
    let mut t0 = f32x8::ZERO;
    let mut t1 = t_max;
    let mut outside = f32x8::ZERO;
    for a in 0..3 {
        let (lo, hi) = (f32x8::splat(tree.bounds.min[a]), f32x8::splat(tree.bounds.max[a]));
        let parallel = d[a].abs().simd_lt(f32x8::splat(MIN_DIR_COMPONENT));
        outside |= parallel & (o[a].simd_lt(lo) | o[a].simd_gt(hi));
        let ta = (lo - o[a]) * inv[a];
        let tb = (hi - o[a]) * inv[a];
        t0 = parallel.select(t0, t0.max(ta.min(tb) * shrink));
        t1 = parallel.select(t1, t1.min(ta.max(tb) * widen));
    }
    let inside = bits(t0.simd_le(t1)) & !bits(outside);
    (active & inside, t0, t1)
}

impl KdTree {
    /// Closest hits of a [`Packet::coherent`] packet. `test(prim, lanes,
    /// t_best)` tests primitive `prim` for the lanes in `lanes`, lowering
    /// `t_best[i]` (and recording the primitive) where lane `i` hits it
    /// closer, as [`KdTree::intersect`]'s `test` would one lane at a time.
    /// Lanes in the returned [`Walk::retrace`] have to be traced alone.
    ///
    /// Panics (debug) on a packet that is not coherent.
    pub fn intersect_packet<F>(&self, p: &Packet, t_best: &mut [f32; LANES], test: F) -> Walk
    where
        F: FnMut(u32, LaneMask, &mut [f32; LANES]) -> LaneMask,
    {
        debug_assert!(p.coherent(), "closest-hit packets need one direction sign per axis");
        self.walk_packet(p, t_best, false, test)
    }

    /// Occlusion of a packet of any directions: the returned mask has lane
    /// `i` set when something blocks ray `i` in `(0, t_max[i])`, as
    /// [`KdTree::occluded`] says. `test(prim, lanes, t_max)` returns the
    /// lanes of `lanes` that `prim` blocks.
    pub fn occluded_packet<F>(&self, p: &Packet, test: F) -> LaneMask
    where
        F: FnMut(u32, LaneMask, &mut [f32; LANES]) -> LaneMask,
    {
        let mut t = p.t_max;
        let mut blocked = 0;
        let mut test = test;
        self.walk_packet(p, &mut t, true, |prim, lanes, t| {
            let hit = test(prim, lanes, t);
            blocked |= hit;
            hit
        });
        blocked
    }

    /// The packet walk: [`KdTree::walk`]'s rules per lane (module doc).
    /// `any_hit`: lanes stop at their first hit and child order is free.
    fn walk_packet<F>(&self, p: &Packet, t_best: &mut [f32; LANES], any_hit: bool, test: F) -> Walk
    where
        F: FnMut(u32, LaneMask, &mut [f32; LANES]) -> LaneMask,
    {
        // Depth never exceeds `max_depth` ≤ MAX_DEPTH and each level pushes
        // at most once. An `ArrayVec` leaves unpushed slots uninitialized: a
        // zeroed `[Entry; MAX_DEPTH + 1]` (6 KB) took longer to clear than a
        // coherent packet's whole walk (a sixth of its time on bunny00).
        self.walk_packet_on(&mut ArrayVec::new(), p, t_best, any_hit, test)
    }

    fn walk_packet_on<F>(
        &self,
        stack: &mut Stack,
        p: &Packet,
        t_best: &mut [f32; LANES],
        any_hit: bool,
        mut test: F,
    ) -> Walk
    where
        F: FnMut(u32, LaneMask, &mut [f32; LANES]) -> LaneMask,
    {
        let mut walk = Walk::default();
        let o: [f32x8; 3] =
            std::array::from_fn(|a| f32x8::from(std::array::from_fn::<f32, LANES, _>(|i| p.rays[i].origin[a])));
        let d: [f32x8; 3] =
            std::array::from_fn(|a| f32x8::from(std::array::from_fn::<f32, LANES, _>(|i| p.rays[i].dir[a])));
        let inv: [f32x8; 3] = d.map(safe_inverse8);
        let (mut lanes, mut t_min, mut t_max) = clip8(self, &o, &d, &inv, f32x8::from(p.t_max), p.active);
        if lanes == 0 {
            return walk;
        }
        // Closest hit: one child order for the whole packet (coherent),
        // below first where `1/d > 0`.
        let pos_mask: [f32x8; 3] = inv.map(|i| i.simd_gt(f32x8::ZERO));
        let pos_bits: [LaneMask; 3] = pos_mask.map(bits);
        let below_first_dir: [bool; 3] = pos_bits.map(|b| b & lanes != 0);
        let (zero, shrink, widen) = (f32x8::ZERO, f32x8::splat(SLAB_SHRINK), f32x8::splat(SLAB_WIDEN));
        // Lanes still in the walk: any-hit lanes leave at their hit,
        // closest-hit lanes when dropped for retracing.
        let mut alive: LaneMask = lanes;
        let mut node = 0u32;
        loop {
            walk.nodes += 1;
            let n = self.nodes[node as usize];
            if !n.is_leaf() {
                let a = n.axis();
                let split = f32x8::splat(n.split());
                let t_plane = (split - o[a]) * inv[a];
                // Lanes with `t_plane = ±0`: on the plane (the single
                // walk's special case), or off it with an underflowed
                // `t_plane` (the single walk's "plane behind": origin side
                // only), where Wald's form below would differ. A
                // closest-hit packet traces them alone; an any-hit packet
                // takes the single walk's per-case rules for this node.
                let mut on = bits(t_plane.simd_eq(zero)) & lanes;
                if on != 0 && !any_hit {
                    walk.retrace |= on;
                    alive &= !on;
                    lanes &= !on;
                    on = 0;
                    if lanes == 0 {
                        match pop(stack, alive, t_best, any_hit) {
                            Some(e) => (node, lanes, t_min, t_max) = (e.node, e.lanes, e.t_min, e.t_max),
                            None => return walk,
                        }
                        continue;
                    }
                }
                let (below, above, below_min, below_max, above_min, above_max);
                if on == 0 {
                    // Wald's form: the near child (the one the direction
                    // leaves, below where `1/d > 0`) over `[t_min,
                    // min(t_max, t_plane·W)]`, the far one over
                    // `[max(t_min, t_plane·S), t_max]`, each entered where
                    // that is not empty. For `t_plane ≠ 0` this is the
                    // single walk's case split exactly: "only the first"
                    // (`t_plane ≤ 0`: the origin side is the far child;
                    // `t_plane·S > t_max`: the near one) and "only the
                    // second" (`t_plane·W < t_min`) leave the other child
                    // empty and this one the whole interval, and "both"
                    // are the same two intervals.
                    let near_max = t_max.min(t_plane * widen);
                    let far_min = t_min.max(t_plane * shrink);
                    let near = lanes & bits(t_min.simd_le(near_max));
                    let far = lanes & bits(far_min.simd_le(t_max));
                    let pos = pos_bits[a];
                    if pos & lanes == lanes {
                        (below, below_min, below_max) = (near, t_min, near_max);
                        (above, above_min, above_max) = (far, far_min, t_max);
                    } else if pos & lanes == 0 {
                        (below, below_min, below_max) = (far, far_min, t_max);
                        (above, above_min, above_max) = (near, t_min, near_max);
                    } else {
                        // Mixed signs on this axis (any-hit packets only).
                        let p = pos_mask[a];
                        below = (near & pos) | (far & !pos);
                        above = (far & pos) | (near & !pos);
                        below_min = p.select(t_min, far_min);
                        below_max = p.select(near_max, t_max);
                        above_min = p.select(far_min, t_min);
                        above_max = p.select(t_max, near_max);
                    }
                } else {
                    // The single walk's cases, per lane (`KdTree::walk`),
                    // as selection masks; lanes on the plane enter both
                    // children over the whole interval.
                    let on_m = o[a].simd_eq(split);
                    let below_first = o[a].simd_lt(split) | (on_m & d[a].simd_le(zero));
                    let only_first = !on_m & (t_plane.simd_le(zero) | (t_plane * shrink).simd_gt(t_max));
                    let only_second = !on_m & !only_first & (t_plane * widen).simd_lt(t_min);
                    let split_both = !(on_m | only_first | only_second);
                    let first_max = split_both.select(t_max.min(t_plane * widen), t_max);
                    let second_min = split_both.select(t_min.max(t_plane * shrink), t_min);
                    below = lanes & bits(below_first.select(!only_second, !only_first));
                    above = lanes & bits(below_first.select(!only_first, !only_second));
                    below_min = below_first.select(t_min, second_min);
                    below_max = below_first.select(first_max, t_max);
                    above_min = below_first.select(second_min, t_min);
                    above_max = below_first.select(t_max, first_max);
                }
                // Closest hit: the coherent packet's one order (module doc);
                // any hit: free.
                let go_below_first = if any_hit {
                    pos_bits[a] & lanes != 0
                } else {
                    below_first_dir[a]
                };
                let below_child = node + 1;
                let above_child = n.above_child();
                let (near, far) = if go_below_first {
                    (
                        (below_child, below, below_min, below_max),
                        (above_child, above, above_min, above_max),
                    )
                } else {
                    (
                        (above_child, above, above_min, above_max),
                        (below_child, below, below_min, below_max),
                    )
                };
                if near.1 == 0 {
                    (node, lanes, t_min, t_max) = far;
                } else {
                    if far.1 != 0 {
                        stack.push(Entry {
                            node: far.0,
                            lanes: far.1,
                            t_min: far.2,
                            t_max: far.3,
                        });
                    }
                    (node, lanes, t_min, t_max) = near;
                }
                continue;
            }
            let start = n.prim_offset() as usize;
            for &prim in &self.prim_indices[start..start + n.prim_count() as usize] {
                let hit = test(prim, lanes, t_best);
                if any_hit && hit != 0 {
                    alive &= !hit;
                    lanes &= !hit;
                    if lanes == 0 {
                        break;
                    }
                }
            }
            if any_hit && alive == 0 {
                return walk;
            }
            match pop(stack, alive, t_best, any_hit) {
                Some(e) => (node, lanes, t_min, t_max) = (e.node, e.lanes, e.t_min, e.t_max),
                None => return walk,
            }
        }
    }
}

/// The next stack entry with a live lane that can still hold a closer hit
/// (`t_min ≤ t_best`, the single walk's rule; any-hit: live lanes only).
#[inline(always)]
fn pop(stack: &mut Stack, alive: LaneMask, t_best: &[f32; LANES], any_hit: bool) -> Option<Entry> {
    let best = f32x8::from(*t_best);
    while let Some(mut e) = stack.pop() {
        e.lanes &= alive;
        if !any_hit {
            e.lanes &= bits(e.t_min.simd_le(best));
        }
        if e.lanes != 0 {
            return Some(e);
        }
    }
    None
}
