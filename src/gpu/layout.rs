//! GPU data layout: `#[repr(C)]` + `Pod` twins of the structs in
//! `shaders/common.wgsl` (same struct and field names) and the constants
//! that give their fields meaning; [`super::arrays`] fills them from a
//! scene.
//!
//! Every struct is made of 16-byte rows (`vec3<f32>` + one 4-byte scalar),
//! which is where WGSL's alignment rules put the members anyway, so the Rust
//! `#[repr(C)]` layout and the WGSL layout coincide without hidden padding.
//! `tests::wgsl_layouts_match_rust` checks every member offset with naga.

use bytemuck::{Pod, Zeroable};

/// Material kinds (`GpuMaterial::kind`), emitted into the WGSL prelude.
pub const MAT_DIFFUSE: u32 = 0;
pub const MAT_GLOSSY: u32 = 1;
/// Metal with Schlick Fresnel.
pub const MAT_METAL: u32 = 2;
/// Metal without Fresnel (constant reflectance).
pub const MAT_MIRROR: u32 = 3;
pub const MAT_GLASS: u32 = 4;
/// glTF's metallic-roughness BRDF (`shaders/pbr.wgsl`): `color` = base
/// colour, `specular.x` = metallic, `param` = IOR, `alpha` = the GGX α.
pub const MAT_PBR: u32 = 5;
/// Light kinds (`GpuLight::kind`).
pub const LIGHT_POINT: u32 = 0;
pub const LIGHT_AREA: u32 = 1;
/// An emissive primitive's row of the path kernel's emitter table
/// (`GpuLight::prim` names it); never one of the scene's lights.
pub const LIGHT_PRIM: u32 = 2;
/// `GpuTriangle::normals` of a flat-shaded triangle.
pub const NO_NORMALS: u32 = u32::MAX;
/// `GpuTriangle::flags` bit 0: the triangle has per-vertex normals.
pub const TRI_FLAG_SMOOTH: u32 = 1;
/// `GpuTriangle::flags` bit 1: the triangle has texture coordinates (its
/// row of the uv buffer is valid).
pub const TRI_FLAG_UV: u32 = 2;
/// `GpuTriangle::flags` bits 2–31 in a path kernel: 1 + the triangle's row
/// in the emitter table, 0 for a triangle next events never choose
/// (`GpuSphere::emitter` likewise).
pub const TRI_EMITTER_SHIFT: u32 = 2;

crate::wgsl_mirror! {
    /// A triangle. `normals` indexes the normals buffer ([`NO_NORMALS`] = flat).
    #[derive(Clone, Copy, Debug, Pod, Zeroable)]
    pub struct GpuTriangle {
        pub v0: [f32; 3],
        pub material: u32,
        pub v1: [f32; 3],
        pub normals: u32,
        pub v2: [f32; 3],
        pub flags: u32,
    }
}

crate::wgsl_mirror! {
    /// Per-vertex shading normals of one smooth triangle. `tangent_row` 1:
    /// the next row holds the corners' tangent frames for its normal map
    /// (xyz in `n0`–`n2`, the handedness `w` as f32 bits in `tangent_row`,
    /// `pad1`, `pad2`; kernels with `HAS_NORMAL_MAPS` read it,
    /// `shaders/normal_maps.wgsl`), 0: none.
    #[derive(Clone, Copy, Debug, Pod, Zeroable)]
    pub struct GpuNormals {
        pub n0: [f32; 3],
        pub tangent_row: u32,
        pub n1: [f32; 3],
        pub pad1: u32,
        pub n2: [f32; 3],
        pub pad2: u32,
    }
}

crate::wgsl_mirror! {
    #[derive(Clone, Copy, Debug, Pod, Zeroable)]
    pub struct GpuSphere {
        pub center: [f32; 3],
        pub radius: f32,
        pub material: u32,
        /// 1 + the sphere's row in the emitter table, or 0
        /// ([`TRI_EMITTER_SHIFT`]).
        pub emitter: u32,
        pub pad1: u32,
        pub pad2: u32,
    }
}

crate::wgsl_mirror! {
    /// `color` = albedo / reflectance / tint / base colour; `param` =
    /// exponent or IOR; `alpha` = the GGX α of a rough metal, mirror or
    /// glass (0: smooth, a delta BSDF) or of a pbr material ([`MAT_PBR`]:
    /// always > 0; `specular.x` is its metallic).
    #[derive(Clone, Copy, Debug, Pod, Zeroable)]
    pub struct GpuMaterial {
        pub color: [f32; 3],
        pub kind: u32,
        pub specular: [f32; 3],
        pub param: f32,
        /// Emitted radiance (the path integrator's emissive surfaces).
        pub emission: [f32; 3],
        pub alpha: f32,
        /// The alpha test (`crate::scene::Alpha`, `shaders/alpha.wgsl`):
        /// `ALPHA_OPAQUE`, `ALPHA_MASK` or `ALPHA_BLEND`, the `MASK`
        /// cutoff and the factor the base-colour texture's alpha is
        /// multiplied by. Read only by kernels with `HAS_ALPHA_CUTOUT`.
        pub alpha_mode: u32,
        pub alpha_cutoff: f32,
        pub alpha_factor: f32,
        pub alpha_pad: u32,
    }
}

crate::wgsl_mirror! {
    /// Texture coordinates of one triangle's corners (`shaders/textures.wgsl`;
    /// one row per triangle, present only in textured scenes).
    #[derive(Clone, Copy, Debug, Pod, Zeroable)]
    pub struct GpuUvs {
        pub uv0: [f32; 2],
        pub uv1: [f32; 2],
        pub uv2: [f32; 2],
    }
}

crate::wgsl_mirror! {
    /// One texture slot of a material ([`TEX_SLOTS`] rows per material, at
    /// `TEX_SLOTS · material + slot`): `width × height` texels from word
    /// `offset` of the texel buffer, two words each (`r | g << 16`, then
    /// `b | a << 16`: linear 16-bit unorm, [`crate::scene::UNORM16`]; `a` is
    /// the alpha channel, 0xffff for a texture without one), row-major, top row
    /// first. `wrap` bits 0–1: the mode along u, bits 2–3 along v
    /// ([`crate::scene::Wrap::code`]). `xform_u`, `xform_v`: the slot's
    /// [`crate::scene::UvTransform`] rows (`.w` unused). `width == 0`: the
    /// slot has no texture.
    #[derive(Clone, Copy, Debug, Pod, Zeroable)]
    pub struct GpuTexture {
        pub offset: u32,
        pub width: u32,
        pub height: u32,
        pub wrap: u32,
        pub xform_u: [f32; 4],
        pub xform_v: [f32; 4],
    }
}

/// Texture slots per material in the texture header buffer: the base
/// colour, the metallic-roughness map, the emission map.
pub const TEX_SLOTS: u32 = 4;
pub const TEX_SLOT_BASE: u32 = 0;
pub const TEX_SLOT_METAL_ROUGH: u32 = 1;
pub const TEX_SLOT_EMISSION: u32 = 2;
/// The normal map ([`crate::scene::NormalMap`]); its `xform_u.w` is the
/// map's `scale`.
pub const TEX_SLOT_NORMAL: u32 = 3;

crate::wgsl_mirror! {
    /// Point light (`position`, `emission` = intensity) or area light
    /// (`position` = corner, edges, `emission` = radiance, precomputed unit
    /// `normal` and `area`).
    #[derive(Clone, Copy, Debug, Pod, Zeroable)]
    pub struct GpuLight {
        pub position: [f32; 3],
        pub kind: u32,
        pub edge_u: [f32; 3],
        pub area: f32,
        pub edge_v: [f32; 3],
        pub den_u: f32,
        pub emission: [f32; 3],
        pub den_v: f32,
        pub normal: [f32; 3],
        /// The path integrator's probability of choosing this row for a
        /// next event (`lights::LightSampler`: the step of `cdf`).
        pub prob: f32,
        /// The hit test's dual axes ([`crate::scene::AreaFrame`]).
        pub axis_u: [f32; 3],
        /// The emitter table's inclusive CDF at this row (path kernels).
        pub cdf: f32,
        pub axis_v: [f32; 3],
        /// A [`LIGHT_PRIM`] row's primitive id.
        pub prim: u32,
    }
}

crate::wgsl_mirror! {
    /// The uniform block, rewritten before every dispatch (tile and sample
    /// range change; the rest is constant for a render).
    #[derive(Clone, Copy, Debug, Pod, Zeroable)]
    pub struct Uniforms {
        pub eye: [f32; 3],
        pub tan_half_w: f32,
        pub forward: [f32; 3],
        pub tan_half_h: f32,
        pub right: [f32; 3],
        pub width: u32,
        pub up: [f32; 3],
        pub height: u32,
        pub background: [f32; 3],
        /// `--clamp`: the largest channel sum one camera sample may add
        /// (the sample is scaled down to it, keeping its colour); 0: off.
        pub sample_clamp: f32,
        pub bounds_min: [f32; 3],
        pub sample_offset: u32,
        pub bounds_max: [f32; 3],
        pub samples_in_pass: u32,
        pub max_depth: u32,
        pub seed: u32,
        pub light_samples: u32,
        pub shadows_through_glass: u32,
        pub num_triangles: u32,
        pub num_spheres: u32,
        pub num_lights: u32,
        /// Rows of the emitter table (`lights`: the scene's lights, then
        /// the emissive primitives; read by path kernels only).
        pub num_emitters: u32,
        pub tile_x: u32,
        pub tile_y: u32,
        pub tile_w: u32,
        pub tile_h: u32,
        /// Workgroup row `r` of a dispatch shades the pass's block row
        /// `(r * row_stride) % pass_rows` ([`super::arrays::workgroup_row_stride`]).
        pub row_stride: u32,
        /// Loop iterations each invocation may charge before its output is
        /// flagged (`u32::MAX`: no limit; [`super::loops::lane_budget`]).
        pub loop_budget: u32,
        /// The accumulation buffer holds image rows `accum_y0 ..
        /// accum_y0 + accum_rows` (a band: an image larger than one storage
        /// binding renders band by band), its status element after them.
        pub accum_y0: u32,
        pub accum_rows: u32,
        /// The ray kernel (`shaders/rays.wgsl`): rays from `ray_first`,
        /// `ray_count` of them, in this dispatch, `rays_per_invocation` per
        /// invocation. The render kernel reads none of the three.
        pub ray_first: u32,
        pub ray_count: u32,
        pub rays_per_invocation: u32,
        /// The value the dispatch's last workgroup writes to the status
        /// word `ACCUM_STATUS_DONE` (render) or the `y` of the ray kernel's
        /// status element: never 0, the sentinel the host clears the word
        /// to before each submission (`super::submit`).
        pub status_token: u32,
        /// The environment map's size (0 × 0: none) and the `cos`, `sin`
        /// of its rotation about +Y (`shaders/environment.wgsl`).
        pub env_width: u32,
        pub env_height: u32,
        pub env_cos: f32,
        pub env_sin: f32,
        /// The pass shades the tile's 8×8 blocks (`block_x0 + i ·
        /// block_step_x`, `block_y0 + j · block_step_y`): workgroup `(i, r)`
        /// takes `j = (r · row_stride) % pass_rows` (`super::passes::Pass`;
        /// the whole tile: origin 0, steps 1).
        pub block_x0: u32,
        pub block_y0: u32,
        pub block_step_x: u32,
        pub block_step_y: u32,
        pub pass_rows: u32,
        /// Workgroups of slice `z` of a dispatch trace samples
        /// `sample_offset + z · samples_in_pass ..` up to `sample_end`
        /// (global sample indices) into accumulation copy `z`, which starts
        /// at word `z · accum_copy_words` of `accum`.
        pub sample_end: u32,
        pub accum_copy_words: u32,
        /// The first status word (after every copy's pixels).
        pub accum_status: u32,
    }
}

/// The primitive index of "no hit" (a miss, no light), in both kernels
/// and [`GpuRayHit`] (generated into the WGSL prelude as `NO_HIT`).
pub const NO_HIT: u32 = u32::MAX;

crate::wgsl_mirror! {
    /// One ray of the ray kernel's input (`shaders/rays.wgsl`): two vectors,
    /// as two loads (llvmpipe turns each member load of a per-lane address
    /// into a loop over the lanes, so vectors beat scalar members).
    #[derive(Clone, Copy, Debug, Pod, Zeroable)]
    pub struct GpuRay {
        /// Origin in xyz, the largest hit distance in w.
        pub origin_t_max: [f32; 4],
        /// Unit direction in xyz; w unused.
        pub dir: [f32; 4],
    }
}

crate::wgsl_mirror! {
    /// One closest hit of the ray kernel: `t`, `u`, `v` as f32 bits (integers,
    /// so no driver can flush or canonicalize them) and the primitive
    /// (`NO_HIT` on a miss), in one vector. The element after the last ray's
    /// is the status: x != 0 when an invocation passed its loop budget.
    #[derive(Clone, Copy, Debug, Pod, Zeroable)]
    pub struct GpuRayHit {
        /// (t bits, prim, u bits, v bits).
        pub t_prim_u_v: [u32; 4],
    }
}

const _: () = assert!(std::mem::size_of::<GpuRay>() == 32);
const _: () = assert!(std::mem::size_of::<GpuRayHit>() == 16);
const _: () = assert!(std::mem::size_of::<GpuTriangle>() == 48);
const _: () = assert!(std::mem::size_of::<GpuNormals>() == 48);
const _: () = assert!(std::mem::size_of::<GpuSphere>() == 32);
const _: () = assert!(std::mem::size_of::<GpuMaterial>() == 64);
const _: () = assert!(std::mem::size_of::<GpuLight>() == 112);
const _: () = assert!(std::mem::size_of::<Uniforms>() == 240);
const _: () = assert!(std::mem::size_of::<crate::kdtree::KdNode>() == 8);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gpu::shader::{ComposedShader, ShaderConfig};
    use crate::wgsl_mirror::MirrorLayout;

    /// Every struct mirrored in WGSL, as declared (`wgsl_mirror!`).
    fn mirrored() -> Vec<MirrorLayout> {
        vec![
            MirrorLayout::of::<crate::kdtree::KdNode>(),
            MirrorLayout::of::<GpuTriangle>(),
            MirrorLayout::of::<GpuNormals>(),
            MirrorLayout::of::<GpuSphere>(),
            MirrorLayout::of::<GpuMaterial>(),
            MirrorLayout::of::<GpuLight>(),
            MirrorLayout::of::<Uniforms>(),
            MirrorLayout::of::<GpuRay>(),
            MirrorLayout::of::<GpuRayHit>(),
            MirrorLayout::of::<GpuUvs>(),
            MirrorLayout::of::<GpuTexture>(),
        ]
    }

    /// Each Rust struct declared with `wgsl_mirror!` has a WGSL struct of
    /// its name with its size and, member by member, its names and offsets
    /// (naga's layouter on the all-features kernel); and every struct a
    /// WGSL binding holds is one of them, so a new buffer row cannot go
    /// unmirrored.
    #[test]
    fn wgsl_layouts_match_rust() {
        let module = ComposedShader::compose(&ShaderConfig::for_tree_depth(4))
            .validate()
            .unwrap();
        let mut layouter = naga::proc::Layouter::default();
        layouter.update(module.to_ctx()).unwrap();
        let rust = mirrored();
        for m in &rust {
            let (handle, ty) = module
                .types
                .iter()
                .find(|(_, t)| t.name.as_deref() == Some(m.name))
                .unwrap_or_else(|| panic!("struct {} not in WGSL", m.name));
            let naga::TypeInner::Struct { members: wgsl, span } = &ty.inner else {
                panic!("{} is not a struct", m.name);
            };
            assert_eq!(
                *span as usize, m.size,
                "{}: WGSL size {span} vs Rust {}",
                m.name, m.size
            );
            assert_eq!(layouter[handle].size as usize, m.size, "{}: layouter size", m.name);
            let wgsl: Vec<(&str, usize)> = wgsl
                .iter()
                .map(|w| (w.name.as_deref().unwrap_or("?"), w.offset as usize))
                .collect();
            assert_eq!(wgsl, m.members, "{}: WGSL members vs Rust", m.name);
        }
        for (_, var) in module.global_variables.iter() {
            if var.binding.is_none() {
                continue;
            }
            let mut ty = &module.types[var.ty];
            if let naga::TypeInner::Array { base, .. } = ty.inner {
                ty = &module.types[base];
            }
            if let (naga::TypeInner::Struct { .. }, Some(name)) = (&ty.inner, ty.name.as_deref()) {
                assert!(
                    rust.iter().any(|m| m.name == name),
                    "WGSL binding {:?} holds struct {name}, which no Rust struct mirrors (declare it with wgsl_mirror!)",
                    var.name
                );
            }
        }
    }
}
