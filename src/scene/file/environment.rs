//! The `[environment]` table of a scene file.

use super::fields::RawEnvironment;
use super::{Builder, resolve};
use crate::math::Vec3;
use crate::scene::{EnvironmentMap, RenderSettings, SceneError};

impl Builder<'_, '_> {
    /// The `[environment]` table: `radiance` (the constant background, as
    /// `[render] background`, which it may not repeat), or `map` (an
    /// equirectangular image, relative to the scene file) with `strength`
    /// (default 1) and `rotate` (degrees about +Y, default 0).
    pub(super) fn environment(
        &mut self,
        env: &RawEnvironment,
        background_given: bool,
        settings: &mut RenderSettings,
    ) -> Result<Option<std::sync::Arc<EnvironmentMap>>, SceneError> {
        let cx = self.cx;
        if let Some(r) = &env.radiance {
            if background_given {
                return Err(cx.err(
                    &self.span2("environment", "radiance"),
                    "`radiance` repeats `[render] background` (give one of them)",
                ));
            }
            if env.map.is_some() {
                return Err(cx.err(
                    &self.span2("environment", "radiance"),
                    "`radiance` and `map` exclude each other (scale a map with `strength`)",
                ));
            }
            if r.0.is_nan() || r.0.min_element() < 0.0 {
                return Err(cx.err(
                    &self.span2("environment", "radiance"),
                    format!("`radiance` must not be negative (got {})", r.0),
                ));
            }
            settings.background = r.0;
        }
        if env.map.is_some() && background_given {
            return Err(cx.err(
                &self.span2("environment", "map"),
                "`map` replaces `[render] background` (give one of them)",
            ));
        }
        let Some(map) = &env.map else {
            for (key, given) in [("strength", env.strength.is_some()), ("rotate", env.rotate.is_some())] {
                if given {
                    return Err(cx.err(
                        &self.span2("environment", key),
                        format!("`{key}` applies to a `map`, and there is none"),
                    ));
                }
            }
            return Ok(None);
        };
        let strength = env.strength.as_ref().map_or(1.0, |s| s.0);
        if !(strength.is_finite() && strength >= 0.0) {
            return Err(cx.err(
                &self.span2("environment", "strength"),
                format!("`strength` must be finite and not negative (got {strength})"),
            ));
        }
        let rotate = env.rotate.as_ref().map_or(0.0, |r| r.0);
        if !rotate.is_finite() {
            return Err(cx.err(&self.span2("environment", "rotate"), "`rotate` must be finite"));
        }
        let path = resolve(cx.file, map.get_ref());
        let (m, warnings) = EnvironmentMap::load(&path, strength, rotate).map_err(|e| {
            cx.err(
                &self.span2("environment", "map"),
                format!("environment map {}: {e}", path.display()),
            )
        })?;
        for w in warnings {
            self.warnings.push(format!("{}: {w}", path.display()));
        }
        // The map replaces the background; a black one still lights nothing.
        settings.background = Vec3::ZERO;
        Ok(Some(std::sync::Arc::new(m)))
    }
}
