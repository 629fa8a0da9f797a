//! The Robotiq 2F-85 as it is executed: one geometry for the grasp stage's executability check
//! ([`SweptGripper`]) and for the twin's MuJoCo model (`twin::gripper` re-exports these figures),
//! and the execution protocol both assume (pre-grasp offset, preshape).
//!
//! # Frame (the executed gripper's)
//! Origin at the centre of the mounting face on the robot flange, x = approach (out of the
//! flange), y = closing axis (left finger at −y, right at +y), z = x × y. The fingertips lie at
//! x = [`TIP_X`].
//!
//! # How a grasp row maps onto it
//! A grasp row (graspnetAPI layout and meaning, [`super::gripper`]) with rotation R, translation
//! t and depth d is executed with this gripper's frame at rotation R and origin t − ([`TIP_X`] −
//! d)·x: the fingertips reach d past the grasp point. Before the approach the fingers open to the
//! row's width + [`PRESHAPE_MARGIN`] (a row whose width plus that margin exceeds [`STROKE`] is not
//! executable); the gripper starts [`APPROACH_DISTANCE`] behind the grasp pose along x and moves
//! straight to it. Part by part (grasp frame, m):
//!
//! | | graspnetAPI's row ([`super::Gripper`]) | the executed 2F-85 |
//! |---|---|---|
//! | fingertips | x = d | x = d |
//! | contact | first surface on the fingertip line x = d, z = 0 | anywhere on the pads, x ∈ [d − [`PAD_LENGTH`], d], \|z\| ≤ [`PAD_WIDTH`]/2 |
//! | fingers | x ∈ (−0.02, d), 10 mm thick, 20 mm high | pads 4 mm + links 8 mm thick, 22 mm wide, x ∈ [d − 0.058, d] |
//! | palm | x ∈ (−0.03, −0.02], as wide as the fingers | knuckle housing 60 × 40 mm at x ≤ d − 0.058, then the Ø 75 mm base at x ≤ d − 0.088 |
//! | width | opening of the row, ≤ 85 mm | opens to width + 10 mm on the approach (≤ the 85 mm stroke), then closes until it holds |
//! | approach | none checked | swept 0.10 m along −x, every part inflated by [`CHECK_CLEARANCE`] |
//!
//! # The parts (gripper frame, m)
//!
//! | part | extent | source |
//! |---|---|---|
//! | base (housing + coupling) | cylinder along x, 0 … [`BASE_LENGTH`], radius [`BASE_RADIUS`] | Ø 75 mm, manual's dimension drawing |
//! | palm (knuckle housing) | box, x ∈ [`PALM_X`] − 2·[`PALM_HALF`]₀ … [`PALM_X`], half extents [`PALM_HALF`] | dimension drawing, rounded |
//! | finger link | x ∈ [`PALM_X`] … [`TIP_X`], [`FINGER_THICKNESS`] behind the pad, [`PAD_WIDTH`] across | |
//! | pad | x ∈ [`TIP_X`] − [`PAD_LENGTH`] … [`TIP_X`], [`PAD_THICKNESS`] thick, [`PAD_WIDTH`] across | 37.5 × 22 mm (Menagerie `pad_box1/2`) |
//!
//! Stroke 85 mm, grip force 20–235 N, closing speed 20–150 mm/s, mass 0.925 kg: Robotiq 2F-85/2F-140
//! instruction manual, §6 specifications; flange-to-fingertip ≈ 0.163 m with the fingers open.
use glam::{Mat3, Vec3};

/// Full stroke: opening between the pads when fully open, m.
pub const STROKE: f64 = 0.085;
/// Distance from the mounting face to the fingertips along the approach, m.
pub const TIP_X: f64 = 0.163;
/// Pad length along the approach, m.
pub const PAD_LENGTH: f64 = 0.0375;
/// Pad extent across the fingers (gripper z), m.
pub const PAD_WIDTH: f64 = 0.022;
/// Pad (rubber) thickness along the closing axis, m.
pub const PAD_THICKNESS: f64 = 0.004;
/// Finger (link behind the pad) thickness along the closing axis, m.
pub const FINGER_THICKNESS: f64 = 0.008;
/// Base (housing + coupling) radius, m.
pub const BASE_RADIUS: f64 = 0.0375;
/// Length of the cylindrical base along the approach, m.
pub const BASE_LENGTH: f64 = 0.075;
/// Where the finger links start along the approach (the palm's front face), m.
pub const PALM_X: f64 = 0.105;
/// Half extents of the knuckle housing between the base and the fingers, m.
pub const PALM_HALF: [f64; 3] = [0.015, 0.03, 0.02];
/// Distance of the pre-grasp pose behind the grasp pose along the approach, m.
pub const APPROACH_DISTANCE: f64 = 0.10;
/// Extra opening beyond the grasp width while approaching, m (5 mm a side).
pub const PRESHAPE_MARGIN: f64 = 0.01;
/// Clearance by which the executability check inflates every part, m.
pub const CHECK_CLEARANCE: f64 = 0.003;

/// The opening the fingers approach with for a grasp of `width` (m), or `None` when the
/// preshape exceeds the stroke (the grasp is not executable).
pub fn preshape_opening(width: f64) -> Option<f64> {
    let open = width + PRESHAPE_MARGIN;
    (width.is_finite() && width > 0.0 && open <= STROKE + 1e-9).then_some(open.min(STROKE))
}

/// An axis-aligned box in a grasp frame, m.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Slab {
    lo: Vec3,
    hi: Vec3,
}

impl Slab {
    fn contains(&self, p: Vec3) -> bool {
        p.cmpge(self.lo).all() && p.cmple(self.hi).all()
    }
    fn corners(&self) -> [Vec3; 8] {
        std::array::from_fn(|k| {
            Vec3::new(
                if k & 1 == 0 { self.lo.x } else { self.hi.x },
                if k & 2 == 0 { self.lo.y } else { self.hi.y },
                if k & 4 == 0 { self.lo.z } else { self.hi.z },
            )
        })
    }
}

/// The volume the 2F-85 sweeps on its approach to one grasp, in that grasp's frame (graspnetAPI
/// axes, origin at the grasp point, fingertips at x = depth): every part, opened to the
/// preshape and inflated by a clearance, extended backwards by [`APPROACH_DISTANCE`] (each part
/// moves straight along x, so its swept volume is the part stretched along −x).
#[derive(Debug, Clone, PartialEq)]
pub struct SweptGripper {
    slabs: Vec<Slab>,
    /// Base cylinder: x range and radius.
    base_x: [f32; 2],
    base_radius: f32,
}

impl SweptGripper {
    /// The swept volume for a grasp of `width` and `depth` (m) with `clearance` (m), or `None`
    /// when the preshape exceeds the stroke.
    pub fn new(width: f32, depth: f32, clearance: f32) -> Option<SweptGripper> {
        let open = preshape_opening(width as f64)? as f32;
        let c = clearance;
        let back = APPROACH_DISTANCE as f32;
        // Executed frame x → grasp frame x.
        let shift = depth - TIP_X as f32;
        let x = |v: f64| v as f32 + shift;
        let slab = |x0: f32, x1: f32, y0: f32, y1: f32, hz: f32| Slab {
            lo: Vec3::new(x0 - back - c, y0 - c, -hz - c),
            hi: Vec3::new(x1 + c, y1 + c, hz + c),
        };
        let (half, pad, finger) = (0.5 * open, PAD_THICKNESS as f32, FINGER_THICKNESS as f32);
        let hz = 0.5 * PAD_WIDTH as f32;
        let mut slabs =
            vec![slab(x(PALM_X - 2.0 * PALM_HALF[0]), x(PALM_X), -PALM_HALF[1] as f32, PALM_HALF[1] as f32, PALM_HALF[2] as f32)];
        for side in [-1.0f32, 1.0] {
            let (a, b) = (side * half, side * (half + pad));
            let (f0, f1) = (side * (half + pad), side * (half + pad + finger));
            slabs.push(slab(x(TIP_X - PAD_LENGTH), x(TIP_X), a.min(b), a.max(b), hz));
            slabs.push(slab(x(PALM_X), x(TIP_X), f0.min(f1), f0.max(f1), hz));
        }
        Some(SweptGripper { slabs, base_x: [x(0.0) - back - c, x(BASE_LENGTH) + c], base_radius: BASE_RADIUS as f32 + c })
    }

    /// Whether a point given in the grasp frame lies in the swept volume.
    pub fn contains(&self, p: Vec3) -> bool {
        (p.x >= self.base_x[0] && p.x <= self.base_x[1] && p.y * p.y + p.z * p.z <= self.base_radius * self.base_radius)
            || self.slabs.iter().any(|s| s.contains(p))
    }

    /// The distance from the grasp point within which every point of the volume lies, m.
    pub fn bounding_radius(&self) -> f32 {
        let slab_r = self.slabs.iter().flat_map(|s| s.corners()).map(Vec3::length).fold(0.0, f32::max);
        let base_r = self.base_x.iter().map(|x| (x * x + self.base_radius * self.base_radius).sqrt()).fold(0.0, f32::max);
        slab_r.max(base_r)
    }

    /// The lowest height of the swept volume above a plane `normal · p + offset = 0` (unit
    /// normal, up), for the grasp at `rotation` (grasp → world) and `translation` (world), m.
    /// Exact: a box's lowest point is a corner, a cylinder's lies on one of its end circles.
    pub fn lowest_height(&self, rotation: &Mat3, translation: Vec3, normal: Vec3, offset: f32) -> f32 {
        let height = |p: Vec3| normal.dot(*rotation * p + translation) + offset;
        let slabs = self.slabs.iter().flat_map(|s| s.corners()).map(height).fold(f32::INFINITY, f32::min);
        let axis = rotation.x_axis;
        let across = (1.0 - normal.dot(axis).powi(2)).max(0.0).sqrt();
        let base =
            self.base_x.iter().map(|&x| height(Vec3::new(x, 0.0, 0.0)) - self.base_radius * across).fold(f32::INFINITY, f32::min);
        slabs.min(base)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn preshape_beyond_the_stroke_is_not_executable() {
        assert!((preshape_opening(0.05).unwrap() - 0.06).abs() < 1e-12);
        assert!(preshape_opening(0.076).is_none());
        assert!(SweptGripper::new(0.08, 0.02, 0.003).is_none());
        assert!(preshape_opening(f64::NAN).is_none());
    }

    #[test]
    fn sweep_covers_the_fingers_path_and_not_the_closing_gap() {
        let (w, d) = (0.05f32, 0.02f32);
        let s = SweptGripper::new(w, d, 0.003).unwrap();
        let y_pad = 0.5 * (w + PRESHAPE_MARGIN as f32) + 0.002; // inside the right pad
        // Between the pads, at the grasp: free.
        assert!(!s.contains(Vec3::new(0.0, 0.0, 0.0)));
        assert!(!s.contains(Vec3::new(d - 0.001, 0.5 * w - 0.002, 0.0)));
        // In the pad at the grasp pose and 9 cm behind it (passed through on the approach).
        assert!(s.contains(Vec3::new(d - 0.01, y_pad, 0.0)));
        assert!(s.contains(Vec3::new(d - 0.09, y_pad, 0.0)));
        // In front of the fingertips beyond the clearance: never reached.
        assert!(!s.contains(Vec3::new(d + 0.004, y_pad, 0.0)));
        // Beside the pad beyond its 22 mm width + clearance: free.
        assert!(!s.contains(Vec3::new(d - 0.01, y_pad, 0.015)));
        // On the base axis far behind the grasp point (base: 0.163−0.075 … 0.163 behind the tips).
        assert!(s.contains(Vec3::new(d - TIP_X as f32 + 0.01, 0.0, 0.0)));
        assert!(s.contains(Vec3::new(d - TIP_X as f32 - 0.09, 0.03, 0.0)));
        assert!(!s.contains(Vec3::new(d - TIP_X as f32 - 0.11, 0.0, 0.0)));
        assert!(s.bounding_radius() > (TIP_X + APPROACH_DISTANCE) as f32 - d);
    }

    #[test]
    fn lowest_height_of_a_top_down_grasp_is_its_fingertips() {
        // Approach straight down (gripper x = world −z) to a grasp point 5 cm above the desk.
        let r = Mat3::from_cols(Vec3::NEG_Z, Vec3::Y, Vec3::X);
        let (w, d, c) = (0.04f32, 0.02f32, 0.003f32);
        let s = SweptGripper::new(w, d, c).unwrap();
        let low = s.lowest_height(&r, Vec3::new(0.0, 0.0, 0.05), Vec3::Z, 0.0);
        assert!((low - (0.05 - d - c)).abs() < 1e-6, "{low}");
        // Horizontal approach at 3 cm: the Ø 75 mm base hangs 3.75 cm + clearance below its axis.
        let r = Mat3::from_cols(Vec3::X, Vec3::Y, Vec3::Z);
        let low = s.lowest_height(&r, Vec3::new(0.0, 0.0, 0.03), Vec3::Z, 0.0);
        assert!((low - (0.03 - BASE_RADIUS as f32 - c)).abs() < 1e-6, "{low}");
    }
}
