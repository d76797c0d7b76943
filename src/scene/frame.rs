//! The scene kdray builds around a bare model (`kdray render MODEL.obj`):
//! the camera framed on its bounding sphere, a ground quad, a key and a
//! fill light, a sky.

use super::meshes::load_mesh;
use super::obj::{ObjModel, ObjOptions, UpAxis, quad_triangles};
use super::{AreaLight, Bsdf, Camera, Light, LoadedScene, Material, RenderSettings, Scene, SceneError, Triangle};
use crate::math::{Aabb, Vec3};
use std::path::Path;

/// A complete scene around one model, for `kdray render model.obj`:
///
/// - the model's own MTL materials where it has them, [`Material::default_grey`]
///   otherwise; smooth shading;
/// - a camera in front (+z) of the model's bounding sphere and slightly
///   above, looking at its centre with a 40° vertical field of view, far
///   enough that the sphere fills about 85% of the image height;
/// - a grey ground quad at the model's lowest point, 16 radii across;
/// - a key light: a square area light one radius across, above and in
///   front of the model, facing its centre, bright enough that a surface
///   facing it renders mid-grey with the default material;
/// - a fill light: twice as wide, low on the other side, a third of the
///   key's irradiance, so the side the key does not reach is not black;
/// - default [`RenderSettings`] but a dim blue-grey background, which the
///   path integrator (the default here) renders as a sky lighting the model.
///
/// Everything is proportional to the bounding sphere, so models of any size
/// and position frame the same way.
pub fn scene_for_model(path: &Path) -> Result<LoadedScene, SceneError> {
    scene_for_model_up(path, UpAxis::PosY)
}

/// [`scene_for_model`] for a model whose `up` axis points up.
pub fn scene_for_model_up(path: &Path, up: UpAxis) -> Result<LoadedScene, SceneError> {
    let is_gltf = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("gltf") || e.eq_ignore_ascii_case("glb"));
    if is_gltf {
        let g = super::gltf::load_gltf(path, &ObjOptions::default())?;
        return Ok(frame_gltf(g, up));
    }
    let mut model = load_mesh(path, &ObjOptions::default())?;
    model.reorient(up);
    Ok(frame_model(model))
}

/// The scene of a glTF file turned by `up`: a file without camera and
/// lights (an object) is framed like any model ([`frame_model`]); one
/// with either is a scene of its own: no ground is added (it would fight
/// the file's floor), its camera replaces the framed one (looking at the
/// model's depth, so the orbit flags turn about it) and its point lights
/// replace the framed key and fill lights.
pub fn frame_gltf(g: super::GltfModel, up: UpAxis) -> LoadedScene {
    let super::GltfModel {
        mut model,
        camera,
        lights,
    } = g;
    model.reorient(up);
    if camera.is_none() && lights.is_empty() {
        return frame_model(model);
    }
    let mut loaded = frame_model(model);
    let s = &mut loaded.scene;
    // Drop the ground (its triangles come last, its material too).
    s.triangles.truncate(s.triangles.len() - loaded.ground_triangles);
    loaded.ground_triangles = 0;
    s.materials.pop();
    if let Some(c) = camera {
        let (eye, forward, cam_up) = (up.to_y_up(c.eye), up.to_y_up(c.look_at - c.eye), up.to_y_up(c.up));
        let (center, _) = super::bounding_sphere(&s.triangles, &[]);
        let depth = (center - eye)
            .dot(forward)
            .max(1e-3 * (center - eye).length().max(1e-6));
        s.camera = Camera {
            eye,
            look_at: eye + forward * depth,
            up: cam_up,
            vfov_deg: c.vfov_deg,
        };
    }
    if !lights.is_empty() {
        loaded.framed_lights = false;
        let s = &mut loaded.scene;
        s.lights = lights
            .into_iter()
            .map(|l| match l {
                Light::Point { position, intensity } => Light::Point {
                    position: up.to_y_up(position),
                    intensity,
                },
                other => other,
            })
            .collect();
    }
    loaded
}

/// The scene of [`scene_for_model`] around an already parsed model (for
/// callers that hold the OBJ text rather than a file, such as the fuzzers).
pub fn frame_model(model: ObjModel) -> LoadedScene {
    let (center, radius) = super::bounding_sphere(&model.triangles, &[]);

    let vfov_deg = 40.0f32;
    let distance = radius / (vfov_deg.to_radians() * 0.5).sin() / 0.85;
    let camera = Camera {
        eye: center + distance * Vec3::new(0.0, 0.35, 1.0).normalize(),
        look_at: center,
        up: Vec3::Y,
        vfov_deg,
    };

    // The ground emits nothing and is untextured; a model whose MTL has
    // `Ke` keeps it.
    let mut materials = model.materials;
    materials.push(Material::new(
        "ground",
        Bsdf::Diffuse {
            albedo: Vec3::splat(0.5),
        },
    ));
    let ground_material = (materials.len() - 1) as u32;

    let (corner, edge_u, edge_v) = ground_quad(&model.triangles);
    let mut triangles = model.triangles;
    let ground = quad_triangles(corner, edge_u, edge_v, ground_material);
    let ground_triangles = ground.len();
    triangles.extend(ground);

    // Key light: centre at c + r·(1, 3, 2), facing c, side r. Irradiance at
    // the model's centre ≈ radiance · area / distance² (both cosines ≈ 1);
    // aim for E ≈ 1.35 so a facing surface with albedo 0.7 reflects
    // 0.7/π · E ≈ 0.3 (and ≈ 0.55 on the side nearest the light).
    // Fill light: on the other side, low and in front, twice the size, a
    // third of the key's irradiance, so the side the key does not reach
    // reads instead of being black.
    let lights = vec![
        facing_light(center, radius, Vec3::new(1.0, 3.0, 2.0), 1.0, 1.35),
        facing_light(center, radius, Vec3::new(-3.0, 1.0, 1.5), 2.0, 0.45),
    ];
    // A dim blue-grey sky behind the model rather than black.
    let settings = RenderSettings {
        background: Vec3::new(0.16, 0.19, 0.24),
        integrator: super::Integrator::Path,
        ..RenderSettings::default()
    };

    LoadedScene {
        scene: Scene {
            camera,
            settings,
            materials,
            lights,
            triangles,
            spheres: Vec::new(),
            textures: model.textures,
            environment: None,
        },
        warnings: model.warnings,
        ground_triangles,
        framed_lights: true,
    }
}

/// The ground under a model: a square 16 bounding-sphere radii across at
/// the model's lowest point, facing up, as corner and edges.
pub(super) fn ground_quad(model: &[Triangle]) -> (Vec3, Vec3, Vec3) {
    let bounds = model.iter().fold(Aabb::EMPTY, |b, t| b.union(&t.bounds()));
    let (center, radius) = super::bounding_sphere(model, &[]);
    let half = 8.0 * radius;
    let corner = Vec3::new(center.x - half, bounds.min.y, center.z - half);
    (corner, Vec3::new(0.0, 0.0, 2.0 * half), Vec3::new(2.0 * half, 0.0, 0.0))
}

/// A square area light of side `size · radius` centred at
/// `center + radius · offset`, facing `center`, bright enough for an
/// irradiance of about `irradiance` there.
fn facing_light(center: Vec3, radius: f32, offset: Vec3, size: f32, irradiance: f32) -> Light {
    let light_center = center + radius * offset;
    let n = (center - light_center).normalize();
    let u = n.cross(Vec3::Y).normalize();
    let v = n.cross(u);
    let (edge_u, edge_v) = (size * radius * u, size * radius * v);
    // (d/r)², not d²/r²: both squares underflow for tiny models.
    let radiance = Vec3::splat(irradiance / (size * size) * (light_center.distance(center) / radius).powi(2));
    Light::Area(AreaLight {
        corner: light_center - 0.5 * (edge_u + edge_v),
        edge_u,
        edge_v,
        radiance,
    })
}
