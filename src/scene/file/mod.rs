//! The TOML scene format (see `scenes/default.toml` for a commented example).
//!
//! Parsing happens in two layers so that every error can point at the exact
//! key: the fixed tables (`[camera]`, `[image]`, `[render]`) deserialize
//! straight from the document, while each material, light and object is
//! dispatched on its `type` by hand and then deserialized from its own
//! span-carrying sub-table. (serde's internally tagged enums buffer their
//! input and lose the position of every error inside a variant.) Unknown
//! keys are errors everywhere (`deny_unknown_fields`), so typos are caught.

use super::error::check_magnitude;
use super::obj::{quad_triangles, resolve};
use super::{
    AreaLight, Bsdf, Camera, Integrator, Light, LoadedScene, Material, ObjModel, ObjOptions, RenderSettings, Scene,
    SceneError, SourceLoc,
};
use super::{
    Channel, Encoding, MAX_MAGNITUDE, MaterialMaps, Sphere, Texture, TextureRef, Triangle, UpAxis, UvTransform, Wrap,
    scene_for_model,
};
use crate::math::Vec3;
use glam::{Mat3, Vec2};
use serde::Deserialize;
use serde::de::{self, DeserializeOwned, IgnoredAny, SeqAccess, Visitor};
use std::collections::HashMap;
use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};
use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// Largest accepted image width or height, a guard against typos such as
/// `width = 32000000`.
pub const MAX_IMAGE_SIDE: u32 = 16384;
/// Largest accepted `light_samples` (k² samples per shading point per area
/// light must stay a sane count).
pub const MAX_LIGHT_SAMPLES: u32 = 256;

/// Loads and validates a TOML scene file; meshes resolve relative to its
/// directory.
pub fn load_scene(path: &Path) -> Result<LoadedScene, SceneError> {
    let bytes = super::error::read_input(path, "scene file", super::MAX_SCENE_FILE_BYTES)?;
    let text = match String::from_utf8(bytes) {
        Ok(t) => t,
        Err(e) => {
            let valid = e.utf8_error().valid_up_to();
            let text = String::from_utf8_lossy(e.as_bytes());
            // The lossy text has the same prefix, so the offset maps to it.
            return Err(SceneError::new(
                SourceLoc::from_offset(path, &text, valid),
                "invalid UTF-8: a scene file must be UTF-8 text",
            ));
        }
    };
    super::error::reject_binary(path, text.as_bytes(), "TOML scene file")?;
    parse_scene_str(&text, path)
}

/// Loads either a `.toml` scene or a lone `.obj` model (framed by
/// [`scene_for_model`]), choosing by the file extension.
pub fn load_scene_or_model(path: &Path) -> Result<LoadedScene, SceneError> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("toml") => load_scene(path),
        Some(e) if super::MODEL_EXTENSIONS.contains(&e) => scene_for_model(path),
        _ => Err(SceneError::in_file(
            path,
            "unknown file type: expected a `.toml` scene or a model (`.obj`, `.ply`, `.stl`, `.off`, `.gltf`, `.glb`)",
        )),
    }
}

/// Parses scene text; `file` names it in errors and relative mesh paths
/// resolve against its directory.
pub fn parse_scene_str(text: &str, file: &Path) -> Result<LoadedScene, SceneError> {
    let cx = Cx { file, text };
    let root = DeTable::parse(text).map_err(|e| cx.toml_err(e))?;
    let top: RawTop = toml::from_str(text).map_err(|e| cx.value_err(e, root.get_ref()))?;
    let mut b = Builder {
        cx,
        root: &root,
        materials: Vec::new(),
        textures: Vec::new(),
        mesh_cache: HashMap::new(),
        mesh_materials: HashMap::new(),
        warnings: Vec::new(),
    };
    let camera = b.camera(&top.camera)?;
    let mut settings = b.settings(&top.image, &top.render)?;
    let environment = b.environment(&top.environment, top.render.background.is_some(), &mut settings)?;
    b.materials()?;
    let lights = b.lights()?;
    let (mut triangles, spheres) = b.objects()?;
    crate::scene::add_missing_tangents(&mut triangles, &b.materials);
    if lights.is_empty()
        && settings.background == Vec3::ZERO
        && environment.is_none()
        && b.materials.iter().all(|m| m.emission == Vec3::ZERO)
    {
        b.warnings.push(format!(
            "{}: the scene has no lights and a black background; the image will be black",
            file.display()
        ));
    }
    // Every material has its emission: the scene's own and the MTL `Ke`.
    if b.materials.iter().any(|m| m.emission != Vec3::ZERO) && settings.integrator == Integrator::Whitted {
        b.warnings.push(format!(
            "{}: materials with `emission` emit only with `integrator = \"path\"` (this scene is rendered \
             with whitted, where they do not shine)",
            file.display()
        ));
    }
    if environment.is_some() && settings.integrator == Integrator::Whitted {
        b.warnings.push(format!(
            "{}: the environment map lights the scene only with `integrator = \"path\"` (this scene is \
             rendered with whitted, which shows the map where rays leave the scene and lights surfaces by the \
             `[[lights]]` only)",
            file.display()
        ));
    }
    Ok(LoadedScene {
        scene: Scene {
            camera,
            settings,
            materials: b.materials,
            lights,
            triangles,
            spheres,
            textures: b.textures,
            environment,
        },
        warnings: b.warnings,
        ground_triangles: 0,
        framed_lights: false,
    })
}

mod environment;
mod fields;
mod xform;

use fields::*;
use xform::Xform;

// ---------------------------------------------------------------------------

type Node<'i> = Spanned<DeValue<'i>>;

/// The file being parsed, for turning spans into locations.
#[derive(Clone, Copy)]
struct Cx<'a> {
    file: &'a Path,
    text: &'a str,
}

impl Cx<'_> {
    fn loc(&self, span: &Range<usize>) -> SourceLoc {
        SourceLoc::from_offset(self.file, self.text, span.start)
    }

    fn err(&self, span: &Range<usize>, msg: impl Into<String>) -> SceneError {
        SceneError::new(self.loc(span), msg)
    }

    fn toml_err(&self, e: toml::de::Error) -> SceneError {
        let loc = match e.span() {
            Some(s) => self.loc(&s),
            None => SourceLoc::file(self.file),
        };
        let mut message = e.message().trim_end().to_owned();
        // toml says only "duplicate key", at the repeated key (or table
        // header): name it.
        if message == "duplicate key"
            && let Some(key) = e.span().and_then(|s| self.text.get(s))
        {
            message = format!("duplicate key `{}`: each key and table may appear once", key.trim());
        }
        SceneError::new(loc, message)
    }

    /// A deserialization error of a value somewhere in `table`, its message
    /// prefixed with the value's key path ("`image.width`: …"): a type's
    /// own message ("-4 is negative") does not know which key it is about.
    fn value_err(&self, e: toml::de::Error, table: &DeTable<'_>) -> SceneError {
        // An empty span (a missing top-level key reports the root's, 0..0)
        // points at no value.
        let path = e
            .span()
            .filter(|s| !s.is_empty())
            .and_then(|s| value_path(table, s.start));
        let mut err = self.toml_err(e);
        if let Some(path) = path {
            err.message = format!("`{path}`: {}", err.message);
        }
        err
    }
}

/// The key path (`image.width`, `camera.eye`) of the key, or of the
/// innermost value that is not a table, whose span in `t` contains byte
/// `offset`; `None` when the offset is in neither (a table header, a
/// missing key). Tables are searched whatever their own span (a `[table]`'s
/// span need not cover its keys).
fn value_path(t: &DeTable<'_>, offset: usize) -> Option<String> {
    t.iter().find_map(|(k, v)| {
        let key = k.get_ref();
        // An unknown key is reported at the key itself.
        if k.span().contains(&offset) && !v.get_ref().is_table() {
            return Some(key.to_string());
        }
        match v.get_ref() {
            DeValue::Table(inner) => value_path(inner, offset).map(|p| format!("{key}.{p}")),
            DeValue::Array(a) if a.iter().any(|e| e.get_ref().is_table()) => {
                a.iter().enumerate().find_map(|(i, e)| match e.get_ref() {
                    DeValue::Table(inner) => value_path(inner, offset).map(|p| format!("{key}[{i}].{p}")),
                    _ => None,
                })
            }
            _ => v.span().contains(&offset).then(|| key.to_string()),
        }
    })
}

/// Span of the value at `key` in table `node`, else of `node` itself.
fn field_span(node: &Node<'_>, key: &str) -> Range<usize> {
    match node.get_ref() {
        DeValue::Table(t) => t.get(key).map_or_else(|| node.span(), |v| v.span()),
        _ => node.span(),
    }
}

fn check_unit(cx: &Cx, node: &Node<'_>, key: &str, c: Vec3) -> Result<Vec3, SceneError> {
    if c.min_element() < 0.0 || c.max_element() > 1.0 {
        return Err(cx.err(
            &field_span(node, key),
            format!("`{key}` components must be between 0 and 1 (got {c})"),
        ));
    }
    Ok(c)
}

fn check_nonneg(cx: &Cx, node: &Node<'_>, key: &str, c: Vec3) -> Result<Vec3, SceneError> {
    if c.min_element() < 0.0 {
        return Err(cx.err(
            &field_span(node, key),
            format!("`{key}` must not be negative (got {c})"),
        ));
    }
    Ok(c)
}

/// A material's `roughness` (absent: 0, the smooth BSDF): a number in
/// [0, 1], GGX α = roughness².
fn check_roughness(cx: &Cx, node: &Node, r: Option<Num>) -> Result<f32, SceneError> {
    let Some(r) = r else { return Ok(0.0) };
    if !(0.0..=1.0).contains(&r.0) {
        return Err(cx.err(
            &field_span(node, "roughness"),
            format!("`roughness` must be in [0, 1] (got {})", r.0),
        ));
    }
    Ok(r.0)
}

struct Builder<'a, 'i> {
    cx: Cx<'a>,
    root: &'a Spanned<DeTable<'i>>,
    materials: Vec<Material>,
    /// The mesh files' textures (referenced by [`Material::texture`]).
    textures: Vec<Texture>,
    /// Parsed OBJ files by (path, smooth, read MTL), so a mesh placed many
    /// times is read once.
    mesh_cache: HashMap<(PathBuf, bool, bool), ObjModel>,
    /// Scene material indices of each OBJ file's MTL materials.
    mesh_materials: HashMap<PathBuf, Vec<u32>>,
    warnings: Vec<String>,
}

impl<'a, 'i> Builder<'a, 'i> {
    fn top(&self, key: &str) -> Option<&'a Node<'i>> {
        let root: &'a Spanned<DeTable<'i>> = self.root;
        root.get_ref().get(key)
    }

    /// Span of `table.key` in the document, else of `table`, else the start.
    fn span2(&self, table: &str, key: &str) -> Range<usize> {
        self.top(table).map_or(0..0, |t| field_span(t, key))
    }

    fn camera(&self, raw: &RawCamera) -> Result<Camera, SceneError> {
        let cx = self.cx;
        let vfov_deg = raw.fov.map_or(40.0, |n| n.0);
        if !(vfov_deg > 0.0 && vfov_deg < 180.0) {
            return Err(cx.err(
                &self.span2("camera", "fov"),
                format!("camera `fov` must be between 0 and 180 degrees, exclusive (got {vfov_deg})"),
            ));
        }
        let (eye, look_at) = (raw.eye.0, raw.look_at.0);
        let forward = look_at - eye;
        if forward.length() <= 1e-6 * eye.abs().max(look_at.abs()).max_element().max(1e-30) {
            return Err(cx.err(
                &self.span2("camera", "look_at"),
                "camera `look_at` equals `eye`: there is no view direction",
            ));
        }
        let up = raw.up.map_or(Vec3::Y, |u| u.0);
        let f = forward.normalize();
        if up.length() == 0.0 || f.cross(up.normalize()).length() < 1e-4 {
            let (span, what) = match raw.up {
                Some(_) => (self.span2("camera", "up"), "camera `up`"),
                None => (self.span2("camera", "look_at"), "the default camera `up` (+y)"),
            };
            return Err(cx.err(&span, format!("{what} is zero or parallel to the view direction")));
        }
        Ok(Camera {
            eye,
            look_at,
            up,
            vfov_deg,
        })
    }

    fn settings(&self, image: &RawImage, render: &RawRender) -> Result<RenderSettings, SceneError> {
        let cx = self.cx;
        let d = RenderSettings::default();
        let ranged = |table: &str, key: &str, v: Option<Count>, default: u32, max: u32| -> Result<u32, SceneError> {
            let v = v.map_or(default, |c| c.0);
            if v == 0 || v > max {
                let range = if max == u32::MAX {
                    "at least 1".to_owned()
                } else {
                    format!("between 1 and {max}")
                };
                return Err(cx.err(&self.span2(table, key), format!("`{key}` must be {range} (got {v})")));
            }
            Ok(v)
        };
        let background = render.background.map_or(d.background, |c| c.0);
        if background.min_element() < 0.0 {
            return Err(cx.err(
                &self.span2("render", "background"),
                format!("`background` must not be negative (got {background})"),
            ));
        }
        Ok(RenderSettings {
            width: ranged("image", "width", image.width, d.width, MAX_IMAGE_SIDE)?,
            height: ranged("image", "height", image.height, d.height, MAX_IMAGE_SIDE)?,
            spp: ranged("image", "spp", image.spp, d.spp, u32::MAX)?,
            max_depth: ranged("image", "max_depth", image.max_depth, d.max_depth, u32::MAX)?,
            seed: image.seed.map_or(d.seed, |c| c.0),
            light_samples: ranged(
                "render",
                "light_samples",
                render.light_samples,
                d.light_samples,
                MAX_LIGHT_SAMPLES,
            )?,
            shadows_through_glass: render.shadows_through_glass.unwrap_or(d.shadows_through_glass),
            background,
            integrator: match &render.integrator {
                None => d.integrator,
                Some(name) => *Integrator::ALL
                    .iter()
                    .find(|i| i.name() == name.get_ref())
                    .ok_or_else(|| {
                        cx.err(
                            &self.span2("render", "integrator"),
                            format!("unknown integrator `{}` (expected path or whitted)", name.get_ref()),
                        )
                    })?,
            },
            sample_clamp: None,
        })
    }

    /// The `type` of a material, light or object table, checked against `kinds`.
    fn kind<'n>(&self, node: &'n Node<'i>, what: &str, kinds: &[&str]) -> Result<&'n str, SceneError> {
        let cx = self.cx;
        let expected = kinds.join(", ");
        let DeValue::Table(t) = node.get_ref() else {
            return Err(cx.err(&node.span(), format!("each {what} must be a table")));
        };
        let Some(ty) = t.get("type") else {
            return Err(cx.err(
                &node.span(),
                format!("{what} has no `type` (expected one of: {expected})"),
            ));
        };
        match ty.get_ref().as_str() {
            Some(k) if kinds.contains(&k) => Ok(k),
            Some(k) => Err(cx.err(
                &ty.span(),
                format!("unknown {what} type `{k}` (expected one of: {expected})"),
            )),
            None => Err(cx.err(&ty.span(), format!("{what} `type` must be a string"))),
        }
    }

    /// Deserializes a material/light/object table without its `type` key;
    /// `what` ("sphere", "material `red`") prefixes error messages.
    fn fields<T: DeserializeOwned>(&self, node: &Node<'i>, what: &str) -> Result<T, SceneError> {
        let DeValue::Table(t) = node.get_ref() else {
            return Err(self.cx.err(&node.span(), "expected a table"));
        };
        let mut t = t.clone();
        t.remove("type");
        T::deserialize(toml::de::Deserializer::from(Spanned::new(node.span(), t.clone()))).map_err(|e| {
            let mut e = self.cx.value_err(e, &t);
            e.message = format!("{what}: {}", e.message);
            e
        })
    }

    /// The elements of a top-level array of tables (`[[lights]]`, `[[objects]]`).
    fn array(&self, key: &str) -> Result<Vec<Node<'i>>, SceneError> {
        match self.top(key) {
            None => Ok(Vec::new()),
            Some(n) => match n.get_ref().as_array() {
                Some(a) => Ok(a.iter().cloned().collect()),
                None => Err(self.cx.err(
                    &n.span(),
                    format!("`{key}` must be an array of tables (write `[[{key}]]` sections)"),
                )),
            },
        }
    }

    fn materials(&mut self) -> Result<(), SceneError> {
        let cx = self.cx;
        let Some(node) = self.top("materials") else {
            return Ok(());
        };
        let Some(table) = node.get_ref().as_table() else {
            return Err(cx.err(
                &node.span(),
                "`materials` must be a table of named materials (write `[materials.NAME]` sections)",
            ));
        };
        let kinds = ["diffuse", "glossy", "metal", "mirror", "glass", "pbr"];
        for (name, m) in table.iter() {
            let what = format!("material `{}`", name.get_ref());
            let emission;
            let keys;
            let bsdf = match self.kind(m, "material", &kinds)? {
                "diffuse" => {
                    let f: DiffuseFields = self.fields(m, &what)?;
                    emission = f.emission;
                    keys = TextureKeys {
                        normal_map: f.normal_map,
                        ..TextureKeys::colour(f.texture, f.emission_texture)
                    };
                    Bsdf::Diffuse {
                        albedo: check_unit(&cx, m, "albedo", f.albedo.0)?,
                    }
                }
                "glossy" => {
                    let f: GlossyFields = self.fields(m, &what)?;
                    emission = f.emission;
                    keys = TextureKeys {
                        normal_map: f.normal_map,
                        ..TextureKeys::colour(f.texture, f.emission_texture)
                    };
                    if f.exponent.0 < 0.0 {
                        return Err(cx.err(
                            &field_span(m, "exponent"),
                            format!("`exponent` must not be negative (got {})", f.exponent.0),
                        ));
                    }
                    let (albedo, specular) = (
                        check_unit(&cx, m, "albedo", f.albedo.0)?,
                        check_unit(&cx, m, "specular", f.specular.0)?,
                    );
                    // The diffuse and Blinn-Phong lobes each reflect up to
                    // their weight: past 1 together, the surface reflects
                    // more light than it receives. Kept as written (the
                    // original scenes use such values with whitted), said,
                    // and scaled down by the path integrator
                    // (`cpu::bsdf::plausible`).
                    if (albedo + specular).max_element() > 1.0 {
                        let loc = cx.loc(&field_span(m, "specular"));
                        self.warnings.push(format!(
                            "{loc}: material `{}`: albedo + specular exceeds 1 ({}), so it reflects more light \
                             than it receives (the path integrator divides both by the largest sum; whitted keeps \
                             them); keep the sum at most 1 for a physically plausible material",
                            name.get_ref(),
                            albedo + specular
                        ));
                    }
                    Bsdf::Glossy {
                        albedo,
                        specular,
                        exponent: f.exponent.0,
                    }
                }
                k @ ("metal" | "mirror") => {
                    let f: MetalFields = self.fields(m, &what)?;
                    emission = f.emission;
                    keys = TextureKeys {
                        normal_map: f.normal_map,
                        ..TextureKeys::colour(f.texture, f.emission_texture)
                    };
                    Bsdf::Metal {
                        reflectance: check_unit(&cx, m, "reflectance", f.reflectance.0)?,
                        fresnel: k == "metal",
                        roughness: check_roughness(&cx, m, f.roughness)?,
                    }
                }
                "pbr" => {
                    let f: PbrFields = self.fields(m, &what)?;
                    emission = f.emission;
                    keys = TextureKeys {
                        texture: f.texture,
                        emission_texture: f.emission_texture,
                        roughness_texture: f.roughness_texture,
                        metallic_texture: f.metallic_texture,
                        normal_map: f.normal_map,
                    };
                    if !(0.0..=1.0).contains(&f.metallic.0) {
                        return Err(cx.err(
                            &field_span(m, "metallic"),
                            format!("`metallic` must be in [0, 1] (got {})", f.metallic.0),
                        ));
                    }
                    let ior = f.ior.map_or(1.5, |n| n.0);
                    if ior < 1.0 {
                        return Err(cx.err(
                            &field_span(m, "ior"),
                            format!("pbr `ior` must be at least 1 (got {ior})"),
                        ));
                    }
                    let transmission = f.transmission.map_or(0.0, |t| t.0);
                    if !(0.0..=1.0).contains(&transmission) {
                        return Err(cx.err(
                            &field_span(m, "transmission"),
                            format!("`transmission` must be in [0, 1] (got {transmission})"),
                        ));
                    }
                    Bsdf::Pbr {
                        base_color: check_unit(&cx, m, "base_color", f.base_color.0)?,
                        metallic: f.metallic.0,
                        roughness: check_roughness(&cx, m, Some(f.roughness))?,
                        ior,
                        transmission,
                        thin_walled: f.thin_walled.unwrap_or(true),
                    }
                }
                _ => {
                    let f: GlassFields = self.fields(m, &what)?;
                    emission = f.emission;
                    keys = TextureKeys {
                        normal_map: f.normal_map,
                        ..TextureKeys::colour(f.texture, f.emission_texture)
                    };
                    if f.ior.0 <= 0.0 {
                        return Err(cx.err(
                            &field_span(m, "ior"),
                            format!("glass `ior` must be positive (got {})", f.ior.0),
                        ));
                    }
                    Bsdf::Glass {
                        ior: f.ior.0,
                        tint: check_unit(&cx, m, "tint", f.tint.map_or(Vec3::ONE, |t| t.0))?,
                        roughness: check_roughness(&cx, m, f.roughness)?,
                    }
                }
            };
            // An emission texture multiplies `emission`: without one, the
            // image itself is the radiance (as a base-colour texture shows
            // its own colours on a white base).
            let unset = if keys.emission_texture.is_some() {
                Vec3::ONE
            } else {
                Vec3::ZERO
            };
            let emission = check_nonneg(&cx, m, "emission", emission.map_or(unset, |e| e.0))?;
            let material = self.material_textures(m, keys, Material::new(name.get_ref().to_string(), bsdf))?;
            self.materials.push(material.emitting(emission));
        }
        Ok(())
    }

    /// `material` with the images its texture keys name, decoded (each
    /// file once per encoding). An image that is missing or cannot be
    /// decoded is an error at its key: the scene's author wrote the path,
    /// so a typo must not render the untextured colour with exit status 0.
    fn material_textures(
        &mut self,
        m: &Node<'i>,
        keys: TextureKeys,
        material: Material,
    ) -> Result<Material, SceneError> {
        let mut colour = |key: &str, path: &Option<String>| -> Result<Option<u32>, SceneError> {
            let Some(path) = path else { return Ok(None) };
            let t = self.texture_file(m, key, path, Encoding::Srgb)?;
            Ok(Some(self.push_texture(t)))
        };
        let texture = colour("texture", &keys.texture)?;
        let emission = colour("emission_texture", &keys.emission_texture)?;
        let rough = match &keys.roughness_texture {
            Some(p) => Some(self.texture_file(m, "roughness_texture", p, Encoding::Linear)?),
            None => None,
        };
        let metal = match &keys.metallic_texture {
            Some(p) => Some(self.texture_file(m, "metallic_texture", p, Encoding::Linear)?),
            None => None,
        };
        let metal_rough = if rough.is_some() || metal.is_some() {
            let (packed, notes) = Texture::metal_rough_from_scalars(
                rough.as_ref().map(|t| (t, Channel::Luminance)),
                metal.as_ref().map(|t| (t, Channel::Luminance)),
            );
            let loc = self.cx.loc(&field_span(m, "roughness_texture"));
            self.warnings.extend(notes.into_iter().map(|n| format!("{loc}: {n}")));
            Some(self.push_texture(packed))
        } else {
            None
        };
        let normal = match &keys.normal_map {
            Some(p) => {
                let t = self.texture_file(m, "normal_map", p, Encoding::Normal)?;
                Some(self.push_texture(t))
            }
            None => None,
        };
        let r = |texture| TextureRef {
            texture,
            transform: UvTransform::IDENTITY,
        };
        Ok(Material {
            texture,
            maps: MaterialMaps {
                metal_rough: metal_rough.map(r),
                emission: emission.map(r),
                normal: normal
                    .map(|t| crate::scene::NormalMap {
                        texture: r(t),
                        scale: 1.0,
                    })
                    .or(material.maps.normal),
                ..material.maps
            },
            ..material
        })
    }

    /// Decodes the image `path` (relative to the scene file) named by
    /// material key `key`, or an error at that key.
    fn texture_file(&mut self, m: &Node<'i>, key: &str, path: &str, encoding: Encoding) -> Result<Texture, SceneError> {
        let cx = self.cx;
        let file = resolve(cx.file, path);
        let (texture, notes) = Texture::load_encoded(&file, [Wrap::Repeat; 2], encoding).map_err(|e| {
            cx.err(
                &field_span(m, key),
                format!("`{key}` image `{path}` ({}): {e}", file.display()),
            )
        })?;
        let loc = cx.loc(&field_span(m, key));
        self.warnings
            .extend(notes.into_iter().map(|n| format!("{loc}: `{path}`: {n}")));
        Ok(texture)
    }

    /// Adds `t` to the scene's textures, or finds the same texture already
    /// there (one image named by several materials is stored once).
    fn push_texture(&mut self, t: Texture) -> u32 {
        if let Some(i) = self.textures.iter().position(|x| *x == t) {
            return i as u32;
        }
        self.textures.push(t);
        (self.textures.len() - 1) as u32
    }

    fn lights(&self) -> Result<Vec<Light>, SceneError> {
        let cx = self.cx;
        let mut lights = Vec::new();
        for l in self.array("lights")? {
            lights.push(match self.kind(&l, "light", &["point", "area"])? {
                "point" => {
                    let f: PointFields = self.fields(&l, "point light")?;
                    Light::Point {
                        position: f.position.0,
                        intensity: check_nonneg(&cx, &l, "intensity", f.intensity.0)?,
                    }
                }
                _ => {
                    let f: AreaFields = self.fields(&l, "area light")?;
                    if f.edge_u.0.cross(f.edge_v.0) == Vec3::ZERO {
                        return Err(cx.err(
                            &field_span(&l, "edge_v"),
                            "area light `edge_u` and `edge_v` are zero or parallel: the light has no area",
                        ));
                    }
                    Light::Area(AreaLight {
                        corner: f.corner.0,
                        edge_u: f.edge_u.0,
                        edge_v: f.edge_v.0,
                        radiance: check_nonneg(&cx, &l, "radiance", f.radiance.0)?,
                    })
                }
            });
        }
        Ok(lights)
    }

    /// Index of the material an object names (or the default material when it
    /// names none: a user material called `default`, else
    /// [`Material::default_grey`]).
    fn material_ref(&mut self, node: &Node<'i>, name: Option<&str>) -> Result<u32, SceneError> {
        let lookup = name.unwrap_or("default");
        if let Some(i) = self.materials.iter().position(|m| m.name == lookup) {
            return Ok(i as u32);
        }
        let Some(name) = name else {
            self.materials.push(Material::default_grey());
            return Ok((self.materials.len() - 1) as u32);
        };
        let defined = if self.materials.is_empty() {
            "no materials are defined".to_owned()
        } else {
            let mut names: Vec<&str> = self.materials.iter().map(|m| m.name.as_str()).collect();
            names.sort_unstable();
            format!("defined: {}", names.join(", "))
        };
        Err(self.cx.err(
            &field_span(node, "material"),
            format!("unknown material `{name}` ({defined})"),
        ))
    }

    fn objects(&mut self) -> Result<(Vec<Triangle>, Vec<Sphere>), SceneError> {
        let cx = self.cx;
        let mut triangles = Vec::new();
        let mut spheres = Vec::new();
        for o in self.array("objects")? {
            match self.kind(&o, "object", &["sphere", "mesh", "quad", "triangle"])? {
                "sphere" => {
                    let f: SphereFields = self.fields(&o, "sphere")?;
                    if f.radius.0 <= 0.0 {
                        return Err(cx.err(
                            &field_span(&o, "radius"),
                            format!("sphere `radius` must be positive (got {})", f.radius.0),
                        ));
                    }
                    let material = self.material_ref(&o, f.material.as_deref())?;
                    self.warn_no_texcoords(&o, material, "spheres");
                    spheres.push(Sphere {
                        center: f.center.0,
                        radius: f.radius.0,
                        material,
                    });
                }
                "quad" => {
                    let f: QuadFields = self.fields(&o, "quad")?;
                    if f.edge_u.0.cross(f.edge_v.0) == Vec3::ZERO {
                        return Err(cx.err(
                            &field_span(&o, "edge_v"),
                            "quad `edge_u` and `edge_v` are zero or parallel: the quad has no area",
                        ));
                    }
                    let material = self.material_ref(&o, f.material.as_deref())?;
                    let mut quad = quad_triangles(f.corner.0, f.edge_u.0, f.edge_v.0, material);
                    if self.textured(material) {
                        // The image lies on the quad as a picture would:
                        // its bottom-left corner at `corner`, its bottom
                        // edge along `edge_u`, its left edge along `edge_v`
                        // (texture coordinates have v down, top row 0).
                        let [a, b, c, d] = [[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]].map(Vec2::from);
                        quad[0].uv = Some([a, b, c]);
                        quad[1].uv = Some([a, c, d]);
                    }
                    triangles.extend(quad);
                }
                "triangle" => {
                    let f: TriangleFields = self.fields(&o, "triangle")?;
                    let v = f.vertices.map(|p| p.0);
                    if (v[1] - v[0]).cross(v[2] - v[0]) == Vec3::ZERO {
                        return Err(cx.err(
                            &field_span(&o, "vertices"),
                            "triangle `vertices` are collinear: the triangle has no area",
                        ));
                    }
                    let material = self.material_ref(&o, f.material.as_deref())?;
                    self.warn_no_texcoords(&o, material, "triangle objects");
                    triangles.push(Triangle {
                        v,
                        normals: None,
                        uv: None,
                        tangents: None,
                        material,
                    });
                }
                _ => self.mesh(&o, &mut triangles)?,
            }
        }
        Ok((triangles, spheres))
    }

    /// Whether material `m` has a texture of any slot.
    fn textured(&self, m: u32) -> bool {
        self.materials.get(m as usize).is_some_and(|m| {
            m.texture.is_some() || m.maps.metal_rough.is_some() || m.maps.emission.is_some() || m.maps.normal.is_some()
        })
    }

    /// Warns that a textured material on an object without texture
    /// coordinates (`what`) shows its factors only.
    fn warn_no_texcoords(&mut self, o: &Node<'i>, m: u32, what: &str) {
        if self.textured(m) {
            let loc = self.cx.loc(&field_span(o, "material"));
            self.warnings.push(format!(
                "{loc}: material `{}` has textures, but {what} have no texture coordinates: its constant \
                 values are used (textures apply to quads and to meshes with texture coordinates)",
                self.materials[m as usize].name
            ));
        }
    }

    fn mesh(&mut self, o: &Node<'i>, out: &mut Vec<Triangle>) -> Result<(), SceneError> {
        let cx = self.cx;
        let f: MeshFields = self.fields(o, "mesh")?;
        let xform = self.transform(o, &f)?;
        let up: UpAxis = match &f.up {
            Some(u) => u
                .parse()
                .map_err(|e: String| cx.err(&field_span(o, "up"), format!("mesh `up`: {e}")))?,
            None => UpAxis::PosY,
        };
        let override_material = match &f.material {
            Some(name) => Some(self.material_ref(o, Some(name))?),
            None => None,
        };
        let opts = ObjOptions {
            smooth: f.smooth.unwrap_or(true),
            materials: override_material.is_none(),
        };
        let path = resolve(cx.file, &f.path);
        let problem = match std::fs::metadata(&path) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Some("not found"),
            Err(_) => Some("cannot be read"),
            Ok(m) if m.is_dir() => Some("is a directory"),
            Ok(m) if !m.is_file() => Some("is not a regular file"),
            Ok(_) => None,
        };
        if let Some(problem) = problem {
            return Err(cx.err(
                &field_span(o, "path"),
                format!("mesh file `{}` {problem} (looked for {})", f.path, path.display()),
            ));
        }
        let key = (path.clone(), opts.smooth, opts.materials);
        if !self.mesh_cache.contains_key(&key) {
            let model = super::load_mesh(&path, &opts)?;
            self.warnings.extend(model.warnings.iter().cloned());
            self.mesh_cache.insert(key.clone(), model);
        }
        let model = &self.mesh_cache[&key];
        let remap: Vec<u32> = match override_material {
            Some(m) => vec![m],
            None => {
                if !self.mesh_materials.contains_key(&path) {
                    let stem = Path::new(&f.path)
                        .file_stem()
                        .map_or_else(|| f.path.clone(), |s| s.to_string_lossy().into_owned());
                    let mut ids = Vec::new();
                    let texture_base = self.textures.len() as u32;
                    self.textures.extend(model.textures.iter().cloned());
                    for m in &model.materials {
                        self.materials.push(Material {
                            name: format!("{stem}/{}", m.name),
                            ..m.clone().with_textures_from(texture_base)
                        });
                        ids.push((self.materials.len() - 1) as u32);
                    }
                    self.mesh_materials.insert(path.clone(), ids);
                }
                self.mesh_materials[&path].clone()
            }
        };
        let start = out.len();
        out.extend(
            self.mesh_cache[&key]
                .triangles
                .iter()
                .map(|t| xform.apply(&up.turn(t), remap[t.material as usize])),
        );
        if let Some(m) = override_material
            && out[start..].iter().any(|t| t.uv.is_none())
        {
            self.warn_no_texcoords(o, m, &format!("some faces of `{}`", f.path));
        }
        if out[start..].iter().any(|t| {
            !t.v.iter()
                .all(|p| p.is_finite() && p.abs().max_element() <= MAX_MAGNITUDE)
        }) {
            return Err(cx.err(
                &field_span(o, "scale"),
                format!(
                    "mesh `{}` has coordinates beyond {MAX_MAGNITUDE:e} (or non-finite) after its transform",
                    f.path
                ),
            ));
        }
        Ok(())
    }

    fn transform(&self, o: &Node<'i>, f: &MeshFields) -> Result<Xform, SceneError> {
        let scale = f.scale.map_or(Vec3::ONE, |s| s.0);
        if scale.abs().min_element() == 0.0 {
            return Err(self.cx.err(
                &field_span(o, "scale"),
                format!("mesh `scale` components must be nonzero (got {scale})"),
            ));
        }
        let r = f.rotate.map_or(Vec3::ZERO, |r| r.0);
        let linear = Mat3::from_rotation_z(r.z.to_radians())
            * Mat3::from_rotation_y(r.y.to_radians())
            * Mat3::from_rotation_x(r.x.to_radians())
            * Mat3::from_diagonal(scale);
        Ok(Xform::new(linear, f.translate.map_or(Vec3::ZERO, |t| t.0)))
    }
}
