// kdtree.wgsl — front-to-back stack traversal of the flattened k-d tree,
// twin of `KdTree::walk` in src/kdtree/traverse.rs (closest hit and any hit).
//
// Stack bound: an entry is pushed only at an interior node, at most one per
// node, and the entries on the stack are far children of distinct ancestors
// of the current node, so the stack never holds more entries than the
// current node's depth. The
// deepest interior node has depth `max_depth - 1`, hence `KD_STACK_SIZE =
// max(tree.max_depth, 1)` (generated prelude) entries can never overflow;
// the push is still guarded so an index can never leave the array.
//
// Only far children are pushed (Aila & Laine 2009). How a step pushes
// depends on where the stack lives (`StackPush`, src/gpu/shader.rs): in
// GPU scratch memory (`STACK_PUSH_BRANCH_FREE` false) only a step that
// visits both children stores, and the stack has `KD_STACK_SIZE` entries;
// on llvmpipe (true), where the stack is in the CPU's cache and every side
// of a branch runs for the whole SIMD group, every step writes the far
// child just above the top and only a push moves the top past it, so the
// stack has one entry more (`KD_STACK_SLOTS`, both in the generated
// prelude). That is the push kdray had before; the conditional one
// measured no faster there (docs/bench/measurements.md).

/// A far child still to visit and the ray's interval inside it. Three words
/// is the least that keeps the traversal bit-identical to the CPU's
/// (`KdTree::walk`): the node cannot be derived from its parent's entry, the
/// interval's start decides the skip test of `kd_pop` and the descent's
/// cases below it, and its end is not the end of any other entry's interval
/// (ends shrink down the stack), so none of the three can be recomputed at
/// the pop. 12 bytes, no padding (every member is 4-byte aligned).
struct StackEntry {
    node: u32,
    t_min: f32,
    t_max: f32,
}

/// Loop iterations charged to this invocation, checked against the uniform
/// `loop_budget` by every entry point (llvmpipe silently ends every loop of
/// a SIMD group once one shared counter reaches 65535; src/gpu/loops.rs
/// says why this count makes that impossible unnoticed).
///
/// THE LOOP RULE, for every loop in every kernel (the path tracer's too):
/// - each iteration a lane runs adds 1, and each entry of a `for` loop adds
///   1 more plus the `LOOPS_*` of its body (the iteration that fails the
///   condition runs the body with no lane active, its loops once each);
/// - a lane that skips code containing loops (a branch it does not take,
///   an early `return`, a `continue` or `break` past a loop) adds that
///   code's `LOOPS_*` constant: the group still runs each of those loops at
///   least once when no lane takes them;
/// - every charge outside traversal's own iterations is multiplied by
///   `LOCKSTEP` (`loops::GROUP_EXCESS`: what a group was measured to count
///   beyond these charges);
/// - a new loop updates the `LOOPS_*` constant of every region containing
///   it (`loops::LoopCharges`) and the floor in
///   `loops::min_iterations_per_shading`, and its kernel flags its output
///   when `loop_iterations > U.loop_budget` before it returns.
var<private> loop_iterations: u32 = 0u;

/// Closest hit: `prim == NO_HIT` when nothing is hit in (0, t_max).
struct Hit {
    t: f32,
    prim: u32,
    u: f32,
    v: f32,
}

fn axis_component(v: vec3<f32>, axis: u32) -> f32 {
    return select(select(v.z, v.y, axis == 1u), v.x, axis == 0u);
}

/// The ray's interval inside the root box, (t0, t1), empty when t0 > t1.
/// As `clip_root` in src/kdtree/traverse.rs: `Aabb::clip_ray`, except that
/// an axis the ray is parallel to (`|d| < MIN_DIR_COMPONENT`) only checks
/// that the origin lies inside that slab. min/max are exact, so taking them
/// over a vector instead of axis by axis gives the same bits.
fn clip_root(o: vec3<f32>, d: vec3<f32>, inv: vec3<f32>, t_max: f32) -> vec2<f32> {
    let parallel = abs(d) < vec3<f32>(MIN_DIR_COMPONENT);
    let outside = parallel & ((o < U.bounds_min) | (o > U.bounds_max));
    if (any(outside)) {
        return vec2<f32>(1.0, 0.0);
    }
    let t_lo = (U.bounds_min - o) * inv;
    let t_hi = (U.bounds_max - o) * inv;
    let t_near = select(min(t_lo, t_hi) * SLAB_SHRINK, vec3<f32>(0.0), parallel);
    let t_far = select(max(t_lo, t_hi) * SLAB_WIDEN, vec3<f32>(F32_MAX), parallel);
    let t0 = max(0.0, max(t_near.x, max(t_near.y, t_near.z)));
    let t1 = min(t_max, min(t_far.x, min(t_far.y, t_far.z)));
    return vec2<f32>(t0, t1);
}

/// Tests primitive `prim` (triangles first, then spheres) against the ray in
/// (0, t_best). Returns the hit with t < 0 on a miss.
fn intersect_prim(prim: u32, wr: WatertightRay, o: vec3<f32>, d: vec3<f32>, t_best: f32) -> TriHit {
    // HAS_* (prelude): feature constants, code for absent kinds folds away.
    var h: TriHit;
    h.t = -1.0;
    h.u = 0.0;
    h.v = 0.0;
    if (HAS_TRIANGLES && (!HAS_SPHERES || prim < U.num_triangles)) {
        let tri = triangles[prim];
        h = intersect_triangle(wr, tri.v0, tri.v1, tri.v2, 0.0, t_best);
        // A cut-out is no hit (alpha.wgsl): the candidate is rejected and
        // the caller's best distance stays, so the traversal goes on.
        if (HAS_ALPHA_CUTOUT && h.t > 0.0 && !alpha_keeps(tri, prim, h.u, h.v, o, d)) {
            h.t = -1.0;
        }
    } else if (HAS_SPHERES) {
        let s = spheres[prim - U.num_triangles];
        h.t = intersect_sphere(o, d, s.center, s.radius, 0.0, t_best);
    }
    return h;
}

/// Accessors named as `KdNode`'s in src/kdtree/mod.rs (bit layout there;
/// the constants come from the prelude).
fn kd_is_leaf(n: KdNode) -> bool {
    return (n.flags & KD_AXIS_MASK) == KD_LEAF;
}

fn kd_axis(n: KdNode) -> u32 {
    return n.flags & KD_AXIS_MASK;
}

fn kd_split(n: KdNode) -> f32 {
    return bitcast<f32>(n.data);
}

fn kd_above_child(n: KdNode) -> u32 {
    return n.flags >> KD_CHILD_SHIFT;
}

fn kd_prim_count(n: KdNode) -> u32 {
    return n.flags >> KD_CHILD_SHIFT;
}

fn kd_prim_offset(n: KdNode) -> u32 {
    return n.data;
}

/// Node `i` (one vector load, see the `nodes` binding).
fn load_node(i: u32) -> KdNode {
    let v = nodes[i];
    return KdNode(v.x, v.y);
}

/// Traversal state of one ray: the current node, the ray interval inside
/// it, and the depth of the stack of far children still to visit.
struct KdCursor {
    node: u32,
    t_min: f32,
    t_max: f32,
    sp: u32,
}

/// Walks down from `c.node` to a leaf and returns that leaf, pushing the far
/// child wherever the ray's interval reaches both children.
///
/// Each step is one straight-line block of selects on llvmpipe, which runs
/// every side of a branch for the whole SIMD group (inactive lanes
/// masked): a step costs the same whichever case a lane is in. On a GPU
/// the push is a branch, and the steps that push nothing store nothing to
/// the scratch memory the stack lives in. Descending in a loop of
/// its own ("while-while", Aila & Laine 2009) keeps the leaf tests and the
/// stack pop out of the per-node iterations: a group pays for them once per
/// leaf, not once per node.
///
/// The cases (as `KdTree::walk` in src/kdtree/traverse.rs):
/// - origin on the plane: the side the direction points to first, then the
///   other over the same interval (a ray in the plane may hit primitives
///   touching it from either side);
/// - the plane behind the origin or beyond the interval: the near child;
/// - the plane before the interval: the far child;
/// - otherwise both, over intervals overlapping by the rounding error of
///   t_plane (SLAB_SHRINK / SLAB_WIDEN).
fn kd_descend(c: ptr<function, KdCursor>, o: vec3<f32>, d: vec3<f32>, inv: vec3<f32>) -> KdNode {
    var n = load_node((*c).node);
    loop {
        loop_iterations += 1u;
        if (kd_is_leaf(n)) {
            break;
        }
        let axis = kd_axis(n);
        let split = kd_split(n);
        let oa = axis_component(o, axis);
        let t_plane = (split - oa) * axis_component(inv, axis);
        let on_plane = oa == split;
        let below_first = oa < split || (on_plane && axis_component(d, axis) <= 0.0);
        let above = kd_above_child(n);
        let first = select(above, (*c).node + 1u, below_first);
        let second = select((*c).node + 1u, above, below_first);
        let near_only = !on_plane && (t_plane <= 0.0 || t_plane * SLAB_SHRINK > (*c).t_max);
        let far_only = !on_plane && !near_only && t_plane * SLAB_WIDEN < (*c).t_min;
        let both = !near_only && !far_only;
        // Push the far child (the bound above makes `sp < KD_STACK_SIZE`
        // always true when `both`; the guard keeps the index in the array).
        // No loop here: the loop rule has nothing to charge.
        let far_min = select(max((*c).t_min, t_plane * SLAB_SHRINK), (*c).t_min, on_plane);
        if (STACK_PUSH_BRANCH_FREE) {
            // Written whether or not it is pushed, into the spare entry
            // when the stack is full.
            stack_store(min((*c).sp, KD_STACK_SIZE), StackEntry(second, far_min, (*c).t_max));
            (*c).sp += select(0u, 1u, both && (*c).sp < KD_STACK_SIZE);
        } else if (both && (*c).sp < KD_STACK_SIZE) {
            stack_store((*c).sp, StackEntry(second, far_min, (*c).t_max));
            (*c).sp += 1u;
        }
        (*c).t_max = select((*c).t_max, min((*c).t_max, t_plane * SLAB_WIDEN), both && !on_plane);
        (*c).node = select(first, second, far_only);
        n = load_node((*c).node);
    }
    return n;
}

/// Moves `c` to the next stacked entry whose interval starts at or before
/// `t_limit` (skip, don't stop: entries pushed for a ray on a split plane
/// share one interval); false when the stack is exhausted.
fn kd_pop(c: ptr<function, KdCursor>, t_limit: f32) -> bool {
    var found = false;
    loop {
        loop_iterations += 1u;
        if ((*c).sp == 0u) {
            break;
        }
        (*c).sp -= 1u;
        let e = stack_load((*c).sp);
        if (e.t_min <= t_limit) {
            (*c).node = e.node;
            (*c).t_min = e.t_min;
            (*c).t_max = e.t_max;
            found = true;
            break;
        }
    }
    return found;
}

fn trace_closest(o: vec3<f32>, d: vec3<f32>, t_max: f32) -> Hit {
    var best: Hit;
    best.t = t_max;
    best.prim = NO_HIT;
    best.u = 0.0;
    best.v = 0.0;
    // An early return skips the four loops below (LOOPS_TRACE).
    if (U.num_triangles + U.num_spheres == 0u) {
        loop_iterations += LOCKSTEP * LOOPS_TRACE;
        return best;
    }
    let inv = safe_inverse(d);
    let clip = clip_root(o, d, inv, t_max);
    if (clip.x > clip.y) {
        loop_iterations += LOCKSTEP * LOOPS_TRACE;
        return best;
    }
    let wr = make_watertight_ray(o, d);
    var c = KdCursor(0u, clip.x, clip.y, 0u);
    loop {
        loop_iterations += 1u;
        let leaf = kd_descend(&c, o, d, inv);
        let first_prim = kd_prim_offset(leaf);
        let count = kd_prim_count(leaf);
        // `count` tests and the exit iteration.
        loop_iterations += count + 1u;
        for (var i = 0u; i < count; i += 1u) {
            let prim = prim_indices[first_prim + i];
            let h = intersect_prim(prim, wr, o, d, best.t);
            if (h.t > 0.0 && h.t < best.t) {
                best.t = h.t;
                best.prim = prim;
                best.u = h.u;
                best.v = h.v;
            }
        }
        if (!kd_pop(&c, best.t)) {
            break;
        }
    }
    return best;
}

/// True if any primitive is hit in (0, t_max); stops at the first.
///
/// Written without `return` inside loops (flags and `break` instead): Mesa
/// 22.3's llvmpipe miscompiles an early return from a loop in a function
/// that is inlined into a caller's loop (the lane stays masked off for the
/// rest of the caller's loop: a light was silently skipped after an occluded
/// shadow ray). `tests/gpu_vs_cpu.rs::shipped_default_and_transforms_scenes`
/// caught it.
fn trace_any(o: vec3<f32>, d: vec3<f32>, t_max: f32) -> bool {
    if (U.num_triangles + U.num_spheres == 0u) {
        loop_iterations += LOCKSTEP * LOOPS_TRACE;
        return false;
    }
    let inv = safe_inverse(d);
    let clip = clip_root(o, d, inv, t_max);
    if (clip.x > clip.y) {
        loop_iterations += LOCKSTEP * LOOPS_TRACE;
        return false;
    }
    let wr = make_watertight_ray(o, d);
    var c = KdCursor(0u, clip.x, clip.y, 0u);
    var found = false;
    loop {
        loop_iterations += 1u;
        let leaf = kd_descend(&c, o, d, inv);
        let first_prim = kd_prim_offset(leaf);
        let count = kd_prim_count(leaf);
        loop_iterations += count + 1u;
        for (var i = 0u; i < count; i += 1u) {
            let h = intersect_prim(prim_indices[first_prim + i], wr, o, d, t_max);
            if (h.t > 0.0) {
                found = true;
                break;
            }
        }
        if (found || !kd_pop(&c, t_max)) {
            break;
        }
    }
    return found;
}
