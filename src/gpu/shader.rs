//! The WGSL composer: an explicit, ordered list of shader files (embedded
//! with `include_str!`), concatenated after a generated prelude of
//! constants, with naga errors mapped back to `file:line`.
//!
//! Why a prelude and not `override`s: array sizes in function scope (the
//! traversal stack) must be creation-time constants, and the material/light
//! kind constants must match `layout.rs` exactly, so both are generated from
//! Rust values. Knobs that may be specialization constants are WGSL
//! `override`s set through `PipelineCompilationOptions::constants`.

use super::layout;
use crate::scene::RenderSettings;

/// `("shaders/NAME", its text)`: the name errors and tests show, and the
/// embedded file, written once so they cannot drift apart.
macro_rules! wgsl_file {
    ($name:literal) => {
        (
            concat!("shaders/", $name),
            include_str!(concat!("../../shaders/", $name)),
        )
    };
}

/// Shader files in composition order (each may use what earlier ones define;
/// WGSL is order-independent at module scope, the order is for readers).
pub const SHADER_FILES: &[(&str, &str)] = &[
    wgsl_file!("common.wgsl"),
    wgsl_file!("accum.wgsl"),
    wgsl_file!("rng.wgsl"),
    wgsl_file!("camera.wgsl"),
    wgsl_file!("intersect.wgsl"),
    wgsl_file!("kdtree.wgsl"),
    // One of STACK_FILES is inserted here (see `StackKind`).
    wgsl_file!("shade.wgsl"),
    wgsl_file!("bsdf.wgsl"),
    // The texture lookups or their stand-in (`FeatureSet::textures`).
    wgsl_file!("main.wgsl"),
    // The environment map and the path integrator or their stand-ins
    // (`FeatureSet::environment_map`, `FeatureSet::path`).
    wgsl_file!("rays.wgsl"),
    // The AOV kernel's entry point (`gpu::aov`).
    wgsl_file!("aov.wgsl"),
];

/// The traversal-stack implementations, one of which is composed after
/// `kdtree.wgsl`: indexed by [`StackKind`].
pub const STACK_FILES: [(&str, &str); 2] = [wgsl_file!("stack_private.wgsl"), wgsl_file!("stack_workgroup.wgsl")];

/// The status report of every dispatch (`shaders/status.wgsl`), composed
/// last; a test's [`super::fault::FaultHook`] replaces it.
pub const STATUS_FILE: (&str, &str) = wgsl_file!("status.wgsl");

/// Where the k-d traversal stack lives.
///
/// The hypothesis was that a per-lane-indexed private array is slow on
/// llvmpipe; the workgroup layout measured no faster on the bunny (figures
/// at `choose_stack` in `src/gpu/renderer.rs`), so it is opt-in. It needs
/// `KD_STACK_SLOTS · 64 · 12` bytes of workgroup memory, so it is used
/// only where the adapter allows that much.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum StackKind {
    /// `var<private> array<StackEntry, KD_STACK_SLOTS>` per invocation.
    Private,
    /// One `var<workgroup>` array holding every invocation's stack.
    Workgroup,
}

impl StackKind {
    /// Bytes of workgroup memory a stack of `slots` entries
    /// ([`StackPush::slots`]) needs, 12 bytes each.
    pub fn workgroup_bytes(self, slots: u32) -> u32 {
        match self {
            StackKind::Private => 0,
            StackKind::Workgroup => slots * WORKGROUP_X * WORKGROUP_Y * 12,
        }
    }
}

/// How a traversal step pushes the far child (`kd_descend` in
/// `shaders/kdtree.wgsl`): the same entries either way, so the same image
/// bit for bit (`tests/gpu_deep_tree.rs`); which is cheaper depends on
/// where the stack lives ([`StackPush::for_adapter`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum StackPush {
    /// Every step writes the far child above the top of the stack and only
    /// a push moves the top (no branch; one spare entry): llvmpipe, where
    /// every side of a branch runs for the whole SIMD group and the stack
    /// is in the CPU's cache (the push kdray had before; the conditional
    /// one measured no faster on lavapipe: `docs/bench/measurements.md`,
    /// "traversal stack push").
    BranchFree,
    /// Only a step that visits both children stores (a branch): hardware
    /// GPUs, where a private array lives in scratch (local) memory and a
    /// store that pushes nothing is memory traffic for nothing.
    Conditional,
}

/// `KDRAY_GPU_STACK_PUSH=branch-free|conditional` overrides
/// [`StackPush::for_adapter`] (for comparisons: `scripts/gpu_bench.sh`).
pub const STACK_PUSH_ENV: &str = "KDRAY_GPU_STACK_PUSH";

impl StackPush {
    /// [`StackPush::BranchFree`] on a CPU adapter (llvmpipe),
    /// [`StackPush::Conditional`] elsewhere, unless [`STACK_PUSH_ENV`] says
    /// otherwise.
    pub fn for_adapter(info: &wgpu::AdapterInfo) -> StackPush {
        match std::env::var(STACK_PUSH_ENV).as_deref() {
            Ok("branch-free") => StackPush::BranchFree,
            Ok("conditional") => StackPush::Conditional,
            _ if info.device_type == wgpu::DeviceType::Cpu => StackPush::BranchFree,
            _ => StackPush::Conditional,
        }
    }

    /// Entries of a stack for trees of stack bound `kd_stack_size`.
    pub fn slots(self, kd_stack_size: u32) -> u32 {
        match self {
            StackPush::BranchFree => kd_stack_size + 1,
            StackPush::Conditional => kd_stack_size,
        }
    }
}

/// Declares [`FeatureSet`] from one table: each flag's field, doc, and the
/// WGSL it switches — the prelude constant that guards its code, and for
/// some a pair of shader files (without, with) composed after an anchor
/// file of [`SHADER_FILES`]. `ALL`, `NONE`, the names, the prelude and the
/// file choice all come from the table, so a new flag is one line.
macro_rules! feature_table {
    ($( $(#[$doc:meta])* $field:ident => $wgsl:literal $(, files ($off:literal, $on:literal) after $anchor:literal)? ;)*) => {
        /// What a scene uses, so the composed kernel can leave the rest out
        /// (issue 8): each `false` becomes a `const` in the prelude and the
        /// code it guards is removed by the driver's constant folding (or
        /// its file is replaced by a stand-in). [`FeatureSet::ALL`] is the
        /// general kernel that renders every scene. Serializable so the CLI
        /// can put it into `--stats-json`; hashable so pipelines can be
        /// cached per set.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
        pub struct FeatureSet {
            $( $(#[$doc])* pub $field: bool, )*
        }

        impl FeatureSet {
            /// Every feature: the kernel that renders any scene.
            pub const ALL: FeatureSet = FeatureSet { $($field: true,)* };
            /// No feature at all (an empty scene still gets a valid kernel).
            pub const NONE: FeatureSet = FeatureSet { $($field: false,)* };
            /// The number of flags.
            pub const COUNT: usize = [$(stringify!($field)),*].len();
            /// Every flag in table order: its name and its prelude constant.
            pub const TABLE: [(&'static str, &'static str); Self::COUNT] = [$((stringify!($field), $wgsl)),*];
            /// The flags that choose between two shader files: (the flag,
            /// the file without it, with it, the anchor file they follow).
            #[allow(clippy::type_complexity)]
            const FILES: &'static [(fn(&FeatureSet) -> bool, (&'static str, &'static str), (&'static str, &'static str), &'static str)] = &[
                $( $( (|f: &FeatureSet| f.$field, wgsl_file!($off), wgsl_file!($on), concat!("shaders/", $anchor)), )? )*
            ];

            /// Each flag's value, in table order.
            fn flags(&self) -> [bool; Self::COUNT] {
                [$(self.$field),*]
            }

            /// Each flag as a mutable reference, in table order.
            fn flags_mut(&mut self) -> [&mut bool; Self::COUNT] {
                [$(&mut self.$field),*]
            }
        }
    };
}

feature_table! {
    triangles => "HAS_TRIANGLES";
    spheres => "HAS_SPHERES";
    /// Some triangle has per-vertex shading normals.
    smooth_normals => "HAS_SMOOTH_NORMALS";
    diffuse => "HAS_DIFFUSE";
    glossy => "HAS_GLOSSY";
    /// Metal with Schlick Fresnel.
    metal => "HAS_METAL";
    /// Metal without Fresnel.
    mirror => "HAS_MIRROR";
    glass => "HAS_GLASS";
    /// Some metal, mirror or glass has a roughness: the GGX microfacet
    /// code (`shaders/microfacet.wgsl`; `microfacet_none.wgsl`'s stand-ins
    /// otherwise, never called).
    microfacet => "HAS_MICROFACET", files ("microfacet_none.wgsl", "microfacet.wgsl") after "bsdf.wgsl";
    /// Some material is glTF's metallic-roughness BRDF (`Bsdf::Pbr`):
    /// `shaders/pbr.wgsl` (it needs the GGX code, so it implies
    /// `microfacet`: [`FeatureSet::closed`]), else `pbr_none.wgsl`'s
    /// stand-ins, never called.
    pbr => "HAS_PBR", files ("pbr_none.wgsl", "pbr.wgsl") after "bsdf.wgsl";
    /// Some pbr material has a transmission (`KHR_materials_transmission`):
    /// pbr.wgsl's thin-walled and volume transmission lobes, folded away
    /// without it (implies `pbr`: [`FeatureSet::closed`]).
    pbr_transmission => "HAS_PBR_TRANSMISSION";
    point_lights => "HAS_POINT_LIGHTS";
    area_lights => "HAS_AREA_LIGHTS";
    /// `max_depth > 1`: reflected / refracted rays are traced.
    secondary_rays => "HAS_SECONDARY_RAYS";
    /// Shadow rays pass through glass (`shadows_through_glass` with glass
    /// present).
    glass_shadows => "HAS_GLASS_SHADOWS";
    /// Image textures ([`crate::scene::Scene::uses_textures`]): the lookups
    /// and their bindings (11–13), or stand-ins without bindings (a
    /// pipeline binds what its module declares and uses, so an untextured
    /// kernel needs no texture buffers and no more than eight storage
    /// buffers).
    textures => "HAS_TEXTURES", files ("textures_none.wgsl", "textures.wgsl") after "bsdf.wgsl";
    /// Some textured triangle's pbr material has a metallic-roughness
    /// texture (`Scene::uses_map`): `material_at` reads that slot (implies
    /// `textures`: [`FeatureSet::closed`]).
    metal_rough_maps => "HAS_METAL_ROUGH_MAPS";
    /// Some textured triangle's emitting material has an emission texture:
    /// the emission of BSDF hits and next events reads that slot (implies
    /// `textures`).
    emission_maps => "HAS_EMISSION_MAPS";
    /// Some triangle's material is alpha-tested (`Scene::uses_alpha`:
    /// glTF's MASK or BLEND): `intersect_prim` rejects cut-out candidates
    /// for every ray and next events weight alpha-tested emitters
    /// (`shaders/alpha.wgsl`, else `alpha_none.wgsl`'s stand-ins). The
    /// texture alpha is read only with `textures` too (a constant factor
    /// needs no texture code, so nothing is implied).
    alpha_cutout => "HAS_ALPHA_CUTOUT", files ("alpha_none.wgsl", "alpha.wgsl") after "bsdf.wgsl";
    /// Some textured triangle with tangents has a material with a normal
    /// map ([`crate::scene::Scene::uses_normal_maps`]): `surface_at`
    /// perturbs its shading normal (`shaders/normal_maps.wgsl`, reading the
    /// tangent rows of the normals buffer: no binding of its own), else
    /// `normal_maps_none.wgsl`'s stand-in, never called. Implies `textures`
    /// and `smooth_normals` ([`FeatureSet::closed`]).
    normal_maps => "HAS_NORMAL_MAPS", files ("normal_maps_none.wgsl", "normal_maps.wgsl") after "bsdf.wgsl";
    /// The path integrator (`[render] integrator = "path"`): the kernel
    /// runs `path_sample` (`shaders/path.wgsl`) instead of the Whitted
    /// `camera_sample`; Whitted kernels get the stand-in, never called.
    path => "HAS_PATH", files ("path_none.wgsl", "path.wgsl") after "main.wgsl";
    /// Path kernels: some primitive's material emits (emissive surfaces
    /// are lights: next events choose them, BSDF rays collect them).
    emission => "HAS_EMISSION";
    /// Path kernels: the background is not black, so it is a constant
    /// environment light (an extra shadow ray per next event).
    environment => "HAS_ENVIRONMENT";
    /// An environment map (`[environment] map`): rays that leave the scene
    /// look it up (either integrator), path kernels sample it
    /// (`shaders/environment.wgsl` with its binding, 14; else the constant
    /// background of `environment_none.wgsl`).
    environment_map => "HAS_ENVIRONMENT_MAP", files ("environment_none.wgsl", "environment.wgsl") after "main.wgsl";
}

impl FeatureSet {
    /// `self` with the features its features need: `pbr` the GGX code of
    /// `microfacet` (the composed kernel is built from this set, so every
    /// set composes, e.g. `pbr` alone in [`FeatureSet::covering`]).
    pub fn closed(&self) -> FeatureSet {
        let mut f = *self;
        f.pbr |= f.pbr_transmission;
        f.microfacet |= f.pbr;
        f.textures |= f.metal_rough_maps || f.emission_maps;
        f.textures |= f.normal_maps;
        f.smooth_normals |= f.normal_maps;
        f
    }

    /// The names of the features that are on (for reports and logs).
    pub fn names(&self) -> Vec<&'static str> {
        Self::TABLE
            .iter()
            .zip(self.flags())
            .filter_map(|(&(name, _), on)| on.then_some(name))
            .collect()
    }

    /// The features `scene` uses: primitive kinds present, kinds of the
    /// materials some primitive refers to, light kinds, smooth normals, and
    /// from the settings whether secondary rays and glass shadows can occur.
    pub fn of_scene(scene: &crate::scene::Scene) -> FeatureSet {
        use crate::scene::{Bsdf, Light};
        let mut f = FeatureSet::NONE;
        f.triangles = !scene.triangles.is_empty();
        f.spheres = !scene.spheres.is_empty();
        f.smooth_normals = scene.triangles.iter().any(|t| t.normals.is_some());
        let used = scene
            .triangles
            .iter()
            .map(|t| t.material)
            .chain(scene.spheres.iter().map(|s| s.material));
        let mut seen = vec![false; scene.materials.len()];
        for m in used {
            if let Some(s) = seen.get_mut(m as usize) {
                *s = true;
            }
        }
        for (m, _) in scene.materials.iter().zip(&seen).filter(|(_, s)| **s) {
            match m.bsdf {
                Bsdf::Diffuse { .. } => f.diffuse = true,
                Bsdf::Glossy { .. } => f.glossy = true,
                Bsdf::Metal { fresnel: true, .. } => f.metal = true,
                Bsdf::Metal { fresnel: false, .. } => f.mirror = true,
                Bsdf::Glass { .. } => f.glass = true,
                Bsdf::Pbr { .. } => f.pbr = true,
            }
            if let Bsdf::Pbr { transmission, .. } = m.bsdf {
                f.pbr_transmission |= transmission > 0.0;
            }
            if let Bsdf::Metal { roughness, .. } | Bsdf::Glass { roughness, .. } = m.bsdf {
                f.microfacet |= roughness > 0.0;
            }
        }
        for l in &scene.lights {
            match l {
                Light::Point { .. } => f.point_lights = true,
                Light::Area(_) => f.area_lights = true,
            }
        }
        f.secondary_rays = scene.settings.max_depth > 1;
        f.glass_shadows = f.glass && scene.settings.shadows_through_glass;
        f.microfacet |= f.pbr;
        f.textures = scene.uses_textures();
        f.metal_rough_maps = scene.uses_map(crate::scene::Material::metal_rough_map);
        f.emission_maps = scene.uses_map(crate::scene::Material::emission_map);
        f.alpha_cutout = scene.uses_alpha();
        f.normal_maps = scene.uses_normal_maps();
        // Emission and the environment light only the path integrator's
        // scenes; a Whitted kernel never reads them.
        f.path = scene.settings.integrator == crate::scene::Integrator::Path;
        f.emission = f.path && Self::emits(scene);
        f.environment = f.path && scene.settings.background != crate::math::Vec3::ZERO;
        f.environment_map = scene.environment.is_some();
        f
    }

    /// Some primitive's material emits (what [`FeatureSet::emission`]
    /// needs besides the path integrator).
    pub fn emits(scene: &crate::scene::Scene) -> bool {
        let emissive = |m: u32| scene.emission(m) != crate::math::Vec3::ZERO;
        scene.has_emission()
            && (scene.triangles.iter().any(|t| emissive(t.material))
                || scene.spheres.iter().any(|s| emissive(s.material)))
    }

    /// `self` for render settings `s` of a scene for which [`Self::emits`]
    /// is `emits`: `path` exactly as the integrator asks (a mode, not a
    /// capability: a path kernel cannot render Whitted), the path features
    /// added where the settings need them, the other features widened for
    /// a deeper `max_depth` or shadows through glass.
    pub fn for_settings(&self, s: &RenderSettings, emits: bool) -> FeatureSet {
        let mut f = *self;
        f.secondary_rays |= s.max_depth > 1;
        f.glass_shadows |= f.glass && s.shadows_through_glass;
        f.path = s.integrator == crate::scene::Integrator::Path;
        f.emission |= f.path && emits;
        f.environment |= f.path && s.background != crate::math::Vec3::ZERO;
        f
    }

    /// The features of either set.
    pub fn union(&self, other: &FeatureSet) -> FeatureSet {
        let mut a = *self;
        for (x, y) in a.flags_mut().into_iter().zip(other.flags()) {
            *x |= y;
        }
        a
    }

    /// True when every feature of `other` is also in `self`.
    pub fn covers(&self, other: &FeatureSet) -> bool {
        self.flags().iter().zip(other.flags()).all(|(x, y)| *x || !y)
    }

    /// A covering set for composition tests (all 2^22 would take minutes
    /// of naga time): [`ALL`](Self::ALL), [`NONE`](Self::NONE), every set
    /// with exactly one feature, and every set with all but one. Each guard
    /// in the WGSL tests one or two flags, so both values of each flag are
    /// seen with every other flag on and with every other flag off.
    pub fn covering() -> Vec<FeatureSet> {
        let mut v = vec![FeatureSet::ALL, FeatureSet::NONE];
        for i in 0..FeatureSet::COUNT {
            let mut only = FeatureSet::NONE;
            *only.flags_mut()[i] = true;
            let mut but = FeatureSet::ALL;
            *but.flags_mut()[i] = false;
            v.push(only);
            v.push(but);
        }
        v
    }

    /// The prelude constants (`const HAS_…: bool`).
    fn wgsl_consts(&self) -> String {
        Self::TABLE
            .iter()
            .zip(self.flags())
            .map(|(&(_, c), on)| format!("const {c}: bool = {on};\n"))
            .collect()
    }

    /// The files this set composes after the anchor file `anchor` (one of
    /// each file pair anchored there, in table order).
    fn files_after(&self, anchor: &str) -> Vec<(&'static str, &'static str)> {
        Self::FILES
            .iter()
            .filter(|f| f.3 == anchor)
            .map(|&(flag, off, on, _)| if flag(self) { on } else { off })
            .collect()
    }

    /// Every file a flag may compose (both of each pair).
    pub fn switched_files() -> impl Iterator<Item = (&'static str, &'static str)> {
        Self::FILES.iter().flat_map(|&(_, off, on, _)| [off, on])
    }
}

/// Compute workgroup size (8×8 = 64 invocations).
pub const WORKGROUP_X: u32 = 8;
pub const WORKGROUP_Y: u32 = 8;
/// Entry point name in `shaders/main.wgsl`.
pub const ENTRY_POINT: &str = "render";

/// The ray kernel's entry point (`shaders/rays.wgsl`).
pub const RAY_ENTRY_POINT: &str = "trace_rays";

/// The AOV kernel's entry point (`shaders/aov.wgsl`).
pub const AOV_ENTRY_POINT: &str = "aov_main";

/// Creation-time parameters of the composed module.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ShaderConfig {
    /// Traversal stack entries: `max(tree.max_depth, 1)` (see the bound in
    /// `shaders/kdtree.wgsl`).
    pub kd_stack_size: u32,
    /// Where the traversal stack lives, and how a step pushes.
    pub stack: StackKind,
    pub push: StackPush,
    /// What the kernel supports.
    pub features: FeatureSet,
    /// A test's deliberate misbehaviour ([`super::fault::FaultHook`]);
    /// `None` in every kernel a user gets.
    pub fault: Option<super::fault::FaultHook>,
}

impl ShaderConfig {
    /// The all-features, private-stack configuration for a tree of depth
    /// `max_depth`.
    pub fn for_tree_depth(max_depth: u32) -> Self {
        ShaderConfig {
            kd_stack_size: max_depth.max(1),
            stack: StackKind::Private,
            push: StackPush::Conditional,
            features: FeatureSet::ALL,
            fault: None,
        }
    }
}

struct Segment {
    name: &'static str,
    /// First line of the segment in the composed source (1-based).
    first_line: u32,
    lines: u32,
}

/// A composed WGSL module and the map from its lines back to files.
pub struct ComposedShader {
    pub source: String,
    segments: Vec<Segment>,
}

/// A constant the WGSL prelude defines from its Rust definition.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SharedValue {
    U32(u32),
    F32(f32),
}

/// Every constant Rust and WGSL share that does not depend on the scene:
/// defined once in Rust and generated into the prelude under these names
/// (`tests::shared_constants_reach_wgsl_bit_exact` parses them back).
pub fn shared_constants() -> Vec<(&'static str, SharedValue)> {
    use crate::kdtree::KdNode;
    use crate::scene::Wrap;
    use crate::{cpu, math, scene};
    use SharedValue::{F32, U32};
    /// `("NAME", kind(module::NAME))` for each name: the WGSL constant
    /// spelled as its Rust definition.
    macro_rules! same_names {
        ($kind:ident, $module:ident: $($name:ident),+ $(,)?) => {
            [$((stringify!($name), $kind($module::$name))),+]
        };
    }
    let mut v = vec![
        ("WORKGROUP_X", U32(WORKGROUP_X)),
        ("WORKGROUP_Y", U32(WORKGROUP_Y)),
        ("TEX_WRAP_REPEAT", U32(Wrap::Repeat.code())),
        ("TEX_WRAP_CLAMP", U32(Wrap::Clamp.code())),
        ("TEX_WRAP_MIRROR", U32(Wrap::Mirror.code())),
        ("TEX_UNORM16", F32(scene::UNORM16)),
        ("KD_AXIS_MASK", U32(KdNode::AXIS_MASK)),
        ("KD_LEAF", U32(KdNode::LEAF)),
        ("KD_CHILD_SHIFT", U32(KdNode::CHILD_SHIFT)),
        ("F32_MAX", F32(f32::MAX)),
        ("FIXED_FRACTION_BITS", U32(crate::accum::FRACTION_BITS)),
        ("ACCUM_WORDS", U32(crate::accum::ACCUM_WORDS)),
        ("ACCUM_STATUS_BUDGET", U32(super::passes::STATUS_BUDGET)),
        ("ACCUM_STATUS_OVERFLOW", U32(super::passes::STATUS_OVERFLOW)),
        ("ACCUM_STATUS_DONE", U32(super::passes::STATUS_DONE)),
    ];
    v.extend(same_names!(U32, layout: MAT_DIFFUSE, MAT_GLOSSY, MAT_METAL, MAT_MIRROR, MAT_GLASS, MAT_PBR));
    v.extend(same_names!(U32, layout: LIGHT_POINT, LIGHT_AREA, LIGHT_PRIM, TRI_EMITTER_SHIFT));
    v.extend(same_names!(U32, layout: NO_NORMALS, NO_HIT, TRI_FLAG_UV));
    v.extend(same_names!(U32, layout: TEX_SLOTS, TEX_SLOT_BASE, TEX_SLOT_METAL_ROUGH, TEX_SLOT_EMISSION));
    v.extend(same_names!(U32, layout: TEX_SLOT_NORMAL));
    v.extend(same_names!(F32, scene: NORMAL_MAP_MIN_TANGENT2, NORMAL_MAP_MIN_COS_WO));
    v.push(("MIN_ALPHA", F32(cpu::microfacet::MIN_ALPHA)));
    v.extend(same_names!(U32, scene: ALPHA_OPAQUE, ALPHA_MASK, ALPHA_BLEND));
    v.extend(same_names!(U32, cpu: RR_START));
    v.extend(same_names!(F32, scene: ONE_MINUS_EPSILON));
    v.extend(same_names!(U32, math: MAX_GLASS_LAYERS));
    v.extend(same_names!(F32, math: MIN_DIR_COMPONENT, SLAB_WIDEN, SLAB_SHRINK, HIT_ERROR_SCALE, SHADOW_END_SCALE));
    v
}

/// One `const` line. An f32 is written as its exact value in f64 notation
/// (`{:e}` of the widened value): WGSL reads the literal as an abstract
/// float, and converting that exact value back to f32 is exact, so the
/// shader sees the very bits Rust has (a shortest f32 decimal could round
/// twice).
fn wgsl_const(name: &str, v: SharedValue) -> String {
    match v {
        SharedValue::U32(x) => format!("const {name}: u32 = {x}u;\n"),
        SharedValue::F32(x) => format!("const {name}: f32 = {:e};\n", x as f64),
    }
}

fn prelude(cfg: &ShaderConfig) -> String {
    let mut s = String::from("// Generated by src/gpu/shader.rs from the Rust definitions.\n");
    s += &format!("const KD_STACK_SIZE: u32 = {}u;\n", cfg.kd_stack_size);
    s += &format!(
        "const KD_STACK_SLOTS: u32 = {}u;\nconst STACK_PUSH_BRANCH_FREE: bool = {};\n",
        cfg.push.slots(cfg.kd_stack_size),
        cfg.push == StackPush::BranchFree
    );
    for (name, v) in shared_constants() {
        s += &wgsl_const(name, v);
    }
    let features = cfg.features.closed();
    s += &features.wgsl_consts();
    s += &super::loops::LoopCharges::of(&features).wgsl_consts();
    s
}

impl ComposedShader {
    /// Prelude + every file of [`SHADER_FILES`], in order.
    pub fn compose(cfg: &ShaderConfig) -> Self {
        Self::from_parts(Self::parts_of(cfg))
    }

    /// [`Self::compose`] with `extra` files appended (the BSDF probe,
    /// `gpu::probe`).
    pub fn compose_with(cfg: &ShaderConfig, extra: &[(&'static str, &'static str)]) -> Self {
        let mut parts = Self::parts_of(cfg);
        parts.extend(extra.iter().map(|&(n, s)| (n, s.to_string())));
        Self::from_parts(parts)
    }

    /// The named parts of [`Self::compose`], in order.
    fn parts_of(cfg: &ShaderConfig) -> Vec<(&'static str, String)> {
        let mut parts: Vec<(&'static str, String)> = vec![("<prelude>", prelude(cfg))];
        for &(n, s) in SHADER_FILES {
            parts.push((n, s.to_string()));
            if n == "shaders/kdtree.wgsl" {
                let (sn, ss) = STACK_FILES[cfg.stack as usize];
                parts.push((sn, ss.to_string()));
            }
            for (fname, ftext) in cfg.features.closed().files_after(n) {
                parts.push((fname, ftext.to_string()));
            }
        }
        // Last: the status report, or a test's hook in its place (the
        // hook's text exists only in kernels composed with one).
        match cfg.fault {
            None => parts.push((STATUS_FILE.0, STATUS_FILE.1.to_string())),
            Some(hook) => parts.push(("<fault hook>", hook.wgsl())),
        }
        parts
    }

    fn from_parts(parts: Vec<(&'static str, String)>) -> Self {
        let mut source = String::new();
        let mut segments = Vec::new();
        let mut line = 1u32;
        for (name, mut text) in parts {
            if !text.ends_with('\n') {
                text.push('\n');
            }
            let lines = text.lines().count() as u32;
            segments.push(Segment {
                name,
                first_line: line,
                lines,
            });
            line += lines;
            source.push_str(&text);
        }
        ComposedShader { source, segments }
    }

    /// Maps a 1-based line of the composed source to `(file, line in file)`.
    pub fn locate(&self, line: u32) -> (&'static str, u32) {
        for s in &self.segments {
            if line >= s.first_line && line < s.first_line + s.lines {
                return (s.name, line - s.first_line + 1);
            }
        }
        ("<composed>", line)
    }

    fn at(&self, loc: Option<naga::SourceLocation>) -> String {
        match loc {
            Some(l) => {
                let (file, line) = self.locate(l.line_number);
                format!("{file}:{line}:{}", l.line_position)
            }
            None => "<composed>".to_string(),
        }
    }

    /// Parses and validates the module with naga (no GPU needed). Errors
    /// name the original file and line.
    pub fn validate(&self) -> Result<naga::Module, String> {
        let module = naga::front::wgsl::parse_str(&self.source).map_err(|e| {
            format!(
                "{}: WGSL parse error: {}",
                self.at(e.location(&self.source)),
                e.message()
            )
        })?;
        let mut validator = naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::default(),
        );
        validator.validate(&module).map_err(|e| {
            let mut msg = format!("{}: WGSL validation error: {}", self.at(e.location(&self.source)), e);
            let mut src = std::error::Error::source(e.as_inner());
            while let Some(s) = src {
                msg.push_str(&format!(": {s}"));
                src = s.source();
            }
            msg
        })?;
        Ok(module)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `names()` lists exactly the serialized fields that are on, in order.
    #[test]
    fn feature_names_match_the_fields() {
        let v = serde_json::to_value(FeatureSet::ALL).unwrap();
        let fields: Vec<&str> = v.as_object().unwrap().keys().map(|k| k.as_str()).collect();
        let mut names = FeatureSet::ALL.names();
        let mut sorted = fields.clone();
        sorted.sort_unstable();
        names.sort_unstable();
        assert_eq!(names, sorted);
        assert!(FeatureSet::NONE.names().is_empty());
        let only = FeatureSet {
            glass: true,
            ..FeatureSet::NONE
        };
        assert_eq!(only.names(), ["glass"]);
    }

    #[test]
    fn composed_module_validates() {
        for depth in [0, 1, 20, crate::kdtree::MAX_DEPTH] {
            for stack in [StackKind::Private, StackKind::Workgroup] {
                for push in [StackPush::BranchFree, StackPush::Conditional] {
                    let cfg = ShaderConfig {
                        stack,
                        push,
                        ..ShaderConfig::for_tree_depth(depth)
                    };
                    if let Err(e) = ComposedShader::compose(&cfg).validate() {
                        panic!("depth {depth} {stack:?} {push:?}: {e}");
                    }
                }
            }
        }
    }

    /// Every shared constant reaches the shader with the bits of its Rust
    /// definition, and no shader file defines one of them itself.
    #[test]
    fn shared_constants_reach_wgsl_bit_exact() {
        let shader = ComposedShader::compose(&ShaderConfig::for_tree_depth(8));
        let module = naga::front::wgsl::parse_str(&shader.source).expect("parses");
        for (name, want) in shared_constants() {
            let c = module
                .constants
                .iter()
                .find(|(_, c)| c.name.as_deref() == Some(name))
                .unwrap_or_else(|| panic!("{name} missing from the module"))
                .1;
            let got = match module.global_expressions[c.init] {
                naga::Expression::Literal(naga::Literal::U32(x)) => SharedValue::U32(x),
                naga::Expression::Literal(naga::Literal::F32(x)) => SharedValue::F32(x),
                ref e => panic!("{name}: not a literal: {e:?}"),
            };
            match (want, got) {
                (SharedValue::F32(a), SharedValue::F32(b)) => assert_eq!(a.to_bits(), b.to_bits(), "{name}"),
                _ => assert_eq!(want, got, "{name}"),
            }
            for (file, src) in SHADER_FILES
                .iter()
                .copied()
                .chain(STACK_FILES)
                .chain(FeatureSet::switched_files())
                .chain([STATUS_FILE])
            {
                assert!(
                    !src.contains(&format!("const {name}:")) && !src.contains(&format!("override {name}:")),
                    "{file} defines {name} itself"
                );
            }
        }
    }

    /// Every feature set of the covering set composes into a valid module.
    #[test]
    fn covering_feature_sets_validate() {
        for features in FeatureSet::covering() {
            for stack in [StackKind::Private, StackKind::Workgroup] {
                let cfg = ShaderConfig {
                    kd_stack_size: 24,
                    stack,
                    push: StackPush::Conditional,
                    features,
                    fault: None,
                };
                if let Err(e) = ComposedShader::compose(&cfg).validate() {
                    panic!("{features:?} {stack:?}: {e}");
                }
            }
        }
    }

    /// The kernels users get contain no fault hook (not even guarded code),
    /// and every hook composes into a valid module (so a test that uses
    /// one fails on its fault, not on a broken shader).
    #[test]
    fn user_kernels_have_no_fault_hook() {
        use super::super::fault::{FaultHook, HOOK_MARK};
        for features in [FeatureSet::ALL, FeatureSet::NONE] {
            let cfg = ShaderConfig {
                features,
                ..ShaderConfig::for_tree_depth(12)
            };
            let user = ComposedShader::compose(&cfg);
            assert!(!user.source.contains(HOOK_MARK));
            assert!(user.source.contains(STATUS_FILE.1));
            for hook in [FaultHook::SkipStatus, FaultHook::SkipStatusAlways, FaultHook::Stall] {
                let hooked = ComposedShader::compose(&ShaderConfig {
                    fault: Some(hook),
                    ..cfg
                });
                assert!(hooked.source.contains(HOOK_MARK) && !hooked.source.contains(STATUS_FILE.1));
                if let Err(e) = hooked.validate() {
                    panic!("{hook:?}: {e}");
                }
            }
        }
    }

    #[test]
    fn every_file_is_in_the_composition_and_nonempty() {
        let all: Vec<_> = SHADER_FILES
            .iter()
            .copied()
            .chain(STACK_FILES)
            .chain(FeatureSet::switched_files())
            .chain([STATUS_FILE, super::super::probe::PROBE_FILE])
            .collect();
        for (name, text) in &all {
            assert!(!text.trim().is_empty(), "{name} is empty");
        }
        assert_eq!(SHADER_FILES.len(), 11);
        // Every file of shaders/ is composed somewhere (none forgotten).
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/shaders");
        for e in std::fs::read_dir(dir).unwrap() {
            let name = format!("shaders/{}", e.unwrap().file_name().to_string_lossy());
            assert!(all.iter().any(|(n, _)| *n == name), "{name} is in no composition");
        }
        // Every anchor names a composed file.
        for &(_, _, _, anchor) in FeatureSet::FILES {
            assert!(SHADER_FILES.iter().any(|(n, _)| *n == anchor), "{anchor}");
        }
    }

    #[test]
    fn errors_map_back_to_file_and_line() {
        let shader = ComposedShader::from_parts(vec![
            ("a.wgsl", "const A: u32 = 1u;\n".to_string()),
            (
                "b.wgsl",
                "const B: u32 = 2u;\nfn f() -> u32 { return C; }\n".to_string(),
            ),
        ]);
        assert_eq!(shader.locate(1), ("a.wgsl", 1));
        assert_eq!(shader.locate(3), ("b.wgsl", 2));
        let err = shader.validate().unwrap_err();
        assert!(err.starts_with("b.wgsl:2:"), "{err}");
    }
}
