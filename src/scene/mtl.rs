//! Wavefront MTL material libraries: the statements kdray reads, their
//! checks and warnings, and the mapping onto kdray's materials
//! ([`mtl_material`]), plus the textures each material names: `map_Kd`
//! and the PBR extension's `map_Pr`, `map_Pm` and `map_Ke` (the extension
//! of Exocortex / tinyobjloader that Blender and other exporters write,
//! with the scalars `Pr` roughness and `Pm` metallic).

use super::error::parse_number;
use super::{Bsdf, Channel, SceneError, Wrap};
use crate::math::Vec3;
use std::path::{Path, PathBuf};

/// The MTL statements we read for one material.
#[derive(Clone, Copy, Debug, Default)]
struct MtlRaw {
    kd: Option<Vec3>,
    ke: Option<Vec3>,
    ks: Option<Vec3>,
    tf: Option<Vec3>,
    ns: Option<f32>,
    ni: Option<f32>,
    d: Option<f32>,
    illum: Option<u32>,
    /// The PBR extension's roughness and metallic (`Pr`, `Pm`).
    pr: Option<f32>,
    pm: Option<f32>,
    /// Whether `map_Pr` or `map_Pm` names an image (they make the
    /// material PBR like the scalars do).
    pbr_maps: bool,
    /// Whether `map_Kd` names an image (a white base without `Kd`).
    kd_map: bool,
}

/// One material of an MTL file.
#[derive(Clone, Debug, PartialEq)]
pub struct MtlMaterial {
    /// The `newmtl` name.
    pub name: String,
    /// The mapped BSDF ([`mtl_material`]).
    pub bsdf: Bsdf,
    /// Emitted radiance (`Ke`; zero when absent).
    pub emission: Vec3,
    /// The `map_Kd` image, if any (not read yet: the OBJ reader loads the
    /// textures its faces use).
    pub texture: Option<MtlTexture>,
    /// The other texture statements (not read yet either).
    pub maps: MtlMaps,
}

/// A material's texture statements besides `map_Kd`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MtlMaps {
    /// `map_Pr`: scalar roughness (linear), multiplies `Pr`.
    pub roughness: Option<MtlTexture>,
    /// `map_Pm`: scalar metallic (linear), multiplies `Pm`.
    pub metallic: Option<MtlTexture>,
    /// `map_Ke`: emission colour (sRGB), multiplies `Ke`.
    pub emission: Option<MtlTexture>,
    /// `norm`: a tangent-space normal map (linear RGB, as glTF's
    /// `normalTexture` with scale 1; tangents by MikkTSpace). `map_Bump` and
    /// `bump` are not read as normal maps: most exporters write height maps
    /// there, which kdray does not render (warned).
    pub normal: Option<MtlTexture>,
}

/// A `map_Kd` statement: the image (relative to the MTL file's directory,
/// already joined) and its wrap mode (`-clamp on`: [`Wrap::Clamp`]).
#[derive(Clone, Debug, PartialEq)]
pub struct MtlTexture {
    pub path: PathBuf,
    pub wrap: Wrap,
    /// `-imfchan`: the channel a scalar map (`map_Pr`, `map_Pm`) reads;
    /// colour maps ignore it.
    pub channel: Channel,
    /// The statement's line in the MTL file, for messages.
    pub line: usize,
}

/// The materials read from one MTL file, plus its warnings.
pub type MtlLibrary = (Vec<MtlMaterial>, Vec<String>);

/// `map_Kd` options and how many arguments each takes (the MTL spec;
/// `-o`, `-s`, `-t` take one to three numbers).
const MAP_OPTIONS: [(&str, usize); 12] = [
    ("-blendu", 1),
    ("-blendv", 1),
    ("-boost", 1),
    ("-mm", 2),
    ("-o", 3),
    ("-s", 3),
    ("-t", 3),
    ("-texres", 1),
    ("-clamp", 1),
    ("-bm", 1),
    ("-imfchan", 1),
    ("-cc", 1),
];

/// Parses the arguments of a texture statement: options, then the file
/// name (which may contain spaces). Returns the name, the wrap mode, the
/// `-imfchan` channel (`r`, `g`, `b`, `l`; `m` and `z` are not colour
/// channels and are ignored with the other options) and the options that
/// were ignored.
fn map_args<'a>(args: &[&'a str]) -> (String, Wrap, Channel, Vec<&'a str>) {
    let mut wrap = Wrap::Repeat;
    let mut channel = Channel::default();
    let mut ignored = Vec::new();
    let mut i = 0;
    while i < args.len() {
        let Some(&(opt, arity)) = MAP_OPTIONS.iter().find(|(o, _)| *o == args[i]) else {
            break;
        };
        i += 1;
        if opt == "-clamp" {
            if args.get(i) == Some(&"on") {
                wrap = Wrap::Clamp;
            }
            i += 1;
            continue;
        }
        if opt == "-imfchan" {
            let known = match args.get(i) {
                Some(&"r") => Some(Channel::R),
                Some(&"g") => Some(Channel::G),
                Some(&"b") => Some(Channel::B),
                Some(&"l") => Some(Channel::Luminance),
                _ => None,
            };
            if let Some(c) = known {
                channel = c;
                i += 1;
                continue;
            }
        }
        ignored.push(opt);
        // `-o`, `-s`, `-t`: one to three numbers; the others a fixed count.
        i += match opt {
            "-o" | "-s" | "-t" => args[i..]
                .iter()
                .take(3)
                .take_while(|a| a.parse::<f32>().is_ok())
                .count(),
            _ => arity,
        };
    }
    (args[i.min(args.len())..].join(" "), wrap, channel, ignored)
}

/// Parses MTL text into named materials (mapped by [`mtl_material`]) plus
/// warnings. Syntax errors (a non-numeric `Kd`, a property before `newmtl`)
/// are errors naming the MTL file and line. `file` only names the text in
/// messages; nothing is read.
pub fn parse_mtl_str(text: &str, file: &Path) -> Result<MtlLibrary, SceneError> {
    let err = |line: usize, msg: String| SceneError::at_line(file, line, msg);
    let mut out: Vec<(String, MtlRaw, Option<MtlTexture>, MtlMaps)> = Vec::new();
    let mut warnings = Vec::new();
    let mut warned_texture = false;
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let content = raw.split('#').next().unwrap_or("");
        let mut words = content.split_whitespace();
        let Some(key) = words.next() else { continue };
        if key == "newmtl" {
            let name = content.trim_start()["newmtl".len()..].trim();
            if name.is_empty() {
                return Err(err(line, "`newmtl` needs a material name".into()));
            }
            out.push((name.to_owned(), MtlRaw::default(), None, MtlMaps::default()));
            continue;
        }
        if matches!(key, "map_Kd" | "map_Pr" | "map_Pm" | "map_Ke" | "norm") {
            let Some((name, raw, texture, maps)) = out.last_mut() else {
                return Err(err(line, format!("`{key}` before any `newmtl`")));
            };
            let args: Vec<&str> = words.collect();
            let (image, wrap, channel, ignored) = map_args(&args);
            if image.is_empty() {
                return Err(err(line, format!("`{key}` needs an image file name")));
            }
            if !ignored.is_empty() {
                warnings.push(format!(
                    "{}:{line}: `{key}` option(s) {} of material `{name}` are not supported; ignored",
                    file.display(),
                    ignored.join(", ")
                ));
            }
            let t = Some(MtlTexture {
                path: file.parent().unwrap_or(Path::new("")).join(&image),
                wrap,
                channel,
                line,
            });
            match key {
                "map_Kd" => {
                    raw.kd_map = true;
                    *texture = t;
                }
                "map_Pr" => {
                    raw.pbr_maps = true;
                    maps.roughness = t;
                }
                "map_Pm" => {
                    raw.pbr_maps = true;
                    maps.metallic = t;
                }
                "norm" => maps.normal = t,
                _ => maps.emission = t,
            }
            continue;
        }
        if key.starts_with("map_") || matches!(key, "bump" | "disp" | "decal" | "refl") {
            // Other texture maps are not rendered: say so once per file,
            // naming what replaces them, whether or not the image exists.
            if !warned_texture {
                warned_texture = true;
                let image = content.split_whitespace().last().unwrap_or("");
                let image_path = file.parent().unwrap_or(Path::new("")).join(image);
                let missing = if image_path.is_file() {
                    ""
                } else {
                    " (and the file is missing)"
                };
                warnings.push(format!(
                    "{}:{line}: texture maps other than `map_Kd`, `map_Pr`, `map_Pm`, `map_Ke` and `norm` (a \
                     tangent-space normal map; `map_Bump` and `bump` are read as height maps, which kdray does not \
                     render), such as `{key} {image}`{missing}, are not supported; materials use their constant \
                     values (Ks, Ns, d) instead",
                    file.display()
                ));
            }
            continue;
        }
        if !matches!(
            key,
            "Kd" | "Ks" | "Tf" | "Ke" | "Ns" | "Ni" | "d" | "Tr" | "illum" | "Pr" | "Pm"
        ) {
            continue; // Ka, …: not used by the renderer
        }
        let Some((_, m, _, _)) = out.last_mut() else {
            return Err(err(line, format!("`{key}` before any `newmtl`")));
        };
        let args: Vec<&str> = words.collect();
        let number = |w: &str| -> Result<f32, SceneError> {
            parse_number(w).map_err(|e| err(line, format!("`{key}` value `{w}` {}", e.describe())))
        };
        let single = || -> Result<f32, SceneError> {
            match args.as_slice() {
                [w] => number(w),
                _ => Err(err(line, format!("`{key}` needs exactly one number"))),
            }
        };
        match key {
            "Kd" | "Ks" | "Tf" | "Ke" => {
                if matches!(args.first(), Some(&"spectral") | Some(&"xyz")) {
                    warnings.push(format!(
                        "{}:{line}: `{key} {}` colours are not supported; ignored",
                        file.display(),
                        args[0]
                    ));
                    continue;
                }
                // `Kd r [g b]`: a single value is grey.
                let c = match args.as_slice() {
                    [r] => Vec3::splat(number(r)?),
                    [r, g, b] => Vec3::new(number(r)?, number(g)?, number(b)?),
                    _ => return Err(err(line, format!("`{key}` needs 1 or 3 numbers"))),
                };
                if key == "Ke" {
                    // Emission (rendered by the path integrator); any
                    // non-negative radiance. Exporters write `Ke 0 0 0`
                    // into every material.
                    if c.min_element() < 0.0 {
                        warnings.push(format!(
                            "{}:{line}: `Ke` {} is negative; 0 used",
                            file.display(),
                            args.join(" ")
                        ));
                    }
                    m.ke = Some(c.max(Vec3::ZERO));
                    continue;
                }
                let clamped = c.clamp(Vec3::ZERO, Vec3::ONE);
                if clamped != c {
                    // Reflectances above 1 would create energy; TOML
                    // scenes refuse them, exporters write them.
                    warnings.push(format!(
                        "{}:{line}: `{key}` {} clamped to [0, 1]",
                        file.display(),
                        args.join(" ")
                    ));
                }
                match key {
                    "Kd" => m.kd = Some(clamped),
                    "Ks" => m.ks = Some(clamped),
                    _ => m.tf = Some(clamped),
                }
            }
            "Ns" => {
                let ns = single()?;
                if ns < 0.0 {
                    warnings.push(format!("{}:{line}: `Ns` {ns} is negative; 0 used", file.display()));
                }
                m.ns = Some(ns.max(0.0));
            }
            "Ni" => {
                let ni = single()?;
                if ni <= 0.0 {
                    warnings.push(format!(
                        "{}:{line}: `Ni` {ni} is not a positive index of refraction; 1.5 used for glass",
                        file.display()
                    ));
                }
                m.ni = Some(ni);
            }
            "Pr" | "Pm" => {
                let v = single()?;
                if !(0.0..=1.0).contains(&v) {
                    warnings.push(format!("{}:{line}: `{key}` {v} clamped to [0, 1]", file.display()));
                }
                let v = v.clamp(0.0, 1.0);
                if key == "Pr" {
                    m.pr = Some(v);
                } else {
                    m.pm = Some(v);
                }
            }
            "d" | "Tr" => {
                let v = single()?;
                if !(0.0..=1.0).contains(&v) {
                    warnings.push(format!("{}:{line}: `{key}` {v} clamped to [0, 1]", file.display()));
                }
                let v = v.clamp(0.0, 1.0);
                m.d = Some(if key == "d" { v } else { 1.0 - v });
            }
            _ => {
                let [w] = args.as_slice() else {
                    return Err(err(line, "`illum` needs exactly one integer".into()));
                };
                m.illum = Some(
                    w.parse()
                        .map_err(|_| err(line, format!("`illum` value `{w}` is not a non-negative integer")))?,
                );
            }
        }
    }
    for (name, r, _, maps) in &out {
        if (maps.roughness.is_some() || maps.metallic.is_some()) && !matches!(mtl_material(r), Bsdf::Pbr { .. }) {
            warnings.push(format!(
                "{}: `map_Pr` / `map_Pm` of material `{name}` are not applied: only PBR materials read them, and \
                 `illum` or `d` make this one glass",
                file.display()
            ));
        }
    }
    Ok((
        out.into_iter()
            .map(|(name, r, texture, maps)| MtlMaterial {
                name,
                bsdf: match (mtl_material(&r), r.kd, &texture) {
                    // A diffuse or glossy texture without `Kd` shows the
                    // texture's colours (a white base), not the 0.7 grey of
                    // a material with neither.
                    (Bsdf::Diffuse { .. }, None, Some(_)) => Bsdf::Diffuse { albedo: Vec3::ONE },
                    (Bsdf::Glossy { specular, exponent, .. }, None, Some(_)) => Bsdf::Glossy {
                        albedo: Vec3::ONE,
                        specular,
                        exponent,
                    },
                    (m, _, _) => m,
                },
                // A `map_Ke` without `Ke` shows the map itself (white
                // emission), as a `map_Kd` without `Kd` does.
                emission: r
                    .ke
                    .unwrap_or(if maps.emission.is_some() { Vec3::ONE } else { Vec3::ZERO }),
                texture,
                maps,
            })
            .collect(),
        warnings,
    ))
}

/// Maps MTL parameters onto our materials, first match wins:
///
/// 1. **Glass** if `illum` is 4, 6 or 7, or `d < 1` (or `Tr > 0`): `ior = Ni`
///    (1.5 when absent or not positive), `tint = Tf`, else `Kd`, else white;
///    GGX roughness `Pr` where given (0, smooth, otherwise).
/// 2. **PBR** ([`Bsdf::Pbr`], glTF's metallic-roughness BRDF) if any of
///    the PBR extension's `Pr`, `Pm`, `map_Pr`, `map_Pm` is given:
///    base colour `Kd` (white with a `map_Kd` and no `Kd`, else 0.7 grey),
///    metallic `Pm` (0 when absent), roughness `Pr`, else derived from `Ns`
///    by the inverse of Blender's exporter (`Ns = 1000 (1 − roughness)²`,
///    so roughness = 1 − √(Ns / 1000)), else 0.5 (Blender's Principled
///    default); the dielectric's ior `Ni` (1.5 when absent or below 1).
///    `Ks` is not used: the BRDF's specular layer is its Fresnel term.
/// 3. **Metal** (Schlick Fresnel, F0 = `Ks`) for `illum 5`; **mirror**
///    (`fresnel: false`, reflectance `Ks`) for `illum 3`. When `Ks` is absent
///    or black, `Kd` (else white) is the reflectance.
/// 4. **Metal** for a "polished" material: `Ns ≥ 900` and `Ks ≥ 0.5` in
///    every channel with `Kd` under 0.1 (a dark base under a strong mirror
///    lobe is how exporters write metals); F0 = `Ks`.
/// 5. **Glossy** if `Ks` is non-black, `Ns > 0` and `illum` is not 0 or 1
///    (those models have no highlight): albedo `Kd`, specular `Ks`, exponent `Ns`.
/// 6. **Diffuse** with albedo `Kd` (0.7 grey when absent).
///
/// All colours are clamped to `[0, 1]`.
fn mtl_material(m: &MtlRaw) -> Bsdf {
    let kd = m.kd;
    let ks = m.ks.unwrap_or(Vec3::ZERO);
    let illum = m.illum.unwrap_or(2);
    if matches!(illum, 4 | 6 | 7) || m.d.is_some_and(|d| d < 1.0) {
        let ior = m.ni.filter(|&n| n > 0.0).unwrap_or(1.5);
        return Bsdf::Glass {
            ior,
            tint: m.tf.or(kd).unwrap_or(Vec3::ONE),
            roughness: m.pr.unwrap_or(0.0),
        };
    }
    if m.pr.is_some() || m.pm.is_some() || m.pbr_maps {
        let from_ns = m.ns.map(|ns| 1.0 - (ns / 1000.0).clamp(0.0, 1.0).sqrt());
        return Bsdf::Pbr {
            base_color: kd.unwrap_or(if m.kd_map { Vec3::ONE } else { Vec3::splat(0.7) }),
            metallic: m.pm.unwrap_or(0.0),
            roughness: m.pr.or(from_ns).unwrap_or(0.5),
            ior: m.ni.filter(|&n| n >= 1.0).unwrap_or(1.5),
            transmission: 0.0,
            thin_walled: true,
        };
    }
    if matches!(illum, 3 | 5) {
        let reflectance = if ks.max_element() > 0.0 {
            ks
        } else {
            kd.unwrap_or(Vec3::ONE)
        };
        return Bsdf::smooth_metal(reflectance, illum == 5);
    }
    let ns = m.ns.unwrap_or(0.0);
    if ns >= 900.0 && ks.min_element() >= 0.5 && kd.unwrap_or(Vec3::ZERO).max_element() < 0.1 {
        return Bsdf::smooth_metal(ks, true);
    }
    let albedo = kd.unwrap_or(Vec3::splat(0.7));
    if ks.max_element() > 0.0 && ns > 0.0 && illum >= 2 {
        return Bsdf::Glossy {
            albedo,
            specular: ks,
            exponent: ns,
        };
    }
    Bsdf::Diffuse { albedo }
}
