//! Scenes: the resolved, renderer-ready description (this module) and the
//! loaders that produce it (`file` for TOML scene files, `obj` for OBJ/MTL,
//! `frame` for the scene around a bare model, `view` and `write` for the
//! command line's camera changes and `--write-scene`).
//!
//! Everything here is in world space and already validated: renderers never
//! see a material name, a file path or an unchecked number.

mod alpha;
mod environment;
mod error;
mod file;
mod frame;
mod gltf;
mod indexed;
mod meshes;
mod mtl;
mod normal_map;
mod obj;
mod texture;
mod view;
mod write;

pub use alpha::{ALPHA_BLEND, ALPHA_MASK, ALPHA_OPAQUE, Alpha, alpha_hash};
pub use environment::{EnvironmentMap, MAX_ENVIRONMENT_SIDE, ONE_MINUS_EPSILON};
pub use error::{MAX_SCENE_FILE_BYTES, SceneError, SourceLoc};
pub use file::{MAX_IMAGE_SIDE, load_scene, load_scene_or_model, parse_scene_str};
pub use frame::{frame_gltf, frame_model, scene_for_model, scene_for_model_up};
pub use gltf::{GltfModel, load_gltf, map_material, parse_gltf_bytes};
pub use meshes::{MODEL_EXTENSIONS, is_model_file, load_mesh, parse_off_str, parse_ply_bytes, parse_stl_bytes};
pub use mtl::{MtlLibrary, MtlMaterial, MtlTexture, parse_mtl_str};
pub use normal_map::{
    NORMAL_MAP_MIN_COS_WO, NORMAL_MAP_MIN_TANGENT2, NormalMap, add_missing_tangents, interpolate_tangent,
    mikktspace_tangents, perturb as perturb_normal,
};
pub use obj::{ObjModel, ObjOptions, UpAxis, load_obj, parse_obj_str};
pub use texture::{Channel, Encoding, MAX_TEXCOORD, MAX_TEXTURE_SIDE, Texture, TextureRef, UNORM16, UvTransform, Wrap};
pub use view::{CameraChange, MAX_ELEVATION_DEG, bounding_sphere};
pub use write::model_scene_toml;

use crate::math::{Aabb, Vec2, Vec3};
use glam::Vec4;

/// Largest magnitude accepted for any number in a scene or model
/// (coordinates, radii, colours, …). Ray arithmetic squares distances in
/// `f32`, which overflows past about 1.8e19, so larger values could only
/// give a NaN camera or a black image; loaders reject them with an error
/// instead.
pub const MAX_MAGNITUDE: f32 = 1e15;

/// Pinhole camera. `vfov_deg` is the full vertical field of view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub eye: Vec3,
    pub look_at: Vec3,
    pub up: Vec3,
    pub vfov_deg: f32,
}

/// The camera's orthonormal frame and the image-plane half extents at unit
/// distance, as both renderers use them to generate primary rays.
#[derive(Clone, Copy, Debug)]
pub struct CameraFrame {
    pub eye: Vec3,
    pub forward: Vec3,
    pub right: Vec3,
    pub up: Vec3,
    /// `tan(vfov/2)`: half height of the image plane at distance 1.
    pub tan_half_h: f32,
    /// `tan_half_h · width / height`.
    pub tan_half_w: f32,
}

impl Camera {
    /// The frame for an image of `width × height` pixels. The camera has been
    /// validated (eye ≠ look_at, up not parallel to the view direction).
    pub fn frame(&self, width: u32, height: u32) -> CameraFrame {
        let forward = (self.look_at - self.eye).normalize();
        let right = forward.cross(self.up).normalize();
        let up = right.cross(forward);
        let tan_half_h = (self.vfov_deg.to_radians() * 0.5).tan();
        CameraFrame {
            eye: self.eye,
            forward,
            right,
            up,
            tan_half_h,
            tan_half_w: tan_half_h * width as f32 / height as f32,
        }
    }
}

impl CameraFrame {
    /// Unit direction through image position `(sx, sy)` in pixels, measured
    /// from the top-left corner (`(0.5, 0.5)` is the first pixel's centre).
    pub fn direction(&self, sx: f32, sy: f32, width: u32, height: u32) -> Vec3 {
        let ndc_x = 2.0 * sx / width as f32 - 1.0;
        let ndc_y = 1.0 - 2.0 * sy / height as f32;
        (self.forward + ndc_x * self.tan_half_w * self.right + ndc_y * self.tan_half_h * self.up).normalize()
    }
}

/// How a surface scatters light: the BSDF's kind and parameters, in
/// physical terms (all colours are linear RGB reflectances in `[0, 1]`).
/// Both backends evaluate and sample it through one seam each
/// (`src/cpu/bsdf.rs`, `shaders/bsdf.wgsl`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Bsdf {
    /// Lambertian: BRDF `albedo / π`.
    Diffuse { albedo: Vec3 },
    /// Lambertian plus energy-normalized Blinn-Phong:
    /// `albedo/π + specular · c(n) · cos^n θ_h` with the exact
    /// normalization `c(n) = (n+2)(n+4) / (8π (2^(−n/2) + n))` (the lobe
    /// reflects all it receives at normal incidence, less elsewhere).
    Glossy {
        albedo: Vec3,
        specular: Vec3,
        exponent: f32,
    },
    /// A conductor. `fresnel = true` (material type `metal`) uses Schlick's
    /// approximation with `reflectance` as F0, so the tint whitens at
    /// grazing angles; `false` (type `mirror`) reflects `reflectance` at
    /// every angle. `roughness` 0: perfect specular reflection (a delta
    /// BSDF); above 0: GGX microfacets with α = roughness² (the glTF and
    /// Blender convention), height-correlated Smith masking-shadowing,
    /// single scattering (Mitsuba 3's `roughconductor`).
    Metal {
        reflectance: Vec3,
        fresnel: bool,
        roughness: f32,
    },
    /// A dielectric: Fresnel-weighted reflection and refraction, with total
    /// internal reflection handled explicitly; `tint` multiplies
    /// transmitted light. `roughness` 0: smooth (delta); above 0: the rough
    /// dielectric of Walter et al. 2007 with GGX, α = roughness² (Mitsuba 3's
    /// `roughdielectric`).
    Glass { ior: f32, tint: Vec3, roughness: f32 },
    /// glTF 2.0's metallic-roughness BRDF (its Appendix B; `cpu::pbr`):
    /// GGX specular (α = roughness², height-correlated Smith) with Schlick
    /// Fresnel, F0 = `base_color` for the metal and `((ior−1)/(ior+1))²`
    /// for the dielectric, whose Fresnel-weighted remainder is Lambertian
    /// `base_color`; the two mixed by `metallic`. Never delta (roughness 0
    /// is the narrowest GGX lobe, `cpu::microfacet::MIN_ALPHA`).
    /// `transmission` (`KHR_materials_transmission`'s factor, in [0, 1])
    /// transmits that share of the dielectric's Fresnel remainder instead
    /// of reflecting it diffusely: `thin_walled` (no
    /// `KHR_materials_volume`) through a GGX lobe mirrored through the
    /// surface plane, else through the refracting rough dielectric.
    Pbr {
        base_color: Vec3,
        metallic: f32,
        roughness: f32,
        ior: f32,
        transmission: f32,
        thin_walled: bool,
    },
}

impl Bsdf {
    /// The BSDF of the material used when a scene or model names none:
    /// mid-grey diffuse.
    pub const DEFAULT: Bsdf = Bsdf::Diffuse {
        albedo: Vec3::splat(0.7),
    };

    /// A smooth (delta) metal or mirror.
    pub const fn smooth_metal(reflectance: Vec3, fresnel: bool) -> Bsdf {
        Bsdf::Metal {
            reflectance,
            fresnel,
            roughness: 0.0,
        }
    }

    /// Smooth (delta) glass.
    pub const fn smooth_glass(ior: f32, tint: Vec3) -> Bsdf {
        Bsdf::Glass {
            ior,
            tint,
            roughness: 0.0,
        }
    }

    /// The BSDF with its base colour (diffuse and glossy albedo, metal
    /// reflectance, glass tint: what a texture modulates) multiplied by `c`.
    pub fn with_base_color_scaled(self, c: Vec3) -> Bsdf {
        match self {
            Bsdf::Diffuse { albedo } => Bsdf::Diffuse { albedo: albedo * c },
            Bsdf::Glossy {
                albedo,
                specular,
                exponent,
            } => Bsdf::Glossy {
                albedo: albedo * c,
                specular,
                exponent,
            },
            Bsdf::Metal {
                reflectance,
                fresnel,
                roughness,
            } => Bsdf::Metal {
                reflectance: reflectance * c,
                fresnel,
                roughness,
            },
            Bsdf::Glass { ior, tint, roughness } => Bsdf::Glass {
                ior,
                tint: tint * c,
                roughness,
            },
            Bsdf::Pbr {
                base_color,
                metallic,
                roughness,
                ior,
                transmission,
                thin_walled,
            } => Bsdf::Pbr {
                base_color: base_color * c,
                metallic,
                roughness,
                ior,
                transmission,
                thin_walled,
            },
        }
    }
}

/// One material of a scene or model: its name (for stats, the viewer and
/// errors), how it scatters, what it emits and its texture. One row holds
/// them all, so nothing keeps parallel lists equal in length by hand.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    pub name: String,
    pub bsdf: Bsdf,
    /// Emitted radiance (zero for most). Surfaces emit on the side their
    /// geometric normal faces (a triangle's winding, a sphere's outside).
    /// Only the path integrator renders emission.
    pub emission: Vec3,
    /// The texture multiplying the base colour (an index into
    /// `Scene::textures` or the model's textures). Only triangles with `uv`
    /// are textured; anything else shows the base colour.
    pub texture: Option<u32>,
    /// glTF's other texture slots and the base colour's coordinate map
    /// (none and the identity for every other format).
    pub maps: MaterialMaps,
}

/// A material's texture slots besides the base colour's texture itself.
/// All slots read the same texture coordinates (the triangle's `uv`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MaterialMaps {
    /// `KHR_texture_transform` of [`Material::texture`]'s lookup.
    pub base_transform: UvTransform,
    /// glTF's `metallicRoughnessTexture` (decoded linear): its blue channel
    /// multiplies a [`Bsdf::Pbr`]'s `metallic`, its green channel the
    /// `roughness` (other BSDFs ignore it).
    pub metal_rough: Option<TextureRef>,
    /// glTF's `emissiveTexture` (sRGB): multiplies [`Material::emission`].
    pub emission: Option<TextureRef>,
    /// glTF's `alphaMode` with its factor and cutoff ([`Alpha`]; the
    /// texture alpha is the base-colour texture's).
    pub alpha: Alpha,
    /// glTF's `normalTexture` (decoded linear) and its scale: perturbs the
    /// shading normal of triangles with `uv` and `tangents`
    /// ([`normal_map`](self::normal_map)).
    pub normal: Option<NormalMap>,
}

impl Material {
    /// A material named `name` scattering by `bsdf`, emitting nothing,
    /// untextured.
    pub fn new(name: impl Into<String>, bsdf: Bsdf) -> Material {
        Material {
            name: name.into(),
            bsdf,
            emission: Vec3::ZERO,
            texture: None,
            maps: MaterialMaps::default(),
        }
    }

    /// The material used when a scene or model names none: `default`,
    /// [`Bsdf::DEFAULT`].
    pub fn default_grey() -> Material {
        Material::new("default", Bsdf::DEFAULT)
    }

    /// Its metallic-roughness map where it changes the image: only a
    /// [`Bsdf::Pbr`] reads one.
    pub fn metal_rough_map(&self) -> Option<TextureRef> {
        self.maps.metal_rough.filter(|_| matches!(self.bsdf, Bsdf::Pbr { .. }))
    }

    /// Its emission map where it changes the image: only where the
    /// material emits (the map multiplies [`Material::emission`]).
    pub fn emission_map(&self) -> Option<TextureRef> {
        self.maps.emission.filter(|_| self.emission != Vec3::ZERO)
    }

    /// Its normal map's texture ([`MaterialMaps::normal`]), as
    /// [`Scene::uses_map`] takes a slot.
    pub fn normal_map(&self) -> Option<TextureRef> {
        self.maps.normal.map(|m| m.texture)
    }

    /// `self` with its texture indices moved by `base` (its model's
    /// textures appended to a scene's from index `base`).
    pub fn with_textures_from(self, base: u32) -> Material {
        let shift = |r: Option<TextureRef>| {
            r.map(|r| TextureRef {
                texture: base + r.texture,
                ..r
            })
        };
        Material {
            texture: self.texture.map(|t| base + t),
            maps: MaterialMaps {
                metal_rough: shift(self.maps.metal_rough),
                emission: shift(self.maps.emission),
                normal: self.maps.normal.map(|m| NormalMap {
                    texture: shift(Some(m.texture)).unwrap_or(m.texture),
                    ..m
                }),
                ..self.maps
            },
            ..self
        }
    }

    /// `self` emitting `emission`.
    pub fn emitting(self, emission: Vec3) -> Material {
        Material { emission, ..self }
    }
}

/// Light sources. Lights are not part of the geometry (they are not in the
/// k-d tree); area lights are still visible to camera and specular rays.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Light {
    /// Isotropic point light; `intensity` in W/sr (per RGB channel).
    Point { position: Vec3, intensity: Vec3 },
    /// A one-sided parallelogram ([`AreaLight`]).
    Area(AreaLight),
}

/// One-sided parallelogram `corner + s·edge_u + t·edge_v`, `s,t ∈ [0,1]`,
/// emitting `radiance` towards `edge_u × edge_v`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AreaLight {
    pub corner: Vec3,
    pub edge_u: Vec3,
    pub edge_v: Vec3,
    pub radiance: Vec3,
}

impl AreaLight {
    /// The frame both renderers sample and hit-test with ([`AreaFrame`]).
    pub fn frame(&self) -> AreaFrame {
        AreaFrame::new(self.edge_u, self.edge_v)
    }

    /// The point at parallelogram coordinates `(s, t)`.
    pub fn point(&self, s: f32, t: f32) -> Vec3 {
        self.corner + s * self.edge_u + t * self.edge_v
    }
}

/// What both renderers derive from an area light's edges: its unit normal,
/// its area, and the dual axes that give a point's parallelogram
/// coordinates, so the emitter seen by camera rays is exactly the
/// parallelogram that is sampled for lighting.
///
/// For `q = corner + s·edge_u + t·edge_v`, `s = (q − corner)·axis_u / den_u`
/// and `t = (q − corner)·axis_v / den_v`, with `axis_u = edge_v × n` and
/// `axis_v = n × edge_u` (`n` the unit normal: each axis is perpendicular
/// to the other edge, so the other coordinate drops out, and no product
/// grows past the edges' own magnitude squared). Perpendicular edges (a
/// rectangle) use the edges themselves, `axis_u = edge_u`, `den_u =
/// |edge_u|²`: the same values, with the rounding of the projection
/// renderers used before skewed edges were handled.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AreaFrame {
    /// `(edge_u × edge_v) / area`; zero for a degenerate (zero-area) light,
    /// which is then never hit and lights nothing.
    pub normal: Vec3,
    /// `|edge_u × edge_v|`.
    pub area: f32,
    pub axis_u: Vec3,
    pub den_u: f32,
    pub axis_v: Vec3,
    pub den_v: f32,
}

impl AreaFrame {
    /// The frame of each light (`None` for a point light), in light order:
    /// what both renderers compute once per render.
    pub fn of_lights(lights: &[Light]) -> Vec<Option<AreaFrame>> {
        lights
            .iter()
            .map(|l| match *l {
                Light::Area(a) => Some(a.frame()),
                Light::Point { .. } => None,
            })
            .collect()
    }

    pub fn new(edge_u: Vec3, edge_v: Vec3) -> Self {
        let c = edge_u.cross(edge_v);
        let area = robust_length(c);
        if !area.is_finite() || area <= 0.0 {
            return AreaFrame {
                normal: Vec3::ZERO,
                area: 0.0,
                axis_u: Vec3::ZERO,
                den_u: 1.0,
                axis_v: Vec3::ZERO,
                den_v: 1.0,
            };
        }
        let normal = c / area;
        let (axis_u, axis_v) = if edge_u.dot(edge_v) == 0.0 {
            (edge_u, edge_v)
        } else {
            (edge_v.cross(normal), normal.cross(edge_u))
        };
        AreaFrame {
            normal,
            area,
            axis_u,
            den_u: edge_u.dot(axis_u),
            axis_v,
            den_v: edge_v.dot(axis_v),
        }
    }

    /// The parallelogram coordinates `(s, t)` of the in-plane offset `rel`
    /// from the corner; the point is on the light when both lie in [0, 1].
    #[inline]
    pub fn coords(&self, rel: Vec3) -> (f32, f32) {
        (rel.dot(self.axis_u) / self.den_u, rel.dot(self.axis_v) / self.den_v)
    }
}

/// `|v|`, also where `|v|²` overflows or underflows f32 (an area light
/// with edges near the loader's 1e15 limit has `|u × v|² ≈ 1e60`): then
/// computed on `v` scaled by its largest component. Elsewhere exactly
/// `v.length()`.
fn robust_length(v: Vec3) -> f32 {
    let l2 = v.length_squared();
    if l2.is_finite() && l2 >= f32::MIN_POSITIVE {
        return l2.sqrt();
    }
    let m = v.abs().max_element();
    if !m.is_finite() || m <= 0.0 {
        return m;
    }
    m * (v / m).length()
}

/// A world-space triangle. `normals` holds per-vertex shading normals for
/// smooth-shaded meshes, `None` for flat shading (geometric normal); `uv`
/// the texture coordinates of its corners (image convention, see
/// [`Texture`]), `None` when the file gave none; `tangents` the tangent
/// frames of its corners for a normal map (xyz the tangent, w ±1 the
/// bitangent's handedness: `b = w · n × t`, glTF's `TANGENT`), present only
/// where the triangle's material has a normal map, it has `uv` and
/// `normals` ([`NormalMap`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Triangle {
    pub v: [Vec3; 3],
    pub normals: Option<[Vec3; 3]>,
    pub uv: Option<[Vec2; 3]>,
    pub tangents: Option<[Vec4; 3]>,
    pub material: u32,
}

impl Triangle {
    pub fn bounds(&self) -> Aabb {
        Aabb::from_points(&self.v)
    }

    /// Unnormalized geometric normal `(v1-v0) × (v2-v0)`.
    pub fn geometric_normal(&self) -> Vec3 {
        (self.v[1] - self.v[0]).cross(self.v[2] - self.v[0])
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    pub center: Vec3,
    pub radius: f32,
    pub material: u32,
}

/// Image and light-transport settings (the `[image]` and `[render]` tables).
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    /// Camera samples per pixel.
    pub spp: u32,
    /// Maximum number of ray segments per camera sample (1 = primary rays
    /// only: direct lighting, no reflection or refraction).
    pub max_depth: u32,
    pub seed: u32,
    /// Area lights are sampled with `light_samples²` stratified samples per
    /// shading point.
    pub light_samples: u32,
    /// Let shadow rays pass through glass, attenuated by its tint (not
    /// physically based; off by default).
    pub shadows_through_glass: bool,
    /// Radiance of rays that leave the scene. With the path integrator it
    /// is also a constant environment light: it lights the scene.
    pub background: Vec3,
    /// The light transport ([`Integrator`]).
    pub integrator: Integrator,
    /// `--clamp X`: no camera sample adds more than a channel sum of `X`
    /// ([`crate::render::clamp_sample`]; biased, off by default).
    pub sample_clamp: Option<f32>,
}

/// How light is transported (`[render] integrator`, `--integrator`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Integrator {
    /// The original report's model (`docs/transport.md`): diffuse and
    /// glossy surfaces see the lights directly; mirror and glass chains up
    /// to `max_depth` segments. What scene files get without the key.
    #[default]
    Whitted,
    /// Unidirectional path tracing with next-event estimation and multiple
    /// importance sampling (`docs/transport.md`, "Path tracing"); indirect
    /// light, emissive surfaces and the environment; both backends
    /// (`src/cpu/path.rs`, `shaders/path.wgsl`).
    Path,
}

impl Integrator {
    /// Every integrator, with [`Integrator::name`] its spelling.
    pub const ALL: [Integrator; 2] = [Integrator::Path, Integrator::Whitted];

    pub fn name(self) -> &'static str {
        match self {
            Integrator::Whitted => "whitted",
            Integrator::Path => "path",
        }
    }
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 320,
            height: 240,
            spp: 16,
            max_depth: 8,
            seed: 0,
            light_samples: 1,
            shadows_through_glass: false,
            background: Vec3::ZERO,
            integrator: Integrator::Whitted,
            sample_clamp: None,
        }
    }
}

/// What the loaders return: the scene plus the problems that did not stop
/// loading (a missing MTL file, an unknown `usemtl` name, dropped degenerate
/// faces), each a one-line message naming the file and what was substituted.
/// The CLI prints them; tests assert on them.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadedScene {
    pub scene: Scene,
    pub warnings: Vec<String>,
    /// Triangles the loader added: the ground plane under a bare model
    /// ([`scene_for_model`]), 0 for a scene file. They come last in
    /// `scene.triangles`.
    pub ground_triangles: usize,
    /// The lights were generated around a bare model ([`scene_for_model`]'s
    /// key and fill): the camera flags turn them with the camera
    /// ([`CameraChange::apply`]), so they keep lighting the side in view.
    pub framed_lights: bool,
}

/// A loaded, validated scene in world space.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    pub camera: Camera,
    pub settings: RenderSettings,
    /// The materials primitives refer to by index.
    pub materials: Vec<Material>,
    pub lights: Vec<Light>,
    pub triangles: Vec<Triangle>,
    pub spheres: Vec<Sphere>,
    /// Image textures, referenced by [`Material::texture`].
    pub textures: Vec<Texture>,
    /// The environment map (`[environment] map`), which replaces
    /// `settings.background` as the radiance of rays that leave the scene
    /// (and, with the path integrator, lights it); `None` for the constant
    /// background.
    pub environment: Option<std::sync::Arc<EnvironmentMap>>,
}

impl Scene {
    /// The texture of material `m`, if it has one.
    #[inline]
    pub fn texture_of(&self, m: u32) -> Option<&Texture> {
        let t = self.materials.get(m as usize)?.texture?;
        self.textures.get(t as usize)
    }

    /// True when material `m` has some texture that exists (base colour,
    /// metallic-roughness or emission, whatever its kind and emission:
    /// the texture buffers are uploaded once, and a viewer edit of the
    /// kind or emission may make a map matter; the kernels' lookups of a
    /// map follow [`Scene::uses_map`]).
    pub fn has_textures(&self, m: u32) -> bool {
        let Some(mat) = self.materials.get(m as usize) else {
            return false;
        };
        let exists = |t: Option<u32>| t.is_some_and(|t| (t as usize) < self.textures.len());
        exists(mat.texture)
            || exists(mat.maps.metal_rough.map(|r| r.texture))
            || exists(mat.maps.emission.map(|r| r.texture))
            || exists(mat.normal_map().map(|r| r.texture))
    }

    /// True when some triangle with texture coordinates uses a textured
    /// material: what the renderers' texture code is needed for.
    pub fn uses_textures(&self) -> bool {
        !self.textures.is_empty()
            && self
                .triangles
                .iter()
                .any(|t| t.uv.is_some() && self.has_textures(t.material))
    }

    /// True when some triangle with texture coordinates uses a material
    /// whose map `slot` ([`Material::metal_rough_map`] or
    /// [`Material::emission_map`]) has a texture: what the kernels'
    /// lookups of that slot are needed for.
    pub fn uses_map(&self, slot: fn(&Material) -> Option<TextureRef>) -> bool {
        !self.textures.is_empty()
            && self.triangles.iter().any(|t| {
                t.uv.is_some()
                    && self
                        .materials
                        .get(t.material as usize)
                        .and_then(slot)
                        .is_some_and(|r| (r.texture as usize) < self.textures.len())
            })
    }

    fn map_texture(&self, r: Option<TextureRef>) -> Option<(&Texture, UvTransform)> {
        let r = r?;
        Some((self.textures.get(r.texture as usize)?, r.transform))
    }

    /// The BSDF of material `m` as seen at a hit with texture coordinates
    /// `uv` (`None` for spheres and triangles without coordinates): its
    /// base colour multiplied by its texture there, if it has one, and a
    /// pbr material's metallic and roughness by its metallic-roughness
    /// texture's blue and green channels. Both renderers shade with this.
    #[inline]
    pub fn material_at(&self, m: u32, uv: Option<Vec2>) -> Bsdf {
        let mat = &self.materials[m as usize];
        let mut bsdf = mat.bsdf;
        let Some(uv) = uv else {
            return bsdf;
        };
        if let Some(t) = self.texture_of(m) {
            bsdf = bsdf.with_base_color_scaled(t.sample(mat.maps.base_transform.apply(uv)));
        }
        if let (
            Some((t, xf)),
            Bsdf::Pbr {
                metallic, roughness, ..
            },
        ) = (self.map_texture(mat.maps.metal_rough), &mut bsdf)
        {
            let mr = t.sample(xf.apply(uv));
            *metallic *= mr.z;
            *roughness *= mr.y;
        }
        bsdf
    }

    /// The shading normal of triangle `tri` at barycentrics `(u, v)` and
    /// texture coordinates `uv`: `n` (its unit interpolated shading normal,
    /// outward) perturbed by its material's normal map
    /// ([`normal_map::perturb`]; `n_g` the unit outward geometric normal,
    /// `wo` minus the ray's direction), or `n` where the triangle has no tangents or the map no texture.
    #[inline]
    pub fn normal_mapped(&self, tri: &Triangle, n: Vec3, n_g: Vec3, wo: Vec3, (u, v): (f32, f32), uv: Vec2) -> Vec3 {
        // As the GPU's normals buffer: a tangent row only after a normals
        // row, and only for a triangle with texture coordinates.
        if tri.normals.is_none() || tri.uv.is_none() {
            return n;
        }
        let (Some(tangents), Some(map)) = (
            tri.tangents,
            self.materials.get(tri.material as usize).and_then(|m| m.maps.normal),
        ) else {
            return n;
        };
        let Some((tex, xf)) = self.map_texture(Some(map.texture)) else {
            return n;
        };
        let rgb = tex.sample(xf.apply(uv));
        normal_map::perturb(n, n_g, wo, interpolate_tangent(&tangents, u, v), rgb, map.scale)
    }

    /// True when some triangle has tangents, normals, texture coordinates
    /// and a material whose normal map has a texture: what the kernels'
    /// normal-map code (and the tangent rows of the normals buffer) are
    /// needed for.
    pub fn uses_normal_maps(&self) -> bool {
        !self.textures.is_empty()
            && self.triangles.iter().any(|t| {
                t.tangents.is_some()
                    && t.normals.is_some()
                    && t.uv.is_some()
                    && self
                        .materials
                        .get(t.material as usize)
                        .and_then(Material::normal_map)
                        .is_some_and(|r| (r.texture as usize) < self.textures.len())
            })
    }

    /// The radiance material `m` emits at texture coordinates `uv` (its
    /// `emission` times its emission texture there, if it has one and `uv`
    /// is known).
    #[inline]
    pub fn emission_at(&self, m: u32, uv: Option<Vec2>) -> Vec3 {
        let Some(mat) = self.materials.get(m as usize) else {
            return Vec3::ZERO;
        };
        match (uv, self.map_texture(mat.maps.emission)) {
            (Some(uv), Some((t, xf))) if mat.emission != Vec3::ZERO => mat.emission * t.sample(xf.apply(uv)),
            _ => mat.emission,
        }
    }

    /// True when some triangle uses a material whose alpha is tested
    /// ([`Alpha::Mask`] or [`Alpha::Blend`]): what the renderers' alpha test
    /// is needed for (spheres are never alpha-tested).
    pub fn uses_alpha(&self) -> bool {
        self.materials.iter().any(|m| m.maps.alpha != Alpha::Opaque)
            && self.triangles.iter().any(|t| {
                self.materials
                    .get(t.material as usize)
                    .is_some_and(|m| m.maps.alpha != Alpha::Opaque)
            })
    }

    /// Material `m`'s coverage at texture coordinates `uv` (`None`: no
    /// coordinates): its alpha factor times its base-colour texture's
    /// alpha there, if it has one (`alpha_coverage` in
    /// `shaders/alpha.wgsl`).
    #[inline]
    pub fn alpha_coverage(&self, m: u32, uv: Option<Vec2>) -> f32 {
        let Some(mat) = self.materials.get(m as usize) else {
            return 1.0;
        };
        let factor = mat.maps.alpha.factor();
        match (uv, self.texture_of(m)) {
            (Some(uv), Some(t)) => factor * t.sample_alpha(mat.maps.base_transform.apply(uv)),
            _ => factor,
        }
    }

    /// Whether a ray from `origin` along `dir` meeting triangle `prim` of
    /// material `m` at coordinates `uv` hits it ([`Alpha::keeps`]).
    #[inline]
    pub fn alpha_keeps(&self, m: u32, uv: Option<Vec2>, origin: Vec3, dir: Vec3, prim: u32) -> bool {
        let Some(mat) = self.materials.get(m as usize) else {
            return true;
        };
        mat.maps.alpha == Alpha::Opaque
            || mat
                .maps
                .alpha
                .keeps(self.alpha_coverage(m, uv), || alpha_hash(origin, dir, prim))
    }

    /// The fraction of its emission a point of material `m` at `uv` sends
    /// to a next event ([`Alpha::visibility`]).
    #[inline]
    pub fn alpha_visibility(&self, m: u32, uv: Option<Vec2>) -> f32 {
        match self.materials.get(m as usize) {
            Some(mat) if mat.maps.alpha != Alpha::Opaque => mat.maps.alpha.visibility(self.alpha_coverage(m, uv)),
            _ => 1.0,
        }
    }

    /// The radiance material `m` emits (zero for most), before its
    /// emission texture ([`Scene::emission_at`]).
    #[inline]
    pub fn emission(&self, m: u32) -> Vec3 {
        self.materials.get(m as usize).map_or(Vec3::ZERO, |m| m.emission)
    }

    /// True when some material emits (whether or not a primitive uses it).
    pub fn has_emission(&self) -> bool {
        self.materials.iter().any(|m| m.emission != Vec3::ZERO)
    }

    /// Number of primitives. Primitive ids used by the k-d tree and both
    /// renderers are `0..triangles.len()` for triangles followed by
    /// `triangles.len()..` for spheres.
    pub fn primitive_count(&self) -> usize {
        self.triangles.len() + self.spheres.len()
    }

    /// Bounds of all geometry (lights excluded).
    pub fn bounds(&self) -> Aabb {
        let t = self.triangles.iter().fold(Aabb::EMPTY, |b, t| b.union(&t.bounds()));
        self.spheres.iter().fold(t, |b, s| {
            b.union(&Aabb::new(
                s.center - Vec3::splat(s.radius),
                s.center + Vec3::splat(s.radius),
            ))
        })
    }
}
