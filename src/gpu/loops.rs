//! llvmpipe's loop limit, and how the kernels stay exact under it.
//!
//! llvmpipe (gallivm) gives each SIMD group of invocations one counter of
//! loop iterations, shared by every loop of the shader, and ends every loop
//! once it reaches 65535 (`LP_MAX_TGSI_LOOP_ITERATIONS`, Mesa
//! `lp_bld_limits.h`): the rest of a light loop, a traversal or a sample
//! loop is silently skipped. llvmpipe runs masked code instead of
//! branching, so a group pays for a loop it reaches even when none of its
//! lanes needs it, and for a loop some lanes run, about as many iterations
//! as its longest lane.
//!
//! So every lane charges every loop iteration it runs, and the loops of the
//! code it skips, to `loop_iterations` (THE LOOP RULE, at its declaration
//! in `shaders/kdtree.wgsl`), and every kernel flags its output when a lane
//! exceeds [`lane_budget`]: `65535 / lanes − 1`. Why the lanes' charges
//! bound the group's counter:
//! - a loop whose trip count differs from lane to lane (traversal) runs as
//!   many group iterations as its longest lane, at most the sum of the
//!   lanes' iterations;
//! - a loop that ends when its condition fails runs one more iteration, in
//!   which its body runs with no lane active: its nested loops once each.
//!   Each entry charges that (`LOOPS_*` of the body), and so does a lane
//!   that skips a region with loops;
//! - a lockstep loop (over lights, strata, samples) is run by the group
//!   once per time any lane runs it, and each of those times some lane
//!   charges it in full: at most the sum again;
//! - what a group really counted for lockstep loops beyond the charges
//!   without the exit iterations was up to 1.6×; against the charges with
//!   them, the same probes come to at most 1.21× (`docs/bench/measurements.md`,
//!   "llvmpipe loop counter"). Every charge outside traversal is
//!   multiplied by [`GROUP_EXCESS`] = 2 for it.
//!
//! A flagged render stops at its first flagged submission and is redone
//! with half the samples per invocation, down to one, and fails if that
//! is flagged too (`GpuRenderer::render`); a render whose every lit
//! point must exceed the budget is refused before it starts
//! ([`min_iterations_per_shading`]). `tests/gpu_loop_limits.rs` renders
//! across the budget's edge and checks each image against the CPU's.

use super::shader::FeatureSet;

/// llvmpipe's loop iteration limit per SIMD group.
pub const LLVMPIPE_LOOP_LIMIT: u32 = 65_535;

/// How much more a group may really count for the loops outside traversal
/// (lockstep loops and the regions lanes skip) than the charges of one
/// iteration per iteration: each such charge is multiplied by it (`LOCKSTEP`
/// in the prelude; see the module doc). Up to 1.21 in the probes of
/// `docs/bench/measurements.md` ("llvmpipe loop counter"); 2 leaves a
/// margin for what was not explained. Traversal is charged as it runs.
pub const GROUP_EXCESS: u32 = 2;

/// The per-lane budget on an adapter of `lanes` SIMD lanes sharing one
/// counter: lanes that each charge at most this leave the sum of their
/// charges below the limit.
pub fn lane_budget(lanes: u32) -> u32 {
    LLVMPIPE_LOOP_LIMIT / lanes.max(1) - 1
}

/// Loop iterations a lane charges for a region with loops that it skips
/// (the group runs each loop of such a region at least once). Generated
/// into the WGSL prelude as `LOOPS_*` constants; the counts follow the
/// loop constructs of the shaders and change with them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LoopCharges {
    /// `trace_closest` / `trace_any`: the leaf loop and, inside it, the
    /// descend, primitive and pop loops.
    pub trace: u32,
    /// `shadow_transmittance`: a trace, plus with glass shadows the layer
    /// loop and the trace inside it.
    pub shadow: u32,
    /// The area-light branch of `direct_lighting`: the two strata loops and
    /// a shadow ray.
    pub area_light: u32,
    /// `direct_lighting` as a whole: the light loop and both branches (0
    /// when the kernel has no diffuse or glossy material, which removes it).
    pub direct: u32,
    /// The body of the segment loop (`camera_sample`): a trace, the
    /// area-light hit loop, the lighting.
    pub segment: u32,
    /// Path kernels: `area_light_hit`'s loop over the lights (its exit
    /// iteration; 0 without area lights, where it has no loop).
    pub light_hit: u32,
    /// Path kernels: `occluded`, a trace and the area-light hit loop.
    pub occluded: u32,
    /// Path kernels: `next_event` as a whole: the emitter search's loop,
    /// the light's shadow test and, with an environment, its shadow test
    /// and (a map) the map's two search loops (0 without diffuse or glossy
    /// materials).
    pub next_event: u32,
    /// Path kernels: the body of the vertex loop (`path_sample`): a trace,
    /// the area-light hit loop and the next event.
    pub vertex: u32,
    /// One camera sample as a whole: the segment loop and its body
    /// (`camera_sample`), or in a path kernel the vertex loop and its body
    /// (`path_sample`).
    pub sample: u32,
}

impl LoopCharges {
    /// The charges of the kernel specialized for `f`.
    pub fn of(f: &FeatureSet) -> Self {
        let trace = 4;
        let shadow = trace + if f.glass_shadows { 1 + trace } else { 0 };
        let area_light = 2 + shadow;
        let direct = if f.diffuse || f.glossy {
            1 + if f.point_lights { shadow } else { 0 } + if f.area_lights { area_light } else { 0 }
        } else {
            0
        };
        let segment = trace + if f.area_lights { 1 } else { 0 } + direct;
        let light_hit = u32::from(f.area_lights);
        let occluded = trace + light_hit;
        // The map's sampling: its two search loops' exit iterations.
        let env_sample = if f.environment_map { 2 } else { 0 };
        let next_event = if f.diffuse || f.glossy {
            1 + occluded
                + if f.environment || f.environment_map {
                    occluded
                } else {
                    0
                }
                + env_sample
        } else {
            0
        };
        let vertex = trace + light_hit + next_event;
        LoopCharges {
            trace,
            shadow,
            area_light,
            direct,
            segment,
            light_hit,
            occluded,
            next_event,
            vertex,
            sample: 1 + if f.path { vertex } else { segment },
        }
    }

    /// The prelude constants.
    pub fn wgsl_consts(&self) -> String {
        format!(
            "const LOOPS_TRACE: u32 = {}u;\nconst LOOPS_SHADOW: u32 = {}u;\n\
             const LOOPS_AREA_LIGHT: u32 = {}u;\nconst LOOPS_DIRECT: u32 = {}u;\n\
             const LOOPS_SEGMENT: u32 = {}u;\nconst LOOPS_SAMPLE: u32 = {}u;\nconst LOCKSTEP: u32 = {}u;\n\
             const LOOPS_LIGHT_HIT: u32 = {}u;\nconst LOOPS_OCCLUDED: u32 = {}u;\n\
             const LOOPS_NEXT_EVENT: u32 = {}u;\nconst LOOPS_VERTEX: u32 = {}u;\n",
            self.trace,
            self.shadow,
            self.area_light,
            self.direct,
            self.segment,
            self.sample,
            GROUP_EXCESS,
            self.light_hit,
            self.occluded,
            self.next_event,
            self.vertex
        )
    }

    /// What a group runs for one camera sample of lanes outside the tile
    /// (they return before the sample loop, charging nothing): the sample
    /// loop, the segment loop, a trace, the area-light hit loop and the
    /// lighting, once each. Far below any budget, so those lanes cannot
    /// push the group past the limit (see `render` in `shaders/main.wgsl`).
    pub fn sample_zero_lanes(&self) -> u32 {
        1 + self.sample
    }
}

/// The fewest loop iterations a lane charges for one camera sample that
/// lights a diffuse or glossy point (every light visited, every area-light
/// stratum, the cheapest shadow ray: [`LoopCharges::trace`]), with its
/// camera ray's trace and area-light test, in a scene of `point_lights`
/// and `area_lights` at `light_samples`² strata. When this exceeds the
/// budget, every lane that reaches such a surface exceeds it, at any split
/// of the work: the render is refused before it starts.
pub fn min_iterations_per_shading(point_lights: u64, area_lights: u64, light_samples: u32, f: &FeatureSet) -> u64 {
    let c = LoopCharges::of(f);
    let (trace, k, x) = (c.trace as u64, light_samples as u64, GROUP_EXCESS as u64);
    if f.path {
        // A path kernel's cheapest sample: the sample loop, one vertex (its
        // trace and the area-light hit loop over every light), whatever its
        // next event does (one light whatever their number).
        let lights = if f.area_lights {
            x * (point_lights + area_lights)
        } else {
            0
        };
        return x * (2 + c.sample as u64 + c.vertex as u64) + trace + lights;
    }
    // Charges outside traversal count `x` times; a traversal at least `trace`
    // (its four loops, or `x · trace` on an early return).
    // Sample loop and segment loop (exit + one iteration each).
    let mut n = x * (2 + c.sample as u64 + c.segment as u64) + trace;
    if f.area_lights {
        n += x * (1 + point_lights + area_lights);
    }
    if !(f.diffuse || f.glossy) {
        return n;
    }
    // The light loop's exit, then one iteration per light.
    n += x * (c.direct as u64 + point_lights + area_lights);
    let per_point = trace + if f.area_lights { x * c.area_light as u64 } else { 0 };
    let per_area = x * (if f.point_lights { c.shadow as u64 } else { 0 } + c.area_light as u64)
        + x * k * (2 + c.shadow as u64)
        + k * k * (x + trace);
    n.saturating_add(point_lights.saturating_mul(per_point))
        .saturating_add(area_lights.saturating_mul(per_area))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn charges_follow_the_features() {
        let all = LoopCharges::of(&FeatureSet::ALL);
        assert_eq!(all.trace, 4);
        assert_eq!(all.shadow, 9);
        assert_eq!(all.area_light, 11);
        assert_eq!(all.direct, 21);
        let none = LoopCharges::of(&FeatureSet::NONE);
        assert_eq!(none.direct, 0);
        assert_eq!(none.shadow, 4);
        // Far below the smallest budget (16 lanes of 512-bit SIMD).
        assert!(all.sample_zero_lanes() < lane_budget(16) / 50);
    }

    #[test]
    fn budget_leaves_the_lanes_sum_below_the_limit() {
        for lanes in [1, 4, 8, 16] {
            assert!(lanes * lane_budget(lanes) < LLVMPIPE_LOOP_LIMIT);
        }
        assert_eq!(lane_budget(8), 8190);
    }

    #[test]
    fn the_floor_grows_with_lights_and_strata() {
        let f = FeatureSet {
            path: false,
            ..FeatureSet::ALL
        };
        let one = min_iterations_per_shading(0, 1, 4, &f);
        assert!(min_iterations_per_shading(0, 2, 4, &f) > one);
        assert!(min_iterations_per_shading(0, 1, 8, &f) > one);
        assert!(min_iterations_per_shading(1, 1, 4, &f) > one);
        // Issue 17's 128×128 strata are far past a 256-bit llvmpipe's budget.
        assert!(min_iterations_per_shading(0, 1, 128, &f) > 10 * lane_budget(8) as u64);
        // Without lighting, no strata are run.
        let mut mirror_only = FeatureSet::NONE;
        mirror_only.area_lights = true;
        mirror_only.mirror = true;
        assert_eq!(
            min_iterations_per_shading(0, 1, 4, &mirror_only),
            min_iterations_per_shading(0, 1, 64, &mirror_only)
        );
        // A path kernel's next event takes one light whatever the strata:
        // its floor grows with the lights the hit loop visits only.
        let path = FeatureSet::ALL;
        let one = min_iterations_per_shading(0, 1, 4, &path);
        assert_eq!(min_iterations_per_shading(0, 1, 128, &path), one);
        assert!(min_iterations_per_shading(0, 2, 4, &path) > one);
        assert!(one < min_iterations_per_shading(0, 1, 4, &f));
    }
}
