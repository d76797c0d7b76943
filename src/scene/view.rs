//! Where the camera stands: the bounding sphere a bare model is framed by,
//! and the command line's camera changes (`--eye`, `--look-at`, `--fov`
//! and the orbit `--azimuth`, `--elevation`, `--distance`) on any scene.

use super::{Camera, LoadedScene, Sphere, Triangle};
use crate::math::{Aabb, Vec3};

/// The sphere around `triangles` and `spheres` that framing uses: centred
/// on their bounding box, through the farthest vertex (or sphere surface).
/// Never zero-sized: a flat or point-like set gets a radius of 1e-6 of its
/// distance from the origin (at least 1e-12), so a camera placed a few radii
/// away never lands on the centre in f32; with no geometry at all, the unit
/// sphere at the origin.
pub fn bounding_sphere(triangles: &[Triangle], spheres: &[Sphere]) -> (Vec3, f32) {
    let bounds = triangles.iter().fold(Aabb::EMPTY, |b, t| b.union(&t.bounds()));
    let bounds = spheres.iter().fold(bounds, |b, s| {
        b.union(&Aabb::new(
            s.center - Vec3::splat(s.radius),
            s.center + Vec3::splat(s.radius),
        ))
    });
    if triangles.is_empty() && spheres.is_empty() {
        return (Vec3::ZERO, 1.0);
    }
    let center = bounds.center();
    let radius = triangles
        .iter()
        .flat_map(|t| t.v)
        .map(|p| p.distance(center))
        .chain(spheres.iter().map(|s| s.center.distance(center) + s.radius))
        .fold(0.0f32, f32::max);
    // Coordinates are at most MAX_MAGNITUDE, so everything stays finite.
    let radius = if radius.is_finite() {
        radius.max(center.abs().max_element() * 1e-6).max(1e-12)
    } else {
        center.abs().max_element().max(1.0) * 1e-3
    };
    (center, radius)
}

impl LoadedScene {
    /// The bounding sphere of the scene's objects, the ground a bare model
    /// was given left out: for `kdray render MODEL.obj`, the sphere the
    /// model was framed by ([`super::scene_for_model`]), and the unit of
    /// `--distance`.
    pub fn framing_sphere(&self) -> (Vec3, f32) {
        let s = &self.scene;
        let n = s.triangles.len() - self.ground_triangles.min(s.triangles.len());
        bounding_sphere(&s.triangles[..n], &s.spheres)
    }
}

/// The largest `|--elevation|` in degrees: at ±90° the view direction would
/// be parallel to the camera's up vector, which leaves the image's
/// orientation undefined.
pub const MAX_ELEVATION_DEG: f32 = 89.0;

/// Camera changes from the command line, applied by [`CameraChange::apply`]
/// to a loaded scene's camera. Every field is optional; none set leaves the
/// camera as it is.
///
/// The orbit is about the look-at point and the camera's up vector:
/// - `azimuth`: degrees turned about the up vector, counter-clockwise seen
///   from above, from where the scene's camera stands (a bare model's
///   camera stands in front, +z, so `--azimuth 90` views it from +x and
///   `--azimuth 180` from behind);
/// - `elevation`: degrees above the plane through the look-at point normal
///   to the up vector (a bare model's camera is 19.3° up); default: the
///   scene camera's;
/// - `distance`: from the look-at point, in radii of
///   [`LoadedScene::framing_sphere`] (a bare model is framed from 3.44
///   radii); default: the scene camera's.
///
/// `eye` places the camera directly and excludes the orbit (the command
/// line refuses both); `look_at` moves the point looked at (and orbited
/// about).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CameraChange {
    pub eye: Option<Vec3>,
    pub look_at: Option<Vec3>,
    pub fov_deg: Option<f32>,
    pub azimuth_deg: Option<f32>,
    pub elevation_deg: Option<f32>,
    pub distance: Option<f32>,
}

impl CameraChange {
    /// True when nothing is changed.
    pub fn is_empty(&self) -> bool {
        *self == CameraChange::default()
    }

    /// True when an orbit flag is set.
    pub fn orbits(&self) -> bool {
        self.azimuth_deg.is_some() || self.elevation_deg.is_some() || self.distance.is_some()
    }

    /// Applies the change to `loaded`'s camera. Fails, saying which value,
    /// when the result is no camera: the eye on the look-at point, a view
    /// direction parallel to the up vector, a field of view outside
    /// (0°, 180°), an elevation beyond ±[`MAX_ELEVATION_DEG`], a distance
    /// that is not positive, or a non-finite eye.
    pub fn apply(&self, loaded: &mut LoadedScene) -> Result<(), String> {
        if self.is_empty() {
            return Ok(());
        }
        if self.eye.is_some() && self.orbits() {
            return Err(
                "--eye places the camera: it cannot be combined with --azimuth, --elevation or --distance".into(),
            );
        }
        let (_, radius) = loaded.framing_sphere();
        let cam = &mut loaded.scene.camera;
        let vfov_deg = match self.fov_deg {
            Some(f) if !(f > 0.0 && f < 180.0) => {
                return Err(format!(
                    "--fov {f} is out of range: a field of view is between 0 and 180 degrees"
                ));
            }
            Some(f) => f,
            None => cam.vfov_deg,
        };
        if let Some(e) = self.elevation_deg
            && (e.is_nan() || e.abs() > MAX_ELEVATION_DEG)
        {
            return Err(format!(
                "--elevation {e} is out of range (-{MAX_ELEVATION_DEG} to {MAX_ELEVATION_DEG} degrees): \
                 at ±90° the camera would look along its up vector"
            ));
        }
        if let Some(d) = self.distance
            && !(d > 0.0 && d.is_finite())
        {
            return Err(format!(
                "--distance {d} must be a positive number of bounding-sphere radii"
            ));
        }
        let old = *cam;
        let look_at = self.look_at.unwrap_or(old.look_at);
        let eye = match self.eye {
            Some(e) => e,
            None if self.orbits() => orbit(&old, look_at, radius, self),
            None => old.eye,
        };
        let next = Camera {
            eye,
            look_at,
            up: old.up,
            vfov_deg,
        };
        check_camera(&next)?;
        *cam = next;
        if loaded.framed_lights {
            turn_framed_lights(loaded, &old);
        }
        Ok(())
    }
}

/// Turns the lights generated around a bare model about the vertical axis
/// (the camera's up) through the framing sphere's centre by the angle the
/// camera's view turned about it from `old` (what `--azimuth` turns, or
/// `--eye` and `--look-at` amount to), so that the key and fill light keep
/// lighting the side in view: the default view's lighting, seen from
/// anywhere around the model. Elevation does not move them: they stay
/// above the ground, as in the default view.
fn turn_framed_lights(loaded: &mut LoadedScene, old: &Camera) {
    let (center, _) = loaded.framing_sphere();
    let cam = loaded.scene.camera;
    let up = old.up.normalize();
    // The horizontal direction from which each camera looks at its point.
    let flat = |c: &Camera| {
        let v = c.eye - c.look_at;
        let h = v - up * v.dot(up);
        (h.length() > 1e-6 * v.length()).then(|| h.normalize())
    };
    let (Some(a), Some(b)) = (flat(old), flat(&cam)) else {
        return;
    };
    let angle = a.cross(b).dot(up).atan2(a.dot(b));
    if angle == 0.0 {
        return;
    }
    let turn = glam::Quat::from_axis_angle(up, angle);
    let about = |p: Vec3| center + turn * (p - center);
    for light in &mut loaded.scene.lights {
        match light {
            super::Light::Point { position, .. } => *position = about(*position),
            super::Light::Area(a) => {
                a.corner = about(a.corner);
                a.edge_u = turn * a.edge_u;
                a.edge_v = turn * a.edge_v;
            }
        }
    }
}

/// The eye of `change`'s orbit about `look_at`, starting from `old`'s eye.
fn orbit(old: &Camera, look_at: Vec3, radius: f32, change: &CameraChange) -> Vec3 {
    let up = old.up.normalize();
    let offset = old.eye - old.look_at;
    let dist = offset.length();
    // The horizontal direction azimuth 0 points along: the old eye's, or
    // (looking straight down or up) any direction normal to up.
    let horizontal = offset - up * offset.dot(up);
    let f0 = if horizontal.length() > 1e-6 * dist {
        horizontal.normalize()
    } else {
        up.any_orthonormal_vector()
    };
    let side = up.cross(f0);
    let old_elevation = (offset.dot(up) / dist).clamp(-1.0, 1.0).asin();
    let az = change.azimuth_deg.unwrap_or(0.0).to_radians();
    let el = change.elevation_deg.map_or(old_elevation, f32::to_radians);
    let d = change.distance.map_or(dist, |k| k * radius);
    let dir = (f0 * az.cos() + side * az.sin()) * el.cos() + up * el.sin();
    look_at + d * dir
}

/// The checks the scene loader makes of a camera, for one the command line
/// built.
fn check_camera(c: &Camera) -> Result<(), String> {
    let limit = super::MAX_MAGNITUDE;
    if !(c.eye.is_finite() && c.look_at.is_finite())
        || c.eye.abs().max_element() > limit
        || c.look_at.abs().max_element() > limit
    {
        return Err(format!(
            "the camera's eye {} or look-at point {} is not finite or exceeds {limit:e} in magnitude",
            c.eye, c.look_at
        ));
    }
    let view = c.look_at - c.eye;
    if view.length() <= 1e-6 * c.eye.abs().max(c.look_at.abs()).max_element().max(1e-30) {
        return Err(format!(
            "the camera's eye {} is on its look-at point {}: there is no view direction",
            c.eye, c.look_at
        ));
    }
    if view.normalize().cross(c.up.normalize()).length() < 1e-4 {
        return Err(format!(
            "the view direction {} is parallel to the camera's up vector {}: the image would have no orientation",
            view.normalize(),
            c.up
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{RenderSettings, Scene};

    fn loaded(camera: Camera) -> LoadedScene {
        LoadedScene {
            scene: Scene {
                camera,
                settings: RenderSettings::default(),
                materials: Vec::new(),
                lights: Vec::new(),
                triangles: Vec::new(),
                spheres: vec![Sphere {
                    center: Vec3::ZERO,
                    radius: 2.0,
                    material: 0,
                }],
                textures: Vec::new(),
                environment: None,
            },
            warnings: Vec::new(),
            ground_triangles: 0,
            framed_lights: false,
        }
    }

    fn front() -> Camera {
        Camera {
            eye: Vec3::new(0.0, 0.0, 10.0),
            look_at: Vec3::ZERO,
            up: Vec3::Y,
            vfov_deg: 40.0,
        }
    }

    fn close(a: Vec3, b: Vec3) -> bool {
        a.distance(b) < 1e-4 * b.length().max(1.0)
    }

    #[test]
    fn orbit_turns_about_up_and_keeps_the_rest() {
        let mut l = loaded(front());
        let change = CameraChange {
            azimuth_deg: Some(90.0),
            ..Default::default()
        };
        change.apply(&mut l).unwrap();
        assert!(
            close(l.scene.camera.eye, Vec3::new(10.0, 0.0, 0.0)),
            "{}",
            l.scene.camera.eye
        );
        let mut l = loaded(front());
        CameraChange {
            azimuth_deg: Some(180.0),
            elevation_deg: Some(30.0),
            distance: Some(2.0),
            ..Default::default()
        }
        .apply(&mut l)
        .unwrap();
        // 2 radii of the radius-2 sphere, behind and 30° up.
        let e = l.scene.camera.eye;
        assert!(close(e, 4.0 * Vec3::new(0.0, 0.5, -(0.75f32).sqrt())), "{e}");
        assert_eq!(l.scene.camera.look_at, Vec3::ZERO);
    }

    #[test]
    fn eye_look_at_and_fov_replace() {
        let mut l = loaded(front());
        CameraChange {
            eye: Some(Vec3::new(1.0, 2.0, 3.0)),
            look_at: Some(Vec3::new(0.0, 1.0, 0.0)),
            fov_deg: Some(25.0),
            ..Default::default()
        }
        .apply(&mut l)
        .unwrap();
        let c = l.scene.camera;
        assert_eq!(
            (c.eye, c.look_at, c.vfov_deg),
            (Vec3::new(1.0, 2.0, 3.0), Vec3::Y, 25.0)
        );
        // Nothing asked, nothing changed.
        let mut l = loaded(front());
        CameraChange::default().apply(&mut l).unwrap();
        assert_eq!(l.scene.camera, front());
    }

    #[test]
    fn impossible_cameras_are_refused() {
        // What each change asks (of nothing asked), and the error's words.
        type Ask = fn(&mut CameraChange);
        let cases: [(Ask, &str); 6] = [
            (|c| c.eye = Some(Vec3::ZERO), "on its look-at point"),
            (
                |c| c.eye = Some(Vec3::new(0.0, 5.0, 0.0)),
                "parallel to the camera's up",
            ),
            (|c| c.fov_deg = Some(180.0), "--fov 180 is out of range"),
            (|c| c.elevation_deg = Some(90.0), "--elevation 90 is out of range"),
            (|c| c.distance = Some(0.0), "--distance 0 must be a positive"),
            (
                |c| (c.eye, c.azimuth_deg) = (Some(Vec3::X), Some(1.0)),
                "cannot be combined",
            ),
        ];
        for (ask, want) in cases {
            let mut change = CameraChange::default();
            ask(&mut change);
            let mut l = loaded(front());
            let err = change.apply(&mut l).unwrap_err();
            assert!(err.contains(want), "{change:?}: {err}");
            assert_eq!(l.scene.camera, front(), "a refused change leaves the camera");
        }
    }
}
