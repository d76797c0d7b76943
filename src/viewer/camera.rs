//! Camera control for the viewer: orbit, pan, zoom, fly and frame-all on
//! top of the scene's [`Camera`], plus writing it back as TOML.

use crate::math::{Aabb, Vec3};
use crate::scene::Camera;
use anyhow::{Context, Result};
use std::path::Path;

/// Orbit camera: a target point, a distance and yaw/pitch angles around the
/// scene camera's up vector, plus the vertical field of view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbitCamera {
    pub target: Vec3,
    pub distance: f32,
    /// Radians around `up`.
    pub yaw: f32,
    /// Radians above the plane perpendicular to `up`, kept inside ±89°.
    pub pitch: f32,
    pub vfov_deg: f32,
    /// Unit world up, from the scene camera (+Y for most scenes).
    pub up: Vec3,
}

const MAX_PITCH: f32 = 89.0f32 * std::f32::consts::PI / 180.0;

/// The horizontal basis `(x, z)` for `up`: `z` is +Z made perpendicular to
/// `up` (+X if `up` is along Z), `x = up × z`; for `up = +Y` it is (+X, +Z),
/// so yaw and pitch mean what they always did.
fn horizontal_basis(up: Vec3) -> (Vec3, Vec3) {
    let reject = |v: Vec3| v - up * v.dot(up);
    let z = reject(Vec3::Z);
    let z = if z.length_squared() > 1e-6 { z } else { reject(Vec3::X) }.normalize();
    (up.cross(z), z)
}

impl OrbitCamera {
    /// The orbit camera that reproduces `cam`, its up vector included.
    pub fn from_camera(cam: &Camera) -> Self {
        let up = cam.up.normalize_or(Vec3::Y);
        let (ex, ez) = horizontal_basis(up);
        let d = cam.eye - cam.look_at;
        let distance = d.length().max(1e-4);
        let pitch = (d.dot(up) / distance)
            .clamp(-1.0, 1.0)
            .asin()
            .clamp(-MAX_PITCH, MAX_PITCH);
        let yaw = d.dot(ex).atan2(d.dot(ez));
        OrbitCamera {
            target: cam.look_at,
            distance,
            yaw,
            pitch,
            vfov_deg: cam.vfov_deg,
            up,
        }
    }

    /// Unit vector from the target towards the eye.
    fn back(&self) -> Vec3 {
        let (ex, ez) = horizontal_basis(self.up);
        self.pitch.cos() * (self.yaw.sin() * ex + self.yaw.cos() * ez) + self.pitch.sin() * self.up
    }

    /// The pinhole camera the renderers take.
    pub fn camera(&self) -> Camera {
        Camera {
            eye: self.target + self.back() * self.distance,
            look_at: self.target,
            up: self.up,
            vfov_deg: self.vfov_deg,
        }
    }

    /// Rotates around the target by `dx`, `dy` radians.
    pub fn orbit(&mut self, dx: f32, dy: f32) {
        self.yaw -= dx;
        self.pitch = (self.pitch + dy).clamp(-MAX_PITCH, MAX_PITCH);
    }

    /// Moves target and eye in the image plane; `dx`, `dy` are fractions of
    /// the view height.
    pub fn pan(&mut self, dx: f32, dy: f32) {
        let f = self.camera().frame(1, 1);
        let scale = 2.0 * self.distance * (self.vfov_deg.to_radians() * 0.5).tan();
        self.target += (-dx * f.right + dy * f.up) * scale;
    }

    /// Multiplies the distance to the target by `factor`.
    pub fn zoom(&mut self, factor: f32) {
        self.distance = (self.distance * factor).clamp(1e-3, 1e6);
    }

    /// Fly mode: moves eye and target together along the view direction
    /// (`forward`), the right vector (`right`) and world up (`up`).
    pub fn fly(&mut self, forward: f32, right: f32, up: f32) {
        let f = self.camera().frame(1, 1);
        self.target += f.forward * forward + f.right * right + self.up * up;
    }

    /// Looks at the centre of `bounds` from far enough to see all of it,
    /// keeping the viewing direction.
    pub fn frame_all(&mut self, bounds: &Aabb) {
        if bounds.min.x > bounds.max.x {
            return;
        }
        let center = (bounds.min + bounds.max) * 0.5;
        let radius = ((bounds.max - bounds.min).length() * 0.5).max(1e-3);
        let half = (self.vfov_deg.to_radians() * 0.5).max(1e-3);
        self.target = center;
        self.distance = radius / half.sin() * 1.05;
    }
}

/// The `[camera]` table of a scene file for `cam`.
pub fn camera_toml(cam: &Camera) -> String {
    let v = |v: Vec3| format!("[{:.4}, {:.4}, {:.4}]", v.x, v.y, v.z);
    format!(
        "[camera]\neye = {}\nlook_at = {}\nup = {}\nfov = {:.2}\n",
        v(cam.eye),
        v(cam.look_at),
        v(cam.up),
        cam.vfov_deg
    )
}

/// Replaces the `[camera]` table of the scene file `text` (up to the next
/// table header) with `cam`, keeping everything else, or prepends one.
pub fn replace_camera_table(text: &str, cam: &Camera) -> String {
    let table = camera_toml(cam);
    let mut out = String::new();
    let mut skipping = false;
    let mut done = false;
    for line in text.lines() {
        let t = line.trim_start();
        if t.starts_with('[') {
            // `[camera]`, `[ camera ]`, `[camera] # comment`; not `[[...]]`.
            let name = t
                .strip_prefix('[')
                .filter(|r| !r.starts_with('['))
                .and_then(|r| r.split_once(']'))
                .map(|(n, _)| n.trim());
            if name == Some("camera") && !done {
                out.push_str(&table);
                skipping = true;
                done = true;
                continue;
            }
            skipping = false;
        }
        // Inside the old table only its keys go; comments and blank lines
        // (often the next table's header comment) stay.
        if !skipping || t.is_empty() || t.starts_with('#') {
            out.push_str(line);
            out.push('\n');
        }
    }
    if !done {
        out = format!("{table}\n{out}");
    }
    out
}

/// Writes `cam` into the `[camera]` table of the scene file at `path`.
pub fn write_camera(path: &Path, cam: &Camera) -> Result<()> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
    std::fs::write(path, replace_camera_table(&text, cam)).with_context(|| format!("{}: cannot write", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orbit_round_trips_the_scene_camera() {
        let cam = Camera {
            eye: Vec3::new(0.3, 1.2, 3.5),
            look_at: Vec3::new(0.0, 0.45, 0.0),
            up: Vec3::Y,
            vfov_deg: 38.0,
        };
        let back = OrbitCamera::from_camera(&cam).camera();
        assert!((back.eye - cam.eye).length() < 1e-4, "{back:?}");
        assert_eq!(back.look_at, cam.look_at);
    }

    #[test]
    fn camera_table_is_replaced_in_place() {
        let text = "# c\n[camera]\neye = [0, 0, 1]\nlook_at = [0, 0, 0]\n\n[image]\nwidth = 8\n";
        let cam = Camera {
            eye: Vec3::new(1.0, 2.0, 3.0),
            look_at: Vec3::ZERO,
            up: Vec3::Y,
            vfov_deg: 40.0,
        };
        let out = replace_camera_table(text, &cam);
        assert!(
            out.starts_with("# c\n[camera]\neye = [1.0000, 2.0000, 3.0000]"),
            "{out}"
        );
        assert!(out.contains("[image]\nwidth = 8\n"), "{out}");
        assert_eq!(out.matches("[camera]").count(), 1);
        // A spaced header is the same table; the next table's comment stays.
        let text = "[ camera ] # the view\neye = [0, 0, 1]\nlook_at = [0, 0, 0]\n\n# the light\n[[lights]]\ntype = \"point\"\n";
        let out = replace_camera_table(text, &cam);
        assert_eq!(out.matches("camera").count(), 1, "{out}");
        assert!(out.contains("# the light\n[[lights]]"), "{out}");
        assert!(!out.contains("eye = [0, 0, 1]"), "{out}");
        assert!(toml::from_str::<toml::Table>(&out).is_ok(), "{out}");
    }

    #[test]
    fn orbit_keeps_a_z_up_camera() {
        let cam = Camera {
            eye: Vec3::new(3.0, -2.0, 1.5),
            look_at: Vec3::new(0.0, 0.0, 0.5),
            up: Vec3::Z,
            vfov_deg: 45.0,
        };
        let mut o = OrbitCamera::from_camera(&cam);
        let back = o.camera();
        assert!((back.eye - cam.eye).length() < 1e-4, "{back:?}");
        assert_eq!(back.up, Vec3::Z);
        // Orbiting turns around +Z: the eye's height above the target stays.
        o.orbit(0.7, 0.0);
        let moved = o.camera();
        assert!((moved.eye.z - cam.eye.z).abs() < 1e-4, "{moved:?}");
        assert!((moved.eye - cam.eye).length() > 0.5);
    }
}
