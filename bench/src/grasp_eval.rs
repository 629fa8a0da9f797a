//! Ground-truth evaluation of predicted grasps (it reads the true scene, so it lives in `bench`,
//! never in `pipeline`), and the paper's Table I statistics.
//!
//! # Re-scoring a grasp on the true scene (GraspNet-1Billion's evaluation, on meshes)
//! * collision: the gripper's fingers, palm slab and approach corridor ([`Gripper`] boxes in the
//!   grasp frame) against every true mesh (desk and objects) with parry3d: a box that intersects a
//!   mesh's triangles, or whose centre lies inside a closed mesh, collides;
//! * contacts: each finger closes along the closing axis; rays are cast from its inner face over a
//!   5 × 3 grid of the pad (along approach × height) towards the other finger, and the first hit of
//!   all of them (shortest distance) is where that finger touches, with the true triangle normal.
//!   No hit on a side: the grasp is *empty*; a first hit on another object or the desk: *wrong
//!   object*;
//! * force closure of the two true contacts ([`closure::required_friction`]), giving the true μ*.
//!
//! # AP (graspnetAPI `eval_scene`)
//! Grasps sorted by predicted score; precision@k(μ) = (number of the first k that are
//! collision-free, hold the target and are in force closure at μ) / k for k = 1 … K — missing
//! grasps count as failures, as graspnetAPI divides by k regardless — AP_μ is its mean over k and AP
//! the mean of AP_μ over graspnetAPI's μ list [`AP_MU`] (0.2 … 1.2). graspnetAPI reports AP with
//! K = 50 per scene.
use anyhow::{Context, bail};
use glam::{Mat3, Quat, Vec3};
use parry3d::math::Pose as PPose;
use parry3d::query::{PointQuery, Ray, RayCast};
use parry3d::shape::{Cuboid, TriMesh, TriMeshFlags};
use pipeline::grasp::{Grasp, Gripper, closure};
use scenes::ResolvedScene;
use serde::{Deserialize, Serialize};

/// graspnetAPI's friction coefficients for AP (`list_coe_of_friction`).
pub const AP_MU: [f32; 6] = [0.2, 0.4, 0.6, 0.8, 1.0, 1.2];

/// One true surface: the desk (`id` 0) or an object (its instance id), world frame.
pub struct TruthMesh {
    /// 0 for the desk, otherwise the object's instance id.
    pub id: u32,
    /// Name (`desk` or the object's name).
    pub name: String,
    /// The closed mesh, oriented (so inside tests work).
    pub mesh: TriMesh,
}

/// The true scene as parry3d meshes.
pub struct TruthScene {
    /// Desk first, then the objects in scene order.
    pub meshes: Vec<TruthMesh>,
}

fn parry_mesh(m: &scenes::TriMesh, name: &str) -> anyhow::Result<TriMesh> {
    TriMesh::with_flags(m.positions.clone(), m.indices.clone(), TriMeshFlags::ORIENTED | TriMeshFlags::MERGE_DUPLICATE_VERTICES)
        .map_err(|e| anyhow::anyhow!("mesh of {name}: {e:?}"))
}

impl TruthScene {
    /// The desk and every object of a resolved scene.
    pub fn from_scene(scene: &ResolvedScene) -> anyhow::Result<TruthScene> {
        let mut meshes = vec![TruthMesh { id: 0, name: "desk".into(), mesh: parry_mesh(&scene.desk.mesh(), "desk")? }];
        for o in &scene.objects {
            meshes.push(TruthMesh { id: o.id as u32, name: o.name.clone(), mesh: parry_mesh(&o.world_mesh(), &o.name)? });
        }
        Ok(TruthScene { meshes })
    }
    /// A scene from explicit meshes (world frame), e.g. for tests.
    #[cfg(test)]
    pub fn from_meshes(parts: &[(u32, &str, &scenes::TriMesh)]) -> anyhow::Result<TruthScene> {
        let meshes = parts
            .iter()
            .map(|&(id, name, m)| Ok(TruthMesh { id, name: name.to_string(), mesh: parry_mesh(m, name)? }))
            .collect::<anyhow::Result<_>>()?;
        Ok(TruthScene { meshes })
    }
}

/// What the true scene says about a grasp.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TruthOutcome {
    /// Fingers, palm or approach corridor intersect a true surface.
    Collision,
    /// A finger meets nothing while closing.
    Empty,
    /// A finger first meets the desk or another object.
    WrongObject,
    /// The true contacts are evaluated for force closure (see `mu_required`).
    Contacts,
}

/// The ground-truth evaluation of one grasp.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TruthGrasp {
    /// The outcome.
    pub outcome: TruthOutcome,
    /// μ* = max(tan θ₁, tan θ₂) of the true contacts, when there are two.
    pub mu_required: Option<f32>,
    /// True contact points (left, right), world frame, m.
    pub contacts: Option<[Vec3; 2]>,
}

impl TruthGrasp {
    /// True when the grasp holds its target in force closure with friction `mu`.
    pub fn succeeds_at(&self, mu: f32) -> bool {
        self.outcome == TruthOutcome::Contacts && self.mu_required.is_some_and(|m| m <= mu + 1e-6)
    }
    /// The smallest μ of `grid` at which it succeeds.
    #[cfg(test)]
    pub fn mu_min(&self, grid: &[f32]) -> Option<f32> {
        grid.iter().copied().find(|&m| self.succeeds_at(m))
    }
}

/// The gripper's boxes for a grasp: (centre in the gripper frame, half extents), fingers, palm,
/// approach corridor.
fn gripper_boxes(g: &Gripper, width: f32, depth: f32) -> [(Vec3, Vec3); 4] {
    let half_h = 0.5 * g.height;
    let pad = Vec3::new(0.5 * g.finger_length, 0.5 * g.finger_thickness, half_h);
    let x_pad = depth - 0.5 * g.finger_length;
    let y_f = 0.5 * width + 0.5 * g.finger_thickness;
    let span = 0.5 * width + g.finger_thickness;
    let x_palm = depth - g.finger_length - 0.5 * g.palm_thickness;
    let x_app = depth - g.finger_length - g.palm_thickness - 0.5 * g.approach_clearance;
    [
        (Vec3::new(x_pad, -y_f, 0.0), pad),
        (Vec3::new(x_pad, y_f, 0.0), pad),
        (Vec3::new(x_palm, 0.0, 0.0), Vec3::new(0.5 * g.palm_thickness, span, half_h)),
        (Vec3::new(x_app, 0.0, 0.0), Vec3::new(0.5 * g.approach_clearance, span, half_h)),
    ]
}

fn rotation_quat(r: Mat3) -> Quat {
    Quat::from_mat3(&r).normalize()
}

/// Re-scores `grasp` on the true scene for target object `grasp.object_id` (see the module docs).
pub fn evaluate_grasp(truth: &TruthScene, grasp: &Grasp, gripper: &Gripper) -> anyhow::Result<TruthGrasp> {
    let r = grasp.rotation;
    let q = rotation_quat(r);
    for (centre, half) in gripper_boxes(gripper, grasp.width, grasp.depth) {
        let pose = PPose::from_parts(grasp.to_world(centre), q);
        let cuboid = Cuboid::new(half);
        for m in &truth.meshes {
            let hit = parry3d::query::intersection_test(&pose, &cuboid, &PPose::IDENTITY, &m.mesh)
                .map_err(|_| anyhow::anyhow!("parry3d cannot test a box against {}", m.name))?
                .intersecting;
            if hit || m.mesh.contains_local_point(pose.translation) {
                return Ok(TruthGrasp { outcome: TruthOutcome::Collision, mu_required: None, contacts: None });
            }
        }
    }
    // Close each finger: first hit over a grid of rays from its inner face.
    let half_w = 0.5 * grasp.width;
    let mut found = [None, None];
    for (side, sign) in [(0usize, -1.0f32), (1, 1.0)] {
        let dir = -sign * r.y_axis;
        let mut best: Option<(f32, u32, Vec3, Vec3)> = None;
        for i in 0..5 {
            let x = grasp.depth - gripper.finger_length * (0.1 + 0.2 * i as f32);
            for k in 0..3 {
                let z = gripper.height * 0.5 * (k as f32 - 1.0) * 0.8;
                let origin = grasp.to_world(Vec3::new(x, sign * half_w, z));
                let ray = Ray::new(origin, dir);
                for m in &truth.meshes {
                    if let Some(h) = m.mesh.cast_local_ray_and_get_normal(&ray, grasp.width, false)
                        && best.is_none_or(|b| h.time_of_impact < b.0)
                    {
                        best = Some((h.time_of_impact, m.id, ray.point_at(h.time_of_impact), h.normal));
                    }
                }
            }
        }
        found[side] = best;
    }
    let (Some(a), Some(b)) = (found[0], found[1]) else {
        return Ok(TruthGrasp { outcome: TruthOutcome::Empty, mu_required: None, contacts: None });
    };
    if a.1 != grasp.object_id || b.1 != grasp.object_id {
        return Ok(TruthGrasp { outcome: TruthOutcome::WrongObject, mu_required: None, contacts: Some([a.2, b.2]) });
    }
    let mu = closure::required_friction(a.2, a.3, b.2, b.3);
    Ok(TruthGrasp {
        outcome: if mu.is_some() { TruthOutcome::Contacts } else { TruthOutcome::Empty },
        mu_required: mu,
        contacts: Some([a.2, b.2]),
    })
}

/// GraspNet-style precision and AP of grasps against their truth (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ApReport {
    /// K, the number of top grasps considered.
    pub top_k: usize,
    /// The friction coefficients, [`AP_MU`].
    pub mu: Vec<f32>,
    /// precision\[μ index\]\[k − 1\].
    pub precision: Vec<Vec<f64>>,
    /// AP per μ.
    pub ap_mu: Vec<f64>,
    /// Mean of `ap_mu`.
    pub ap: f64,
}

/// AP of grasps (with their predicted scores) and their truth, over the top `top_k` by predicted
/// score (ties keep input order).
pub fn average_precision(scored: &[(f32, TruthGrasp)], top_k: usize, mu: &[f32]) -> anyhow::Result<ApReport> {
    if top_k == 0 || mu.is_empty() {
        bail!("AP needs top_k ≥ 1 and at least one μ");
    }
    let mut order: Vec<usize> = (0..scored.len()).collect();
    order.sort_by(|&i, &j| scored[j].0.total_cmp(&scored[i].0).then(i.cmp(&j)));
    let precision: Vec<Vec<f64>> = mu
        .iter()
        .map(|&m| {
            let mut hits = 0usize;
            (1..=top_k)
                .map(|k| {
                    if let Some(&i) = order.get(k - 1) {
                        hits += scored[i].1.succeeds_at(m) as usize;
                    }
                    hits as f64 / k as f64
                })
                .collect()
        })
        .collect();
    let ap_mu: Vec<f64> = precision.iter().map(|p| p.iter().sum::<f64>() / top_k as f64).collect();
    let ap = ap_mu.iter().sum::<f64>() / ap_mu.len() as f64;
    Ok(ApReport { top_k, mu: mu.to_vec(), precision, ap_mu, ap })
}

/// The paper's Table I statistics of one object's grasp scores: maximum, mean and (population,
/// NumPy's default) variance of the top 5 and top 10, and how many grasps there are. A statistic
/// over more grasps than exist is `None`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TableStats {
    /// Number of grasps (after NMS).
    pub count: usize,
    /// Highest score.
    pub max: Option<f64>,
    /// Mean of the 5 best scores.
    pub top5_mean: Option<f64>,
    /// Mean of the 10 best scores.
    pub top10_mean: Option<f64>,
    /// Variance of the 5 best scores.
    pub top5_var: Option<f64>,
    /// Variance of the 10 best scores.
    pub top10_var: Option<f64>,
}

/// [`TableStats`] of `scores` (any order).
pub fn table_stats(scores: &[f32]) -> TableStats {
    let mut s: Vec<f64> = scores.iter().map(|&v| v as f64).collect();
    s.sort_by(|a, b| b.total_cmp(a));
    let top = |n: usize| -> (Option<f64>, Option<f64>) {
        if s.len() < n {
            return (None, None);
        }
        let mean = s[..n].iter().sum::<f64>() / n as f64;
        (Some(mean), Some(s[..n].iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64))
    };
    let (top5_mean, top5_var) = top(5);
    let (top10_mean, top10_var) = top(10);
    TableStats { count: s.len(), max: s.first().copied(), top5_mean, top5_var, top10_mean, top10_var }
}

/// The evaluation of one object's grasps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectGraspEval {
    /// Instance id.
    pub object_id: u32,
    /// Name in the scene.
    pub name: String,
    /// Table I statistics of the predicted scores.
    pub table: TableStats,
    /// Grasps per truth outcome: collision, empty, wrong object, with contacts.
    pub collision: usize,
    /// See `collision`.
    pub empty: usize,
    /// See `collision`.
    pub wrong_object: usize,
    /// See `collision`.
    pub with_contacts: usize,
    /// AP over this object's grasps.
    pub ap: ApReport,
}

/// The truth evaluation of a whole prediction: per object and for the scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GraspEval {
    /// Per object, in scene order.
    pub objects: Vec<ObjectGraspEval>,
    /// AP over all grasps of the scene.
    pub scene_ap: ApReport,
    /// The truth of each grasp, in input order.
    pub truth: Vec<TruthGrasp>,
}

/// Evaluates all `grasps` against `scene`'s truth, with AP over the top `top_k` (per object and
/// per scene). Grasps for ids absent from the scene are errors.
pub fn evaluate(scene: &ResolvedScene, grasps: &[Grasp], gripper: &Gripper, top_k: usize) -> anyhow::Result<GraspEval> {
    let truth = TruthScene::from_scene(scene)?;
    use rayon::prelude::*;
    let results: Vec<TruthGrasp> = grasps
        .par_iter()
        .enumerate()
        .map(|(i, g)| {
            if scene.object(g.object_id as u16).is_none() || g.object_id > u16::MAX as u32 {
                bail!("grasp {i} is for object {} which the scene does not have", g.object_id);
            }
            evaluate_grasp(&truth, g, gripper).with_context(|| format!("grasp {i}"))
        })
        .collect::<anyhow::Result<_>>()?;
    let scored: Vec<(f32, TruthGrasp)> = grasps.iter().map(|g| g.score).zip(results.iter().copied()).collect();
    let mut objects = Vec::new();
    for o in &scene.objects {
        let mine: Vec<(f32, TruthGrasp)> =
            grasps.iter().zip(&results).filter(|(g, _)| g.object_id == o.id as u32).map(|(g, t)| (g.score, *t)).collect();
        let count = |oc: TruthOutcome| mine.iter().filter(|(_, t)| t.outcome == oc).count();
        objects.push(ObjectGraspEval {
            object_id: o.id as u32,
            name: o.name.clone(),
            table: table_stats(&mine.iter().map(|m| m.0).collect::<Vec<_>>()),
            collision: count(TruthOutcome::Collision),
            empty: count(TruthOutcome::Empty),
            wrong_object: count(TruthOutcome::WrongObject),
            with_contacts: count(TruthOutcome::Contacts),
            ap: average_precision(&mine, top_k, &AP_MU)?,
        });
    }
    Ok(GraspEval { objects, scene_ap: average_precision(&scored, top_k, &AP_MU)?, truth: results })
}

#[cfg(test)]
mod tests {
    use super::*;
    use pipeline::PointCloud;
    use pipeline::grasp::{GraspConfig, GraspScene, evaluate_candidate, predict, rotation_from_approach};
    use scenes::glassware::{CylindricalCup, Glassware};

    const R: f32 = 0.033;

    fn cup() -> scenes::TriMesh {
        Glassware::CylindricalCup(CylindricalCup { radius_bottom: R, radius_top: R, height: 0.1, wall: 0.003, base: 0.008 })
            .mesh()
    }
    fn desk() -> scenes::TriMesh {
        scenes::scene::box_mesh(Vec3::new(0.0, 0.0, -0.01), Vec3::new(0.3, 0.3, 0.01))
    }
    fn side_grasp(z: f32) -> Grasp {
        Grasp {
            score: 1.0,
            width: 2.0 * R + 0.01,
            height: 0.022,
            depth: 0.04,
            rotation: rotation_from_approach(Vec3::X, 0.0),
            translation: Vec3::new(-R, 0.0, z),
            object_id: 1,
            mu_min: 0.1,
            contacts: [Vec3::ZERO; 2],
            contact_normals: [Vec3::ZERO; 2],
        }
    }

    #[test]
    fn table_stats_match_hand_computed_values() {
        let t = table_stats(&[0.5, 1.0, 0.9, 0.9, 0.8, 0.7, 0.6, 0.6, 0.5, 0.4, 0.3, 0.2]);
        assert_eq!(t.count, 12);
        let close = |a: Option<f64>, b: f64| (a.unwrap() - b).abs() < 1e-6;
        assert!(close(t.max, 1.0));
        assert!(close(t.top5_mean, 0.86));
        assert!(close(t.top5_var, 0.0104));
        assert!(close(t.top10_mean, 0.69));
        // Top 10: squared deviations from 0.69 sum to 0.0961 + 2·0.0441 + 0.0121 + 0.0001 + 2·0.0081 + 2·0.0361 + 0.0841 = 0.369.
        assert!(close(t.top10_var, 0.0369));
        let few = table_stats(&[0.5, 1.0]);
        assert_eq!((few.count, few.max, few.top5_mean), (2, Some(1.0), None));
        assert_eq!(table_stats(&[]).max, None);
    }

    #[test]
    fn ap_matches_hand_computed_precision() {
        let ok = |mu| TruthGrasp { outcome: TruthOutcome::Contacts, mu_required: Some(mu), contacts: None };
        let coll = TruthGrasp { outcome: TruthOutcome::Collision, mu_required: None, contacts: None };
        let scored = [(0.7, ok(0.5)), (0.9, ok(0.15)), (0.8, coll)];
        let ap = average_precision(&scored, 4, &[0.2, 0.6]).unwrap();
        assert!((ap.ap_mu[0] - (1.0 + 0.5 + 1.0 / 3.0 + 0.25) / 4.0).abs() < 1e-9);
        assert!((ap.ap_mu[1] - (1.0 + 0.5 + 2.0 / 3.0 + 0.5) / 4.0).abs() < 1e-9);
        assert!((ap.ap - 0.59375).abs() < 1e-9);
        assert!(average_precision(&scored, 0, &AP_MU).is_err());
    }

    #[test]
    fn true_mesh_rescoring_finds_contacts_collisions_and_empty_grasps() {
        let (c, d) = (cup(), desk());
        let truth = TruthScene::from_meshes(&[(0, "desk", &d), (1, "cup", &c)]).unwrap();
        let g = Gripper::robotiq_2f85();
        let good = evaluate_grasp(&truth, &side_grasp(0.05), &g).unwrap();
        assert_eq!(good.outcome, TruthOutcome::Contacts);
        // The cylinder's normals are radial; the pads' rays hit within a few mm of the equator.
        assert!(good.mu_required.unwrap() < 0.1, "μ* = {:?}", good.mu_required);
        assert!(good.succeeds_at(0.2) && good.mu_min(&AP_MU) == Some(0.2));
        assert_eq!(evaluate_grasp(&truth, &side_grasp(0.004), &g).unwrap().outcome, TruthOutcome::Collision);
        let mut far = side_grasp(0.05);
        far.translation = Vec3::new(0.2, 0.2, 0.2);
        assert_eq!(evaluate_grasp(&truth, &far, &g).unwrap().outcome, TruthOutcome::Empty);
        // A thin plate between the left finger and the cup is met first.
        let plate = scenes::scene::box_mesh(Vec3::new(0.0, -0.0362, 0.05), Vec3::new(0.005, 0.0012, 0.02));
        let truth2 = TruthScene::from_meshes(&[(0, "desk", &d), (1, "cup", &c), (2, "plate", &plate)]).unwrap();
        assert_eq!(evaluate_grasp(&truth2, &side_grasp(0.05), &g).unwrap().outcome, TruthOutcome::WrongObject);
    }

    /// The paper's failure mode: with half the cup missing from the cloud, the predictor keeps
    /// grasps that the full cloud rejects, and the true meshes say they collide.
    #[test]
    fn missing_half_cup_gives_grasps_that_truly_collide() {
        let (c, d) = (cup(), desk());
        let (points, normals): (Vec<Vec3>, Vec<Vec3>) = c.sample_surface(3000, 17).into_iter().unzip();
        let full = PointCloud { points, normals, colors: Vec::new() };
        let keep: Vec<usize> = (0..full.len()).filter(|&i| full.points[i].y < 0.0).collect();
        let half = full.select(&keep);
        let table = PointCloud::from_points(
            (0..=60)
                .flat_map(|i| (0..=60).map(move |j| Vec3::new(-0.12 + 0.004 * i as f32, -0.12 + 0.004 * j as f32, 0.0)))
                .filter(|p| p.truncate().length() > R)
                .collect(),
        );
        let cfg = GraspConfig { seeds_per_object: 16, ..GraspConfig::default() };
        let full_scene = GraspScene::new(&[(1, &full)], &table).unwrap();
        let half_scene = GraspScene::new(&[(1, &half)], &table).unwrap();
        let truth = TruthScene::from_meshes(&[(0, "desk", &d), (1, "cup", &c)]).unwrap();
        let g = cfg.gripper;
        let from_half = predict(&half_scene, &cfg).unwrap().grasps;
        assert!(!from_half.is_empty());
        let mut failure_mode = 0;
        for gr in &from_half {
            let full_says = evaluate_candidate(&full_scene, 1, gr.translation, gr.rotation, gr.depth, &cfg);
            let truth_says = evaluate_grasp(&truth, gr, &g).unwrap();
            if full_says.is_err() && truth_says.outcome == TruthOutcome::Collision {
                failure_mode += 1;
            }
        }
        let half_truth: Vec<TruthOutcome> = from_half.iter().map(|gr| evaluate_grasp(&truth, gr, &g).unwrap().outcome).collect();
        assert!(failure_mode >= 1, "no half-cloud grasp is rejected by the full cloud and the truth: {half_truth:?}");
        // On the full cloud, the predicted grasps rarely collide with the true surfaces.
        let from_full = predict(&full_scene, &cfg).unwrap().grasps;
        let truly_colliding =
            from_full.iter().filter(|gr| evaluate_grasp(&truth, gr, &g).unwrap().outcome == TruthOutcome::Collision).count();
        let half_colliding =
            from_half.iter().filter(|gr| evaluate_grasp(&truth, gr, &g).unwrap().outcome == TruthOutcome::Collision).count();
        assert!(
            (truly_colliding as f32) < 0.2 * from_full.len() as f32,
            "{truly_colliding} of {} full-cloud grasps collide with the true cup",
            from_full.len()
        );
        assert!(half_colliding as f32 / from_half.len() as f32 > truly_colliding as f32 / from_full.len() as f32);
    }
}
