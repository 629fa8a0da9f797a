//! The parameters of a trial ([`TrialConfig`]): the sequence's timing and distances, the
//! thresholds of its outcomes, and the planner's resolution. SI units (m, s, N, m/s, rad).
//!
//! The defaults are the benchmark's. [`TrialConfig::approach_distance`] and
//! [`TrialConfig::preshape_margin`] default to the grasp stage's protocol
//! ([`pipeline::grasp::robotiq`]): with other values the twin executes grasps differently
//! from how the grasp stage checked them.
use crate::error::{Result, TwinError};
use crate::gripper as g;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The parameters of a trial (see [`crate::sim`] for the sequence they time). A JSON object
/// with any subset of the fields (the rest take their defaults); unknown fields are errors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrialConfig {
    /// Lift height after closing, m; a trial succeeds when the target rose by
    /// [`Self::success_lift_fraction`] of it.
    pub lift_height: f64,
    /// Hold time after the lift, s.
    pub hold_time: f64,
    /// Contact normal force between the robot and the desk or an object before closing that
    /// counts as a collision, N.
    pub collision_force: f64,
    /// Displacement of any object before closing that counts as a collision, m.
    pub push_distance: f64,
    /// Approach duration, s: 0.1 m on the quintic profile in 1.5 s peaks at 0.125 m/s, slow
    /// enough that the position-controlled arm tracks its path within about a millimetre.
    pub approach_time: f64,
    /// Time the gripper rests at the grasp pose before closing, s (the arm settles on its
    /// path's end).
    pub pre_close_settle: f64,
    /// Lift duration, s (0.1 m in 1 s peaks at 0.19 m/s).
    pub lift_time: f64,
    /// Any object faster than this means the solver threw it: the trial is `unstable`, m/s.
    pub unstable_speed: f64,
    /// Clearance the transit keeps between the robot and the desk or objects, m (checked on
    /// the planning model, whose robot geoms have this contact margin).
    pub transit_clearance: f64,
    /// Largest joint change between two collision checks along a transit, rad.
    pub transit_check_step: f64,
    /// Height of the gripper's lowest point above the tallest object at the hover pose, m.
    pub hover_clearance: f64,
    /// Cartesian path resolution for the IK along approach, descent and lift, m.
    pub path_step: f64,
    /// Largest joint change between path points before the path counts as broken (a branch
    /// flip), rad.
    pub max_path_jump: f64,
    /// Time the pads must rest on the target, not closing further, before the close ends, s.
    pub settle_time: f64,
    /// Shortest transit time from home to the pre-grasp, s.
    pub min_transit: f64,
    /// Distance of the pre-grasp pose behind the grasp pose along the approach, m.
    pub approach_distance: f64,
    /// Extra opening beyond the grasp width while approaching, m (half of it a side).
    pub preshape_margin: f64,
    /// Fraction of [`Self::lift_height`] the target must have risen at the end of the hold
    /// (with both pads still touching it) for a success.
    pub success_lift_fraction: f64,
    /// Time the target may be off a pad during the lift and hold before the trial stops early
    /// (and is judged then), s.
    pub contact_loss_time: f64,
    /// Transit duration as a multiple of the joints' speed-limited travel time along the
    /// transit path (at least [`Self::min_transit`]).
    pub transit_time_factor: f64,
    /// How long the close may run beyond a full stroke at the 2F-85's closing speed, s.
    pub close_time_margin: f64,
}

impl Default for TrialConfig {
    fn default() -> Self {
        TrialConfig {
            lift_height: 0.10,
            hold_time: 2.0,
            collision_force: 5.0,
            push_distance: 0.005,
            approach_time: 1.5,
            pre_close_settle: 0.2,
            lift_time: 1.0,
            unstable_speed: 2.0,
            transit_clearance: 0.005,
            transit_check_step: 0.02,
            hover_clearance: 0.05,
            path_step: 0.005,
            max_path_jump: 0.3,
            settle_time: 0.1,
            min_transit: 0.4,
            approach_distance: g::APPROACH_DISTANCE,
            preshape_margin: g::PRESHAPE_MARGIN,
            success_lift_fraction: 0.5,
            contact_loss_time: 0.1,
            transit_time_factor: 2.0,
            close_time_margin: 0.3,
        }
    }
}

/// Whether the lower bound of a range is included.
#[derive(Clone, Copy)]
enum Low {
    Open,
    Closed,
}

impl TrialConfig {
    /// Checks that every field is finite and within its range; the error names the field and
    /// its value.
    pub fn validate(&self) -> Result<()> {
        use Low::{Closed, Open};
        let pi = std::f64::consts::PI;
        let fields: [(&str, f64, Low, f64, f64, &str); 21] = [
            ("lift_height", self.lift_height, Open, 0.0, 1.0, "m"),
            ("hold_time", self.hold_time, Closed, 0.0, 60.0, "s"),
            ("collision_force", self.collision_force, Open, 0.0, 1000.0, "N"),
            ("push_distance", self.push_distance, Open, 0.0, 1.0, "m"),
            ("approach_time", self.approach_time, Open, 0.0, 60.0, "s"),
            ("pre_close_settle", self.pre_close_settle, Closed, 0.0, 60.0, "s"),
            ("lift_time", self.lift_time, Open, 0.0, 60.0, "s"),
            ("unstable_speed", self.unstable_speed, Open, 0.0, 1000.0, "m/s"),
            ("transit_clearance", self.transit_clearance, Closed, 0.0, 0.1, "m"),
            ("transit_check_step", self.transit_check_step, Open, 0.0, pi, "rad"),
            ("hover_clearance", self.hover_clearance, Closed, 0.0, 1.0, "m"),
            ("path_step", self.path_step, Open, 0.0, 0.1, "m"),
            ("max_path_jump", self.max_path_jump, Open, 0.0, pi, "rad"),
            ("settle_time", self.settle_time, Closed, 0.0, 10.0, "s"),
            ("min_transit", self.min_transit, Open, 0.0, 60.0, "s"),
            ("approach_distance", self.approach_distance, Closed, 0.0, 0.5, "m"),
            ("preshape_margin", self.preshape_margin, Closed, 0.0, g::STROKE, "m"),
            ("success_lift_fraction", self.success_lift_fraction, Open, 0.0, 1.0, ""),
            ("contact_loss_time", self.contact_loss_time, Closed, 0.0, 10.0, "s"),
            ("transit_time_factor", self.transit_time_factor, Closed, 1.0, 100.0, ""),
            ("close_time_margin", self.close_time_margin, Closed, 0.0, 10.0, "s"),
        ];
        for (name, v, low, lo, hi, unit) in fields {
            let what = || format!("trial config field `{name}`");
            if !v.is_finite() {
                return Err(TwinError::invalid(what(), format!("{v} is not finite")));
            }
            let (above, bracket) = match low {
                Open => (v > lo, '('),
                Closed => (v >= lo, '['),
            };
            if !above || v > hi {
                let u = if unit.is_empty() { String::new() } else { format!(" {unit}") };
                return Err(TwinError::invalid(what(), format!("{v}{u} is outside {bracket}{lo}, {hi}]{u}")));
            }
        }
        Ok(())
    }

    /// Reads a JSON [`TrialConfig`] and validates it; errors name the file.
    pub fn read(path: &Path) -> Result<TrialConfig> {
        let text = std::fs::read_to_string(path).map_err(|e| TwinError::io(path, e))?;
        let c: TrialConfig = serde_json::from_str(&text).map_err(|e| TwinError::parse(path, e.to_string()))?;
        c.validate().map_err(|e| TwinError::parse(path, e.to_string()))?;
        Ok(c)
    }

    /// The opening the fingers approach with for a grasp of `width` (m): `width` +
    /// [`Self::preshape_margin`], or `None` when that exceeds the stroke (as
    /// [`crate::gripper::preshape_opening`] with this margin).
    pub fn preshape_opening(&self, width: f64) -> Option<f64> {
        let open = width + self.preshape_margin;
        (width.is_finite() && width > 0.0 && open <= g::STROKE + 1e-9).then_some(open.min(g::STROKE))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_matches_the_grasp_stage() {
        let c = TrialConfig::default();
        c.validate().unwrap();
        for w in [0.0, 0.02, 0.06, 0.075, 0.076, 0.085, f64::NAN] {
            assert_eq!(c.preshape_opening(w), g::preshape_opening(w), "width {w}");
        }
    }

    #[test]
    fn json_fills_defaults_and_rejects_unknown_fields() {
        let c: TrialConfig = serde_json::from_str(r#"{"lift_height": 0.05}"#).unwrap();
        assert_eq!(c, TrialConfig { lift_height: 0.05, ..TrialConfig::default() });
        let e = serde_json::from_str::<TrialConfig>(r#"{"lift_hieght": 0.05}"#).unwrap_err().to_string();
        assert!(e.contains("unknown field `lift_hieght`"), "{e}");
        let text = serde_json::to_string(&TrialConfig::default()).unwrap();
        assert_eq!(serde_json::from_str::<TrialConfig>(&text).unwrap(), TrialConfig::default());
    }

    #[test]
    fn validate_names_the_field_and_value() {
        let e = TrialConfig { lift_time: 0.0, ..TrialConfig::default() }.validate().unwrap_err().to_string();
        assert_eq!(e, "invalid trial config field `lift_time`: 0 s is outside (0, 60] s");
        let e = TrialConfig { hold_time: f64::NAN, ..TrialConfig::default() }.validate().unwrap_err().to_string();
        assert_eq!(e, "invalid trial config field `hold_time`: NaN is not finite");
        TrialConfig { hold_time: 0.0, transit_clearance: 0.0, ..TrialConfig::default() }.validate().unwrap();
        // A transit faster than the joints' speed limits allow is refused.
        let e = TrialConfig { transit_time_factor: 0.5, ..TrialConfig::default() }.validate().unwrap_err().to_string();
        assert!(e.contains("`transit_time_factor`: 0.5 is outside [1, 100]"), "{e}");
    }
}
