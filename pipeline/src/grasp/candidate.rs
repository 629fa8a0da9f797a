//! Judging one candidate grasp: the held run and width, collisions, the contacts and their force
//! closure, and the executed gripper's approach.
use super::gripper::{Grasp, GripperRegion};
use super::{GraspConfig, GraspScene, Rejection, closure, robotiq};
use glam::{Mat3, Vec3};

/// A scene point in a candidate's (un-centred) gripper frame.
#[derive(Debug, Clone, Copy)]
pub(super) struct Local {
    pub(super) p: Vec3,
    pub(super) index: u32,
}

/// Judges one candidate on points already in its gripper frame (grasp point at the origin,
/// before centring). Returns the grasp in that frame's terms: the y shift of the centre, width,
/// the label's μ_min and contacts (gripper frame) with their normals (world frame), and what the
/// executed pads hold.
pub(super) struct Judged {
    shift_y: f32,
    width: f32,
    /// The unquantised friction the pad contacts need (the rank's).
    pub(super) mu_required: f32,
    /// graspnetAPI's label: the grid μ at which the fingertip-line contacts are in force closure.
    mu_min: f32,
    /// Distance along the approach from the pad contact nearer the fingertips to the tips, m.
    pub(super) tip_distance: f32,
    contacts: [Vec3; 2],
    normals_world: [Vec3; 2],
}

/// Accumulates the points of one finger's contact patch: those within the contact band of the
/// first surface the finger meets (the lowest y for the left finger, the highest for the right).
#[derive(Default)]
struct Patch {
    sum: Vec3,
    normal: Vec3,
    count: u32,
}

impl Patch {
    fn add(&mut self, q: Vec3, n: Vec3, face: Vec3) {
        self.sum += q;
        self.normal += if n.dot(face) < 0.0 { -n } else { n };
        self.count += 1;
    }
    /// Centroid (gripper frame) and unit normal (world frame), when the patch has a usable normal.
    fn contact(&self) -> Option<(Vec3, Vec3)> {
        (self.count > 0 && self.normal.length_squared() >= 1e-12).then(|| (self.sum / self.count as f32, self.normal.normalize()))
    }
}

/// The contacts of both fingers among `pts` (gripper-frame position, world normal), each finger
/// touching the points within `band` of the extreme y on its side; `None` when a side has none.
fn contact_pair(pts: &[(Vec3, Vec3)], band: f32, closing: Vec3) -> Option<[(Vec3, Vec3); 2]> {
    let lo = pts.iter().map(|p| p.0.y).fold(f32::INFINITY, f32::min);
    let hi = pts.iter().map(|p| p.0.y).fold(f32::NEG_INFINITY, f32::max);
    let (mut left, mut right) = (Patch::default(), Patch::default());
    for &(q, n) in pts {
        if q.y <= lo + band {
            left.add(q, n, -closing);
        }
        if q.y >= hi - band {
            right.add(q, n, closing);
        }
    }
    Some([left.contact()?, right.contact()?])
}

/// Points whose normal is within acos of this of perpendicular to the closing axis are not used
/// to find where the fingertip line meets the surface (their tangent planes run along it; such a
/// contact would need μ > 10 anyway).
const MIN_LINE_COSINE: f32 = 0.1;

pub(super) fn judge(
    scene: &GraspScene,
    local: &[Local],
    own: u32,
    rotation: &Mat3,
    depth: f32,
    cfg: &GraspConfig,
) -> std::result::Result<Judged, Rejection> {
    let (lo, hi) = held_run(scene, local, own, depth, cfg)?;
    let width = hi - lo + cfg.width_margin;
    if width > cfg.gripper.max_width {
        return Err(Rejection::TooWide);
    }
    let c = 0.5 * (lo + hi);
    let (on_line, on_pads) = points_between(scene, local, own, c, width, depth, cfg)?;
    let to_grip = rotation.transpose();
    let closing = rotation.y_axis;
    let need =
        |pair: &[(Vec3, Vec3); 2]| closure::required_friction(pair[0].0, to_grip * pair[0].1, pair[1].0, to_grip * pair[1].1);
    let crossings = line_crossings(&on_line, &to_grip, depth, width);
    let label = contact_pair(&crossings, cfg.contact_band, closing).ok_or(Rejection::NoContact)?;
    let pads = contact_pair(&on_pads, cfg.contact_band, closing).ok_or(Rejection::NoContact)?;
    let mu_label = need(&label).ok_or(Rejection::NoContact)?;
    let mu_pads = need(&pads).ok_or(Rejection::NoContact)?;
    let mu_min = closure::quantise_mu(mu_label, &cfg.mu_grid).ok_or(Rejection::NoForceClosure)?;
    Ok(Judged {
        shift_y: c,
        width,
        mu_required: mu_pads,
        mu_min,
        tip_distance: depth - pads[0].0.x.max(pads[1].0.x),
        contacts: [label[0].0, label[1].0],
        normals_world: [label[0].1, label[1].1],
    })
}

/// The y extent (gripper frame, before centring) of the run of the object's points between the
/// fingers that the grasp holds: runs split at gaps a finger fits in, the one at the grasp point
/// (or the two around it).
fn held_run(
    scene: &GraspScene,
    local: &[Local],
    own: u32,
    depth: f32,
    cfg: &GraspConfig,
) -> std::result::Result<(f32, f32), Rejection> {
    let g = &cfg.gripper;
    let mut ys: Vec<f32> = local
        .iter()
        .filter(|l| scene.labels[l.index as usize] == own && l.p.x > -g.depth_base && l.p.x < depth && l.p.y.abs() <= g.max_width)
        .map(|l| l.p.y)
        .collect();
    if ys.is_empty() {
        return Err(Rejection::Empty);
    }
    ys.sort_by(f32::total_cmp);
    let gap = g.finger_width + cfg.width_margin;
    let mut runs: Vec<(f32, f32)> = vec![(ys[0], ys[0])];
    for &y in &ys[1..] {
        let last = runs.last_mut().expect("runs is non-empty");
        if y - last.1 >= gap { runs.push((y, y)) } else { last.1 = y }
    }
    Ok(match runs.iter().position(|r| r.1 >= 0.0) {
        Some(i) if runs[i].0 <= 0.0 => runs[i],
        Some(0) => runs[0],
        Some(i) => (runs[i - 1].0, runs[i].1),
        None => *runs.last().expect("runs is non-empty"),
    })
}

/// Points in the gripper frame with their normals in the world frame.
type OrientedPoints = Vec<(Vec3, Vec3)>;

/// Centres the points on `c` and sorts them against the gripper of `width`: the object's points
/// near the fingertip line and on the pads (centred position, world normal); a collision beyond
/// the tolerance or too few of the object's points between the fingers is a rejection.
fn points_between(
    scene: &GraspScene,
    local: &[Local],
    own: u32,
    c: f32,
    width: f32,
    depth: f32,
    cfg: &GraspConfig,
) -> std::result::Result<(OrientedPoints, OrientedPoints), Rejection> {
    let g = &cfg.gripper;
    let pad_start = depth - robotiq::PAD_LENGTH as f32;
    let r2 = cfg.contact_radius * cfg.contact_radius;
    let mut collisions = 0usize;
    let mut inside = 0usize;
    let mut on_line: OrientedPoints = Vec::new();
    let mut on_pads: OrientedPoints = Vec::new();
    for l in local {
        let q = Vec3::new(l.p.x, l.p.y - c, l.p.z);
        let i = l.index as usize;
        let mine = scene.labels[i] == own;
        // The fingertip line x = depth, z = 0 (it may pass just beyond the fingers' x range).
        if mine && q.y.abs() <= 0.5 * width && (q.x - depth).powi(2) + q.z * q.z <= r2 {
            on_line.push((q, scene.normals[i]));
        }
        match g.region(q, width, depth) {
            None => {}
            Some(GripperRegion::Closing) => {
                if !mine {
                    collisions += 1;
                } else {
                    inside += 1;
                    if q.x >= pad_start {
                        on_pads.push((q, scene.normals[i]));
                    }
                }
            }
            Some(_) => collisions += 1,
        }
        if collisions > cfg.collision_tolerance {
            return Err(Rejection::Collision);
        }
    }
    if inside < cfg.min_points_between {
        return Err(Rejection::Empty);
    }
    Ok((on_line, on_pads))
}

/// Where each point's tangent plane crosses the fingertip line: the surface the line meets
/// (points on the line, world normals).
fn line_crossings(on_line: &[(Vec3, Vec3)], to_grip: &Mat3, depth: f32, width: f32) -> Vec<(Vec3, Vec3)> {
    on_line
        .iter()
        .filter_map(|&(q, n)| {
            let m = *to_grip * n;
            let y = q.y - (m.x * (depth - q.x) - m.z * q.z) / m.y;
            (m.y.abs() >= MIN_LINE_COSINE && y.abs() <= 0.5 * width).then_some((Vec3::new(depth, y, 0.0), n))
        })
        .collect()
}

/// Judges one explicit candidate: grasp point `t` (world, m), gripper→world `rotation` (columns
/// approach, closing, height) and `depth` (m), for object `object_id`, against every scene point.
/// On success the grasp is centred on what it holds (so its translation may move along the
/// closing axis) and scored.
pub fn evaluate_candidate(
    scene: &GraspScene,
    object_id: u32,
    t: Vec3,
    rotation: Mat3,
    depth: f32,
    cfg: &GraspConfig,
) -> std::result::Result<Grasp, Rejection> {
    let to_grip = rotation.transpose();
    let local: Vec<Local> = scene
        .points
        .iter()
        .enumerate()
        .map(|(i, &p)| Local { p: to_grip * (p - t), index: i as u32 })
        .filter(|l| l.p.z.abs() < 0.5 * cfg.gripper.height)
        .collect();
    let j = judge(scene, &local, object_id, &rotation, depth, cfg)?;
    let grasp = finish(&j, object_id, t, rotation, depth, cfg);
    if !executable(scene, &grasp, cfg) {
        return Err(Rejection::ApproachCollision);
    }
    Ok(grasp)
}

/// Whether the executed 2F-85, opened to the preshape and inflated by
/// [`robotiq::CHECK_CLEARANCE`], passes from the pre-grasp offset to `grasp` without more than
/// [`GraspConfig::collision_tolerance`] scene points inside it and without dipping below the
/// scene's support plane (when known). Only the cloud is consulted, never the truth.
pub fn executable(scene: &GraspScene, grasp: &Grasp, cfg: &GraspConfig) -> bool {
    let Some(swept) = robotiq::SweptGripper::new(grasp.width, grasp.depth, robotiq::CHECK_CLEARANCE as f32) else {
        return false;
    };
    if let Some((n, d)) = scene.support
        && swept.lowest_height(&grasp.rotation, grasp.translation, n, d) < 0.0
    {
        return false;
    }
    let r2 = swept.bounding_radius().powi(2);
    let to_grip = grasp.rotation.transpose();
    let mut hits = 0usize;
    for &p in &scene.points {
        let d = p - grasp.translation;
        if d.length_squared() <= r2 && swept.contains(to_grip * d) {
            hits += 1;
            if hits > cfg.collision_tolerance {
                return false;
            }
        }
    }
    true
}

pub(super) fn finish(j: &Judged, object_id: u32, t: Vec3, rotation: Mat3, depth: f32, cfg: &GraspConfig) -> Grasp {
    let centre = t + rotation.y_axis * j.shift_y;
    let shift = Vec3::new(0.0, j.shift_y, 0.0);
    Grasp {
        score: closure::score_from_mu(j.mu_min),
        width: j.width,
        height: cfg.gripper.height,
        depth,
        rotation,
        translation: centre,
        object_id,
        mu_min: j.mu_min,
        contacts: [rotation * (j.contacts[0] + shift) + t, rotation * (j.contacts[1] + shift) + t],
        contact_normals: j.normals_world,
    }
}
