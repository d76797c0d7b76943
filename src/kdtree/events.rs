//! The sweep's events: one `u64` per primitive and plane position, sorted
//! as integers (see the layout below), and their radix sort.

use crate::math::Aabb;

// ---- Events -------------------------------------------------------------
//
// One event is a `u64`:
//   bits 32..64: position as an order-preserving `u32` key (see `pos_key`);
//   bits 30..32: type, END = 0 < PLANAR = 1 < START = 2 (the order the sweep
//                needs at equal positions);
//   bits  0..30: primitive id.
// Sorting the integers sorts by (position, type); the id only breaks ties.

pub(super) const END: u64 = 0;
pub(super) const PLANAR: u64 = 1;
pub(super) const START: u64 = 2;
pub(super) const PRIM_BITS: u32 = 30;
pub(super) const PRIM_MASK: u64 = (1 << PRIM_BITS) - 1;

/// Order-preserving map `f32 → u32` (flip all bits of negatives, set the
/// sign bit of positives). `-0.0` is folded onto `+0.0` so equal positions
/// get equal keys.
#[inline]
pub(super) fn pos_key(f: f32) -> u32 {
    let f = if f == 0.0 { 0.0 } else { f };
    let b = f.to_bits();
    if b & 0x8000_0000 != 0 { !b } else { b | 0x8000_0000 }
}

#[inline]
pub(super) fn key_pos(k: u32) -> f32 {
    f32::from_bits(if k & 0x8000_0000 != 0 { k & 0x7fff_ffff } else { !k })
}

#[inline]
pub(super) fn event(key: u32, ty: u64, prim: u32) -> u64 {
    ((key as u64) << 32) | (ty << PRIM_BITS) | prim as u64
}

#[inline]
pub(super) fn ev_key(e: u64) -> u32 {
    (e >> 32) as u32
}

#[inline]
pub(super) fn ev_type(e: u64) -> u64 {
    (e >> PRIM_BITS) & 3
}

#[inline]
pub(super) fn ev_prim(e: u64) -> usize {
    (e & PRIM_MASK) as usize
}

/// Appends the events of a primitive with bounds `b` to the three lists.
#[inline]
pub(super) fn push_events(lists: &mut [Vec<u64>; 3], b: &Aabb, prim: u32) {
    for (a, list) in lists.iter_mut().enumerate() {
        let (lo, hi) = (pos_key(b.min[a]), pos_key(b.max[a]));
        if lo == hi {
            list.push(event(lo, PLANAR, prim));
        } else {
            list.push(event(lo, START, prim));
            list.push(event(hi, END, prim));
        }
    }
}

/// LSD radix sort by bits 30..64 (position key and type; the id bits are
/// don't-care), three passes of 11/11/12 bits. Passes where every event
/// falls in one bucket are skipped.
pub(super) fn radix_sort_events(v: &mut Vec<u64>, tmp: &mut Vec<u64>) {
    tmp.clear();
    tmp.resize(v.len(), 0);
    let mut count = vec![0usize; 1 << 12];
    for (shift, bits) in [(30u32, 11u32), (41, 11), (52, 12)] {
        let mask = (1u64 << bits) - 1;
        let count = &mut count[..1 << bits];
        count.fill(0);
        for &e in v.iter() {
            count[((e >> shift) & mask) as usize] += 1;
        }
        if count.contains(&v.len()) {
            continue;
        }
        let mut sum = 0;
        for c in count.iter_mut() {
            let n = *c;
            *c = sum;
            sum += n;
        }
        for &e in v.iter() {
            let d = ((e >> shift) & mask) as usize;
            tmp[count[d]] = e;
            count[d] += 1;
        }
        std::mem::swap(v, tmp);
    }
}
