//! Predicting the grasps of a scene: candidates from seeds, views, angles and depths, then rank,
//! NMS and the executability check per object.
use super::candidate::{Local, finish, judge};
use super::gripper::{Grasp, rotation_from_approach};
use super::{GraspConfig, GraspPrediction, GraspScene, ObjectReport, RejectionCounts, executable, nms, sampling};
use crate::error::{PipelineError, Result};
use glam::Vec3;
use rayon::prelude::*;

/// A grasp that passed the cloud tests, with what its rank needs.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    grasp: Grasp,
    /// The unquantised friction its pad contacts need.
    mu_required: f32,
    /// Distance from the contact nearer the fingertips to the tips, m.
    tip_distance: f32,
}

/// Candidate grasps of one seed that pass every test but the executability check, and the
/// rejection tally.
fn seed_grasps(
    scene: &GraspScene,
    own: u32,
    seed: usize,
    n_out: Vec3,
    views: &[Vec3],
    near: &[u32],
    cfg: &GraspConfig,
) -> (Vec<Candidate>, RejectionCounts, u64) {
    let g = &cfg.gripper;
    let t = scene.points[seed];
    let angles = sampling::inplane_angles(cfg.angles);
    let d_max = cfg.depths.iter().copied().fold(f32::MIN, f32::max);
    let x_min = -(g.depth_base + g.finger_width);
    let r_yz = g.max_width + 0.5 * cfg.width_margin + g.finger_width;
    let r2 = r_yz * r_yz + 0.25 * g.height * g.height;
    let mut out = Vec::new();
    let mut rej = RejectionCounts::default();
    let mut count = 0u64;
    let mut view_pts: Vec<(f32, f32, f32, u32)> = Vec::with_capacity(near.len());
    let mut local: Vec<Local> = Vec::with_capacity(near.len());
    let down = -scene.support.map_or(Vec3::Z, |(n, _)| n);
    let dirs = sampling::approach_directions(views, n_out, cfg.max_view_angle, down, cfg.top_view_angle);
    for &a in &dirs {
        let base = rotation_from_approach(a, 0.0);
        view_pts.clear();
        for &i in near {
            let d = scene.points[i as usize] - t;
            let x = d.dot(base.x_axis);
            if x <= x_min || x > d_max + cfg.contact_radius {
                continue;
            }
            let (u, v) = (d.dot(base.y_axis), d.dot(base.z_axis));
            if u * u + v * v <= r2 {
                view_pts.push((x, u, v, i));
            }
        }
        for &ang in &angles {
            let rotation = rotation_from_approach(a, ang);
            let (s, c) = ang.sin_cos();
            local.clear();
            for &(x, u, v, i) in &view_pts {
                let z = -s * u + c * v;
                if z.abs() < 0.5 * g.height {
                    local.push(Local { p: Vec3::new(x, c * u + s * v, z), index: i });
                }
            }
            for &depth in &cfg.depths {
                count += 1;
                match judge(scene, &local, own, &rotation, depth, cfg) {
                    Ok(j) => out.push(Candidate {
                        grasp: finish(&j, own, t, rotation, depth, cfg),
                        mu_required: j.mu_required,
                        tip_distance: j.tip_distance,
                    }),
                    Err(r) => rej.add(r),
                }
            }
        }
    }
    (out, rej, count)
}

/// Width of the friction buckets the rank compares first (see [`select_executable`]).
pub const RANK_MU_STEP: f32 = 0.05;

/// The rank key of a candidate (less is better): whether a contact lies within
/// [`GraspConfig::min_tip_distance`] of the fingertips (held by the pads' tip edges), the
/// friction its pad contacts need in buckets of [`RANK_MU_STEP`] (the grasp holds on a more
/// slippery surface), then the distance of the grasp axis (the line through the grasp point
/// along the closing axis) from the object cloud's centroid, m (the lifted object's weight
/// twists the pads less).
fn rank_key(c: &Candidate, centroid: Vec3, cfg: &GraspConfig) -> (bool, u32, f32) {
    let tip_edge = !(c.tip_distance >= cfg.min_tip_distance);
    let bucket = (c.mu_required / RANK_MU_STEP).ceil().max(0.0) as u32;
    let d = centroid - c.grasp.translation;
    let axis = c.grasp.rotation.y_axis;
    (tip_edge, bucket, (d - axis * d.dot(axis)).length())
}

/// One object's grasps in rank order ([`rank_key`], ties by candidate order): each candidate is
/// suppressed when a kept grasp lies within the NMS thresholds (graspnetAPI's rule), else kept
/// when it is [`executable`], until [`GraspConfig::top_k`] are kept. The same set as checking
/// every candidate, then NMS, then top-k, without checking the candidates it would drop. Returns
/// the kept grasps and the number found not executable.
fn select_executable(scene: &GraspScene, cands: Vec<Candidate>, centroid: Vec3, cfg: &GraspConfig) -> (Vec<Grasp>, u64) {
    let keys: Vec<(bool, u32, f32)> = cands.iter().map(|c| rank_key(c, centroid, cfg)).collect();
    let mut order: Vec<usize> = (0..cands.len()).collect();
    order.sort_by(|&i, &j| {
        let (a, b) = (&keys[i], &keys[j]);
        a.0.cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.total_cmp(&b.2)).then(i.cmp(&j))
    });
    let mut kept: Vec<Grasp> = Vec::new();
    let mut blocked = 0u64;
    for i in order {
        if kept.len() >= cfg.top_k {
            break;
        }
        let g = &cands[i].grasp;
        let suppressed = kept
            .iter()
            .any(|k| k.translation.distance(g.translation) < cfg.nms_translation && nms::rotation_angle(k, g) < cfg.nms_rotation);
        if suppressed {
            continue;
        }
        if executable(scene, g, cfg) {
            kept.push(*g);
        } else {
            blocked += 1;
        }
    }
    (kept, blocked)
}

/// Predicts grasps for every object of `scene` (see the module docs). Deterministic: the result
/// does not depend on the number of threads. An object whose cloud is too small, or a scene with
/// no objects, gets no grasps and a reason; bad parameters are errors.
pub fn predict(scene: &GraspScene, cfg: &GraspConfig) -> Result<GraspPrediction> {
    predict_with_progress(scene, cfg, &|_| {}, &|| {})
}

/// [`predict`], reporting progress: `start` gets the number of seed points to sample around
/// before the work begins, and `seed_done` is called (from any worker thread) after each.
pub fn predict_with_progress(
    scene: &GraspScene,
    cfg: &GraspConfig,
    start: &dyn Fn(usize),
    seed_done: &(dyn Fn() + Sync),
) -> Result<GraspPrediction> {
    cfg.validate()?;
    if scene.labels.len() != scene.points.len() || scene.normals.len() != scene.points.len() {
        return Err(PipelineError::invalid("grasp scene", "points, labels and normals differ in length"));
    }
    let ids = scene.object_ids();
    if ids.is_empty() {
        return Ok(GraspPrediction { reason: Some("the scene has no object points".into()), ..Default::default() });
    }
    let views = sampling::fibonacci_views(cfg.views);
    let g = &cfg.gripper;
    let d_max = cfg.depths.iter().copied().fold(f32::MIN, f32::max);
    let x_reach = (g.depth_base + g.finger_width).max(d_max + cfg.contact_radius);
    let r_yz = g.max_width + 0.5 * cfg.width_margin + g.finger_width;
    let radius2 = x_reach * x_reach + r_yz * r_yz + 0.25 * g.height * g.height;

    let (mut reports, jobs) = seed_jobs(scene, &ids, cfg);
    start(jobs.len());
    let results: Vec<(usize, Vec<Candidate>, RejectionCounts, u64)> = jobs
        .par_iter()
        .map(|&(r, id, seed, n_out)| {
            let t = scene.points[seed];
            let near: Vec<u32> =
                (0..scene.points.len() as u32).filter(|&i| scene.points[i as usize].distance_squared(t) <= radius2).collect();
            let (gs, rej, n) = seed_grasps(scene, id, seed, n_out, &views, &near, cfg);
            seed_done();
            (r, gs, rej, n)
        })
        .collect();
    let mut per_object: Vec<Vec<Candidate>> = vec![Vec::new(); reports.len()];
    for (r, gs, rej, n) in results {
        reports[r].candidates += n;
        reports[r].rejected.merge(&rej);
        reports[r].feasible += gs.len() as u64;
        per_object[r].extend(gs);
    }
    let ranked: Vec<(Vec<Grasp>, u64)> = per_object
        .into_par_iter()
        .zip(&reports)
        .map(|(cands, report)| {
            let idx = scene.object_indices(report.object_id);
            let centroid = idx.iter().map(|&i| scene.points[i]).sum::<Vec3>() / idx.len().max(1) as f32;
            select_executable(scene, cands, centroid, cfg)
        })
        .collect();
    let grasps = kept_grasps(&mut reports, ranked);
    let reason = grasps.is_empty().then(|| "no object got a feasible grasp".to_string());
    Ok(GraspPrediction { grasps, objects: reports, reason })
}

/// A seed to sample grasps around: (report index, object id, seed point index, outward normal).
type SeedJob = (usize, u32, usize, Vec3);

/// One report per object (with the reason when its cloud is too small) and the (report, object,
/// seed point, outward normal) jobs of its farthest-point seeds, in a fixed order.
fn seed_jobs(scene: &GraspScene, ids: &[u32], cfg: &GraspConfig) -> (Vec<ObjectReport>, Vec<SeedJob>) {
    let mut reports = Vec::new();
    let mut jobs = Vec::new();
    for &id in ids {
        let idx = scene.object_indices(id);
        let mut report = ObjectReport { object_id: id, points: idx.len(), ..Default::default() };
        if idx.len() < cfg.min_object_points {
            report.reason = Some(format!("only {} points (fewer than {})", idx.len(), cfg.min_object_points));
        } else {
            let pts: Vec<Vec3> = idx.iter().map(|&i| scene.points[i]).collect();
            let centroid = pts.iter().copied().sum::<Vec3>() / pts.len() as f32;
            let seeds = sampling::farthest_point_sampling(&pts, cfg.seeds_per_object);
            report.seeds = seeds.len();
            for s in seeds {
                let i = idx[s];
                let n = scene.normals[i];
                let n_out = if n.dot(scene.points[i] - centroid) < 0.0 { -n } else { n };
                if n_out.length_squared() > 0.5 {
                    jobs.push((reports.len(), id, i, n_out));
                }
            }
        }
        reports.push(report);
    }
    (reports, jobs)
}

/// Records each object's kept grasps and approach collisions in its report (with the reason when
/// it kept none); returns all kept grasps, object by object.
fn kept_grasps(reports: &mut [ObjectReport], ranked: Vec<(Vec<Grasp>, u64)>) -> Vec<Grasp> {
    let mut grasps = Vec::new();
    for (report, (kept, blocked)) in reports.iter_mut().zip(ranked) {
        report.rejected.approach_collision += blocked;
        report.kept = kept.len();
        if kept.is_empty() && report.reason.is_none() {
            let r = &report.rejected;
            report.reason = Some(format!(
                "all {} candidates rejected (too wide {}, collision {}, empty {}, no contact {}, no force closure {}, approach collision {})",
                report.candidates, r.too_wide, r.collision, r.empty, r.no_contact, r.no_force_closure, r.approach_collision
            ));
        }
        grasps.extend(kept);
    }
    grasps
}
