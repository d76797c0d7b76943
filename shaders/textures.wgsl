// textures.wgsl — image textures (src/scene/texture.rs, whose
// `Texture::sample` is the twin of `texture_sample` here: same operations
// in the same order, so both backends read the same colours).
// Composed only into kernels with HAS_TEXTURES; others get
// textures_none.wgsl, so their pipelines do not bind these buffers.

/// Texture coordinates of a triangle's corners (`GpuUvs`), one row per
/// triangle.
struct GpuUvs {
    uv0: vec2<f32>,
    uv1: vec2<f32>,
    uv2: vec2<f32>,
}

/// One texture slot of a material (`GpuTexture`): texels from word
/// `offset` of `texels`, two words per texel, linear 16-bit unorm:
///   word 0: bits 0-15 red,  bits 16-31 green;
///   word 1: bits 0-15 blue, bits 16-31 alpha (0xffff: no alpha channel);
/// `wrap` bits 0-1 along u, 2-3 along v (TEX_WRAP_*);
/// `xform_u`, `xform_v` the coordinates' affine map (`UvTransform`).
/// width 0: none.
struct GpuTexture {
    offset: u32,
    width: u32,
    height: u32,
    wrap: u32,
    xform_u: vec4<f32>,
    xform_v: vec4<f32>,
}

@group(0) @binding(11) var<storage, read> uvs: array<GpuUvs>;
/// TEX_SLOTS headers per material: row TEX_SLOTS * material + TEX_SLOT_*.
@group(0) @binding(12) var<storage, read> textures: array<GpuTexture>;
@group(0) @binding(13) var<storage, read> texels: array<u32>;

/// Interpolated texture coordinates at barycentrics (u, v) of triangle
/// `prim` (as `SceneQuery::hit_record`).
fn surface_uv(prim: u32, u: f32, v: f32) -> vec2<f32> {
    let t = uvs[prim];
    let w = 1.0 - u - v;
    return w * t.uv0 + u * t.uv1 + v * t.uv2;
}

/// The two texel indices along one axis and the weight of the second.
struct TexAxis {
    a: u32,
    b: u32,
    f: f32,
}

/// `texture::axis`: the two texel indices along an axis of `n` texels and
/// the second one's weight, for coordinate `c_in` and wrap mode `wrap`.
fn texture_axis(c_in: f32, n: u32, wrap: u32) -> TexAxis {
    // NaN → 0 (x != x only for NaN; the select keeps the comparison).
    let c = select(c_in, 0.0, c_in != c_in);
    var r: f32;
    if (wrap == TEX_WRAP_CLAMP) {
        r = clamp(c, 0.0, 1.0);
    } else if (wrap == TEX_WRAP_MIRROR) {
        let t = c - 2.0 * floor(c * 0.5);
        r = select(t, 2.0 - t, t > 1.0);
    } else {
        r = c - floor(c);
    }
    let x = r * f32(n) - 0.5;
    let xf = floor(x);
    let f = x - xf;
    let last = i32(n) - 1;
    let i0 = i32(xf);
    var a: i32;
    var b: i32;
    if (wrap == TEX_WRAP_REPEAT) {
        let ni = i32(n);
        a = ((i0 % ni) + ni) % ni;
        b = (((i0 + 1) % ni) + ni) % ni;
    } else {
        a = clamp(i0, 0, last);
        b = clamp(i0 + 1, 0, last);
    }
    return TexAxis(u32(a), u32(b), f);
}

fn texel(t: GpuTexture, x: u32, y: u32) -> vec3<f32> {
    let k = t.offset + 2u * (y * t.width + x);
    let rg = texels[k];
    let b = texels[k + 1u];
    return vec3<f32>(f32(rg & 0xffffu), f32(rg >> 16u), f32(b & 0xffffu)) * TEX_UNORM16;
}

fn texture_lerp(a: vec3<f32>, b: vec3<f32>, f: f32) -> vec3<f32> {
    return a + (b - a) * f;
}

/// Bilinear lookup of `t` at `uv` (`Texture::sample`).
fn texture_sample(t: GpuTexture, uv: vec2<f32>) -> vec3<f32> {
    let ax = texture_axis(uv.x, t.width, t.wrap & 3u);
    let ay = texture_axis(uv.y, t.height, (t.wrap >> 2u) & 3u);
    let top = texture_lerp(texel(t, ax.a, ay.a), texel(t, ax.b, ay.a), ax.f);
    let bottom = texture_lerp(texel(t, ax.a, ay.b), texel(t, ax.b, ay.b), ax.f);
    return texture_lerp(top, bottom, ay.f);
}

/// `UvTransform::apply`: the slot's affine map of the coordinates, same
/// operations in the same order (a driver may fuse a product and a sum,
/// which WGSL allows: the last bits can then differ from the CPU's).
fn uv_transform(t: GpuTexture, uv: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(
        t.xform_u.x * uv.x + t.xform_u.y * uv.y + t.xform_u.z,
        t.xform_v.x * uv.x + t.xform_v.y * uv.y + t.xform_v.z,
    );
}

/// The material at surface `s` (`Scene::material_at`): its base colour
/// (albedo, reflectance or tint, all `color`) multiplied by its texture
/// there, and a pbr material's metallic (`specular.x`) and GGX α (from
/// the roughness in `specular.y`) by its metallic-roughness texture's blue
/// and green channels.
fn material_at(s: Surface) -> GpuMaterial {
    var m = materials[s.material];
    if (s.textured) {
        let t = textures[TEX_SLOTS * s.material + TEX_SLOT_BASE];
        if (t.width != 0u) {
            m.color *= texture_sample(t, uv_transform(t, s.uv));
        }
        if (HAS_METAL_ROUGH_MAPS && m.kind == MAT_PBR) {
            let r = textures[TEX_SLOTS * s.material + TEX_SLOT_METAL_ROUGH];
            if (r.width != 0u) {
                let mr = texture_sample(r, uv_transform(r, s.uv));
                m.specular.x *= mr.z;
                let roughness = m.specular.y * mr.y;
                m.specular.y = roughness;
                // `microfacet::alpha_of`.
                m.alpha = max(roughness * roughness, MIN_ALPHA);
            }
        }
    }
    return m;
}

/// The radiance material `material` emits at coordinates `uv`
/// (`Scene::emission_at`): its emission times its emission texture there,
/// when `textured` and it has one.
fn emission_at(material: u32, textured: bool, uv: vec2<f32>) -> vec3<f32> {
    let e = materials[material].emission;
    if (HAS_EMISSION_MAPS && textured && any(e != vec3<f32>(0.0))) {
        let t = textures[TEX_SLOTS * material + TEX_SLOT_EMISSION];
        if (t.width != 0u) {
            return e * texture_sample(t, uv_transform(t, uv));
        }
    }
    return e;
}

/// The alpha of texel (x, y) (bits 16-31 of its second word).
fn texel_alpha(t: GpuTexture, x: u32, y: u32) -> f32 {
    let k = t.offset + 2u * (y * t.width + x);
    return f32(texels[k + 1u] >> 16u) * TEX_UNORM16;
}

/// `Texture::sample_alpha`: the alpha channel, filtered as `texture_sample`
/// filters the colour (same axes, same lerps in the same order).
fn texture_sample_alpha(t: GpuTexture, uv: vec2<f32>) -> f32 {
    let ax = texture_axis(uv.x, t.width, t.wrap & 3u);
    let ay = texture_axis(uv.y, t.height, (t.wrap >> 2u) & 3u);
    let a00 = texel_alpha(t, ax.a, ay.a);
    let a10 = texel_alpha(t, ax.b, ay.a);
    let a01 = texel_alpha(t, ax.a, ay.b);
    let a11 = texel_alpha(t, ax.b, ay.b);
    let top = a00 + (a10 - a00) * ax.f;
    let bottom = a01 + (a11 - a01) * ax.f;
    return top + (bottom - top) * ay.f;
}

/// The alpha of material `material`'s base-colour texture at `uv` (its
/// transform applied), 1 when it has none (`Scene::alpha_coverage`).
fn base_texture_alpha(material: u32, uv: vec2<f32>) -> f32 {
    let t = textures[TEX_SLOTS * material + TEX_SLOT_BASE];
    if (t.width == 0u) {
        return 1.0;
    }
    return texture_sample_alpha(t, uv_transform(t, uv));
}
