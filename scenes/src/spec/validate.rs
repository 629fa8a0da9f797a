//! Parsing, loading and validating a spec.
use super::{GLASS_FAMILIES, LightSpec, ObjectSpec, PRESETS, RigsSpec, SceneSpec};
use crate::error::{Result, SceneError};
use crate::light::Environment;
use crate::limits::{check_image, check_range};
use std::path::{Path, PathBuf};

impl SceneSpec {
    /// Parses and validates a spec from TOML text; `origin` names the source in errors and is the
    /// folder relative environment-map paths resolve against.
    pub fn from_toml(text: &str, origin: &Path) -> Result<Self> {
        let mut spec: SceneSpec =
            toml::from_str(text).map_err(|e| SceneError::Parse { path: origin.into(), message: e.to_string() })?;
        if let Environment::Map { path, .. } = &mut spec.environment
            && path.is_relative()
        {
            *path = origin.parent().unwrap_or(Path::new(".")).join(&*path);
        }
        spec.validate()?;
        Ok(spec)
    }

    /// Reads a spec file, or a preset when `path_or_preset` names one of [`PRESETS`].
    pub fn load(path_or_preset: &str) -> Result<Self> {
        if let Some((name, text)) = PRESETS.iter().find(|(n, _)| *n == path_or_preset) {
            return SceneSpec::from_toml(text, &PathBuf::from(format!("scenes/presets/{name}.toml")));
        }
        let path = Path::new(path_or_preset);
        let text = std::fs::read_to_string(path).map_err(|e| SceneError::io(path, e))?;
        SceneSpec::from_toml(&text, path)
    }

    /// Checks every field's range; errors name the field and value.
    pub fn validate(&self) -> Result<()> {
        let d = &self.desk;
        for (i, s) in d.size.iter().enumerate() {
            check_range(&format!("desk.size[{i}]"), *s, 0.2, 10.0)?;
        }
        check_range("desk.thickness", d.thickness, 0.001, 0.5)?;
        d.texture.validate("desk.texture")?;
        for (i, a) in self.layout.area.iter().enumerate() {
            check_range(&format!("layout.area[{i}]"), *a, 0.0, d.size[i])?;
        }
        check_range("layout.clearance", self.layout.clearance, 0.0, 0.5)?;
        if self.layout.attempts == 0 {
            return Err(SceneError::invalid("layout.attempts", 0, "must be at least 1"));
        }
        self.ranges.validate()?;
        if self.objects.is_empty() {
            return Err(SceneError::invalid("objects", "[]", "a scene needs at least one object"));
        }
        for (i, o) in self.objects.iter().enumerate() {
            validate_object(i, o, d.size)?;
        }
        for (i, l) in self.lights.iter().enumerate() {
            validate_light(i, l)?;
        }
        self.environment.validate()?;
        if let Environment::Map { path, .. } = &self.environment
            && !path.is_file()
        {
            return Err(SceneError::invalid("environment.path", path.display(), "file not found"));
        }
        validate_rigs(&self.rigs)?;
        self.render.validate()
    }
}

/// Checks `objects[i]`: its kind, count and the glass-only fields, its yaw and a position on the
/// desk of `desk_size`.
fn validate_object(i: usize, o: &ObjectSpec, desk_size: [f32; 2]) -> Result<()> {
    let field = |n: &str| format!("objects[{i}].{n}");
    let glass = GLASS_FAMILIES.contains(&o.kind.as_str());
    if !glass && o.kind != "box" && o.kind != "can" {
        return Err(SceneError::invalid(
            field("kind"),
            &o.kind,
            format!("expected one of {GLASS_FAMILIES:?}, \"box\" or \"can\""),
        ));
    }
    if o.count == 0 || o.count > 64 {
        return Err(SceneError::invalid(field("count"), o.count, "must be within [1, 64]"));
    }
    if let Some(ior) = o.ior {
        if !glass {
            return Err(SceneError::invalid(field("ior"), ior, "only glass objects have an IOR"));
        }
        check_range(&field("ior"), ior, 1.0, 3.0)?;
    }
    if let Some(a) = o.absorption {
        for (k, v) in a.iter().enumerate() {
            check_range(&format!("objects[{i}].absorption[{k}]"), *v, 0.0, 1.0e4)?;
        }
    }
    if let Some(l) = &o.liquid {
        if !glass {
            return Err(SceneError::invalid(field("liquid"), &o.kind, "only glass objects can hold a liquid"));
        }
        check_range(&field("liquid.fill"), l.fill, 1e-3, 0.95)?;
        check_range(&field("liquid.ior"), l.ior, 1.0, 3.0)?;
        for (k, v) in l.absorption.iter().enumerate() {
            check_range(&format!("objects[{i}].liquid.absorption[{k}]"), *v, 0.0, 1.0e4)?;
        }
    }
    if let Some(yaw) = o.yaw_deg {
        check_range(&field("yaw_deg"), yaw, -360.0, 360.0)?;
    }
    if let Some([x, y]) = o.position {
        check_range(&field("position[0]"), x, -0.5 * desk_size[0], 0.5 * desk_size[0])?;
        check_range(&field("position[1]"), y, -0.5 * desk_size[1], 0.5 * desk_size[1])?;
    }
    Ok(())
}

/// Checks `lights[i]`: its centre, size and radiance.
fn validate_light(i: usize, l: &LightSpec) -> Result<()> {
    for k in 0..2 {
        check_range(&format!("lights[{i}].centre[{k}]"), l.centre[k], -20.0, 20.0)?;
    }
    check_range(&format!("lights[{i}].centre[2]"), l.centre[2], 0.05, 20.0)?;
    for k in 0..2 {
        check_range(&format!("lights[{i}].size[{k}]"), l.size[k], 1e-3, 10.0)?;
    }
    for k in 0..3 {
        check_range(&format!("lights[{i}].radiance[{k}]"), l.radiance[k], 0.0, 1e6)?;
    }
    Ok(())
}

/// Checks the panoramic and top-down rigs that are present.
fn validate_rigs(rigs: &RigsSpec) -> Result<()> {
    if let Some(p) = &rigs.panoramic {
        if p.views == 0 || p.views > 10_000 {
            return Err(SceneError::invalid("rigs.panoramic.views", p.views, "must be within [1, 10000]"));
        }
        check_image("rigs.panoramic", p.width, p.height)?;
        check_range("rigs.panoramic.fov_y_deg", p.fov_y_deg, 1.0, 170.0)?;
        check_range("rigs.panoramic.radius", p.radius, 0.05, 20.0)?;
        check_range("rigs.panoramic.elevation_deg[0]", p.elevation_deg[0], 1.0, 89.9)?;
        check_range("rigs.panoramic.elevation_deg[1]", p.elevation_deg[1], p.elevation_deg[0], 89.9)?;
        check_range("rigs.panoramic.jitter_deg", p.jitter_deg, 0.0, 30.0)?;
        check_range("rigs.panoramic.target_jitter_m", p.target_jitter_m, 0.0, 0.5)?;
        for (k, v) in p.target.iter().enumerate() {
            check_range(&format!("rigs.panoramic.target[{k}]"), *v, -10.0, 10.0)?;
        }
    }
    if let Some(t) = &rigs.top_down {
        check_image("rigs.top_down", t.width, t.height)?;
        check_range("rigs.top_down.fov_y_deg", t.fov_y_deg, 1.0, 170.0)?;
        check_range("rigs.top_down.height_m", t.height_m, 0.1, 20.0)?;
    }
    Ok(())
}
