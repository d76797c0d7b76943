//! The serde side of the scene format: finite numbers, 3-vectors and
//! colours with the loader's checks, the fixed tables (`[camera]`,
//! `[image]`, `[render]`) and the per-type fields of materials, lights and
//! objects. The parent module turns them into a scene.

use super::*;

// ---------------------------------------------------------------------------
// Value types: finite numbers, 3-vectors, colours.

/// A finite number of magnitude at most [`MAX_MAGNITUDE`] (integers
/// accepted). `nan`, `inf` and huge values are rejected where they are
/// written.
#[derive(Clone, Copy, Debug)]
pub(super) struct Num(pub(super) f32);

impl<'de> Deserialize<'de> for Num {
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = Num;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number")
            }
            fn visit_f64<E: de::Error>(self, x: f64) -> Result<Num, E> {
                // Checked as f64: `1e39` is finite, only too large for f32
                // (where it would round to infinity).
                if !x.is_finite() {
                    return Err(E::custom(format!("expected a finite number, found {x}")));
                }
                check_magnitude(x).map(Num).map_err(|e| {
                    // `{:e}`: `1e39`, not its 40 digits.
                    E::custom(format!("number {x:e} {}", e.describe()))
                })
            }
            fn visit_i64<E: de::Error>(self, x: i64) -> Result<Num, E> {
                self.visit_f64(x as f64)
            }
            fn visit_u64<E: de::Error>(self, x: u64) -> Result<Num, E> {
                self.visit_f64(x as f64)
            }
        }
        d.deserialize_any(V)
    }
}

/// A whole number from 0 to `u32::MAX` (`width`, `spp`, `seed`, …), with
/// errors that say what is wrong in words rather than serde's "expected
/// u32" (the key's own range, such as `width`'s 1 to 16384, is checked
/// after parsing).
#[derive(Clone, Copy, Debug)]
pub(super) struct Count(pub(super) u32);

impl<'de> Deserialize<'de> for Count {
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = Count;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a whole number")
            }
            fn visit_i64<E: de::Error>(self, x: i64) -> Result<Count, E> {
                if x < 0 {
                    // The key's own minimum (1 for `width`, 0 for `seed`)
                    // is checked after parsing.
                    return Err(E::custom(format!("{x} is negative")));
                }
                self.visit_u64(x as u64)
            }
            fn visit_u64<E: de::Error>(self, x: u64) -> Result<Count, E> {
                u32::try_from(x)
                    .map(Count)
                    .map_err(|_| E::custom(format!("{x} is above the maximum, {}", u32::MAX)))
            }
        }
        d.deserialize_any(V)
    }
}

pub(super) fn seq3<'de, A: SeqAccess<'de>>(mut seq: A) -> Result<Vec3, A::Error> {
    let mut c = [0.0f32; 3];
    for (i, slot) in c.iter_mut().enumerate() {
        match seq.next_element::<Num>()? {
            Some(Num(x)) => *slot = x,
            None => return Err(de::Error::custom(format!("expected 3 numbers, found {i}"))),
        }
    }
    if seq.next_element::<IgnoredAny>()?.is_some() {
        return Err(de::Error::custom("expected 3 numbers, found more"));
    }
    Ok(Vec3::from(c))
}

/// A point or direction: `[x, y, z]`.
#[derive(Clone, Copy, Debug)]
pub(super) struct V3(pub(super) Vec3);

impl<'de> Deserialize<'de> for V3 {
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = V3;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an array of 3 numbers")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<V3, A::Error> {
                seq3(seq).map(V3)
            }
        }
        d.deserialize_any(V)
    }
}

/// A colour or per-axis scale: `[r, g, b]`, or one number for all three.
#[derive(Clone, Copy, Debug)]
pub(super) struct Splat3(pub(super) Vec3);

impl<'de> Deserialize<'de> for Splat3 {
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Splat3;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number or an array of 3 numbers")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<Splat3, A::Error> {
                seq3(seq).map(Splat3)
            }
            fn visit_f64<E: de::Error>(self, x: f64) -> Result<Splat3, E> {
                Ok(Splat3(Vec3::splat(
                    Num::deserialize(de::value::F64Deserializer::<E>::new(x))?.0,
                )))
            }
            fn visit_i64<E: de::Error>(self, x: i64) -> Result<Splat3, E> {
                self.visit_f64(x as f64)
            }
            fn visit_u64<E: de::Error>(self, x: u64) -> Result<Splat3, E> {
                self.visit_f64(x as f64)
            }
        }
        d.deserialize_any(V)
    }
}

// ---------------------------------------------------------------------------
// The fixed tables.

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawTop {
    pub(super) camera: RawCamera,
    #[serde(default)]
    pub(super) image: RawImage,
    #[serde(default)]
    pub(super) render: RawRender,
    #[serde(default)]
    pub(super) environment: RawEnvironment,
    // Checked and converted by hand, from the span-carrying document.
    #[serde(default)]
    #[allow(dead_code)]
    pub(super) materials: IgnoredAny,
    #[serde(default)]
    #[allow(dead_code)]
    pub(super) lights: IgnoredAny,
    #[serde(default)]
    #[allow(dead_code)]
    pub(super) objects: IgnoredAny,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawCamera {
    pub(super) eye: V3,
    pub(super) look_at: V3,
    pub(super) up: Option<V3>,
    pub(super) fov: Option<Num>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawImage {
    pub(super) width: Option<Count>,
    pub(super) height: Option<Count>,
    pub(super) spp: Option<Count>,
    pub(super) max_depth: Option<Count>,
    pub(super) seed: Option<Count>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRender {
    pub(super) integrator: Option<Spanned<String>>,
    pub(super) light_samples: Option<Count>,
    pub(super) shadows_through_glass: Option<bool>,
    pub(super) background: Option<Splat3>,
}

/// `[environment]`: a constant radiance or an equirectangular map.
#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawEnvironment {
    pub(super) radiance: Option<Splat3>,
    pub(super) map: Option<Spanned<String>>,
    pub(super) strength: Option<Num>,
    pub(super) rotate: Option<Num>,
}

// ---------------------------------------------------------------------------
// The per-type fields of materials, lights and objects (`type` removed).

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct DiffuseFields {
    pub(super) albedo: Splat3,
    /// Emitted radiance (path integrator), any material.
    pub(super) emission: Option<Splat3>,
    /// Image multiplying the base colour (sRGB; path relative to the scene).
    pub(super) texture: Option<String>,
    /// Image multiplying `emission` (sRGB); `emission` defaults to 1 with it.
    pub(super) emission_texture: Option<String>,
    /// Tangent-space normal map (linear RGB, glTF's convention, scale 1).
    pub(super) normal_map: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct GlossyFields {
    pub(super) albedo: Splat3,
    pub(super) specular: Splat3,
    pub(super) exponent: Num,
    /// Emitted radiance (path integrator), any material.
    pub(super) emission: Option<Splat3>,
    /// Image multiplying the base colour (sRGB; path relative to the scene).
    pub(super) texture: Option<String>,
    /// Image multiplying `emission` (sRGB); `emission` defaults to 1 with it.
    pub(super) emission_texture: Option<String>,
    /// Tangent-space normal map (linear RGB, glTF's convention, scale 1).
    pub(super) normal_map: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct MetalFields {
    pub(super) reflectance: Splat3,
    /// GGX roughness in [0, 1] (α = roughness²); absent or 0: smooth.
    pub(super) roughness: Option<Num>,
    /// Emitted radiance (path integrator), any material.
    pub(super) emission: Option<Splat3>,
    /// Image multiplying the base colour (sRGB; path relative to the scene).
    pub(super) texture: Option<String>,
    /// Image multiplying `emission` (sRGB); `emission` defaults to 1 with it.
    pub(super) emission_texture: Option<String>,
    /// Tangent-space normal map (linear RGB, glTF's convention, scale 1).
    pub(super) normal_map: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct GlassFields {
    pub(super) ior: Num,
    pub(super) tint: Option<Splat3>,
    /// GGX roughness in [0, 1] (α = roughness²); absent or 0: smooth.
    pub(super) roughness: Option<Num>,
    /// Emitted radiance (path integrator), any material.
    pub(super) emission: Option<Splat3>,
    /// Image multiplying the base colour (sRGB; path relative to the scene).
    pub(super) texture: Option<String>,
    /// Image multiplying `emission` (sRGB); `emission` defaults to 1 with it.
    pub(super) emission_texture: Option<String>,
    /// Tangent-space normal map (linear RGB, glTF's convention, scale 1).
    pub(super) normal_map: Option<String>,
}

/// `type = "pbr"`: glTF's metallic-roughness BRDF (`Bsdf::Pbr`).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct PbrFields {
    pub(super) base_color: Splat3,
    /// In [0, 1]: 0 dielectric, 1 metal.
    pub(super) metallic: Num,
    /// GGX roughness in [0, 1] (α = roughness²; 0 is the narrowest lobe,
    /// not a delta).
    pub(super) roughness: Num,
    /// The dielectric's index (F0 = ((ior−1)/(ior+1))²), at least 1;
    /// absent: 1.5 (glTF's default, F0 = 0.04).
    pub(super) ior: Option<Num>,
    /// Scalar image (linear) multiplying `roughness`.
    pub(super) roughness_texture: Option<String>,
    /// Scalar image (linear) multiplying `metallic`.
    pub(super) metallic_texture: Option<String>,
    /// Emitted radiance (path integrator), any material.
    pub(super) emission: Option<Splat3>,
    /// Image multiplying the base colour (sRGB; path relative to the scene).
    pub(super) texture: Option<String>,
    /// Image multiplying `emission` (sRGB); `emission` defaults to 1 with it.
    pub(super) emission_texture: Option<String>,
    /// `KHR_materials_transmission`'s factor in [0, 1]; absent: 0.
    pub(super) transmission: Option<Num>,
    /// Transmission without refraction (glTF without
    /// `KHR_materials_volume`); absent: true. `false`: the refracting
    /// rough dielectric of index `ior`.
    pub(super) thin_walled: Option<bool>,
    /// Tangent-space normal map (linear RGB, glTF's convention, scale 1).
    pub(super) normal_map: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct PointFields {
    pub(super) position: V3,
    pub(super) intensity: Splat3,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct AreaFields {
    pub(super) corner: V3,
    pub(super) edge_u: V3,
    pub(super) edge_v: V3,
    pub(super) radiance: Splat3,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct SphereFields {
    pub(super) center: V3,
    pub(super) radius: Num,
    pub(super) material: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct MeshFields {
    pub(super) path: String,
    pub(super) material: Option<String>,
    pub(super) smooth: Option<bool>,
    /// The file's axis that points up (`x`, `-z`, ...), turned to +y
    /// exactly before `scale`, `rotate` and `translate`.
    pub(super) up: Option<String>,
    pub(super) translate: Option<V3>,
    pub(super) rotate: Option<V3>,
    pub(super) scale: Option<Splat3>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct QuadFields {
    pub(super) corner: V3,
    pub(super) edge_u: V3,
    pub(super) edge_v: V3,
    pub(super) material: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct TriangleFields {
    pub(super) vertices: [V3; 3],
    pub(super) material: Option<String>,
}

/// A material's texture keys, whatever its type (`roughness_texture` and
/// `metallic_texture` only exist for `pbr`).
#[derive(Default)]
pub(super) struct TextureKeys {
    pub(super) texture: Option<String>,
    pub(super) emission_texture: Option<String>,
    pub(super) roughness_texture: Option<String>,
    pub(super) metallic_texture: Option<String>,
    pub(super) normal_map: Option<String>,
}

impl TextureKeys {
    pub(super) fn colour(texture: Option<String>, emission_texture: Option<String>) -> TextureKeys {
        TextureKeys {
            texture,
            emission_texture,
            ..TextureKeys::default()
        }
    }
}
