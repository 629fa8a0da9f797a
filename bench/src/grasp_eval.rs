//! Ground-truth evaluation of predicted grasps (it reads the true scene, so it lives in `bench`,
//! never in `pipeline`), and the paper's Table I statistics.
//!
//! # Re-scoring a grasp on the true scene (graspnetAPI's `eval_grasp`, on meshes)
//! * collision: the fingers and the palm of the row's gripper ([`Gripper`]: graspnetAPI's
//!   `collision_detection` boxes in the grasp frame) against every true mesh (desk and objects)
//!   with parry3d: a box that intersects a mesh's triangles, or whose centre lies inside a closed
//!   mesh, collides;
//! * contacts, as Dex-Net's `close_fingers` that graspnetAPI calls: each finger closes along the
//!   fingertip line (x = depth, z = 0) from y = ∓width/2 towards the other, and touches the first
//!   true surface it meets, with that triangle's normal. No hit on a side: the grasp is *empty*;
//!   a first hit on another object or the desk: *wrong object*;
//! * force closure of the two true contacts ([`closure::required_friction`], Dex-Net's
//!   `force_closure`), giving the true μ*.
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
use pipeline::stage_file::StageFile;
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

/// The row's gripper as boxes (centre in the gripper frame, half extents): the two fingers,
/// x ∈ (−depth_base, depth), and the palm behind them (graspnetAPI's `left_mask`, `right_mask`,
/// `bottom_mask`).
fn gripper_boxes(g: &Gripper, width: f32, depth: f32) -> [(Vec3, Vec3); 3] {
    let half_h = 0.5 * g.height;
    let finger = Vec3::new(0.5 * (depth + g.depth_base), 0.5 * g.finger_width, half_h);
    let x_finger = 0.5 * (depth - g.depth_base);
    let y_f = 0.5 * width + 0.5 * g.finger_width;
    let span = 0.5 * width + g.finger_width;
    let x_palm = -g.depth_base - 0.5 * g.finger_width;
    [
        (Vec3::new(x_finger, -y_f, 0.0), finger),
        (Vec3::new(x_finger, y_f, 0.0), finger),
        (Vec3::new(x_palm, 0.0, 0.0), Vec3::new(0.5 * g.finger_width, span, half_h)),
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
    // Close each finger along the fingertip line: its first hit.
    let half_w = 0.5 * grasp.width;
    let mut found = [None, None];
    for (side, sign) in [(0usize, -1.0f32), (1, 1.0)] {
        let ray = Ray::new(grasp.to_world(Vec3::new(grasp.depth, sign * half_w, 0.0)), -sign * r.y_axis);
        let mut best: Option<(f32, u32, Vec3, Vec3)> = None;
        for m in &truth.meshes {
            if let Some(h) = m.mesh.cast_local_ray_and_get_normal(&ray, grasp.width, false)
                && best.is_none_or(|b| h.time_of_impact < b.0)
            {
                best = Some((h.time_of_impact, m.id, ray.point_at(h.time_of_impact), h.normal));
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

/// Wall-clock seconds of `glassgrasp grasp` (reported only).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GraspTimings {
    /// Reading the clouds, s.
    pub read: f64,
    /// The prediction, s.
    pub predict: f64,
    /// This truth evaluation, s.
    pub evaluate: f64,
}

/// `grasp_eval.json`: what `glassgrasp grasp --truth` writes beside its grasps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GraspEvalFile {
    /// [`StageFile::FORMAT_VERSION`].
    pub format_version: u32,
    /// The truth scene, as its path or preset was given.
    pub truth: String,
    /// Stage timings.
    pub timings_s: GraspTimings,
    /// Candidates the prediction tried.
    pub candidates: u64,
    /// Threads it ran on.
    pub threads: usize,
    /// The prediction's parameters.
    pub config: pipeline::grasp::GraspConfig,
    /// The evaluation.
    pub evaluation: GraspEval,
}

impl StageFile for GraspEvalFile {
    const NAME: &'static str = "grasp_eval.json";
    const FORMAT_VERSION: u32 = 1;
}

/// The K of the average precision, graspnetAPI's: the top 50 grasps of each object and scene.
pub const AP_TOP_K: usize = 50;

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
            height: 0.02,
            depth: R,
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
        let g = Gripper::graspnet();
        let good = evaluate_grasp(&truth, &side_grasp(0.05), &g).unwrap();
        assert_eq!(good.outcome, TruthOutcome::Contacts);
        // The cylinder's normals are radial, and the fingertip line is a diameter.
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

    /// graspnetAPI's label, re-implemented on an exact signed distance function (graspnetAPI
    /// `eval_utils.get_grasp_score` over Dex-Net's `ParallelJawPtGrasp3D.close_fingers` and
    /// `PointGraspMetrics3D.force_closure`): the Dex-Net grasp's centre is t + depth·approach;
    /// each finger marches from its end of the opening along the closing axis to the first sign
    /// change of the SDF, and the contact normal is the SDF's gradient there; force closure at
    /// μ holds when the line between the contacts lies within atan μ of both normals (|cos|).
    /// Returns graspnetAPI's quality: the smallest μ of its list [1.2, 1.0, …, 0.2] down to which
    /// the grasp stays in force closure, or −1 when it is not at 1.2.
    fn graspnet_quality(sdf: &dyn Fn(Vec3) -> f32, g: &Grasp) -> f32 {
        let centre = g.translation + g.rotation.x_axis * g.depth;
        let axis = g.rotation.y_axis;
        let step = 1e-5;
        let contact = |from: Vec3, dir: Vec3| {
            (1..=(g.width / step) as usize).map(|k| from + dir * (k as f32 * step)).find(|&p| sdf(p) <= 0.0).map(|p| {
                let h = 1e-4;
                let d = |e: Vec3| sdf(p + e * h) - sdf(p - e * h);
                (p, Vec3::new(d(Vec3::X), d(Vec3::Y), d(Vec3::Z)).normalize())
            })
        };
        let (Some((p1, n1)), Some((p2, n2))) =
            (contact(centre - axis * 0.5 * g.width, axis), contact(centre + axis * 0.5 * g.width, -axis))
        else {
            return -1.0;
        };
        let force_closure = |mu: f32| {
            [(n1, p1, p2), (n2, p2, p1)].iter().all(|&(n, p, other)| {
                let diff = other - p;
                (n.dot(diff).abs() / diff.length()).min(1.0).acos() <= mu.atan()
            })
        };
        let list = [1.2f32, 1.0, 0.8, 0.6, 0.4, 0.2];
        let mut before = false;
        for (i, &mu) in list.iter().enumerate() {
            let now = force_closure(mu);
            if before && !now {
                return list[i - 1];
            }
            if now && i == list.len() - 1 {
                return mu;
            }
            if !now && i == 0 {
                return -1.0;
            }
            before = now;
        }
        unreachable!("the loop returns at its last μ")
    }

    /// Issue 17: on analytic cases our labels are graspnetAPI's at every μ of its list up to the
    /// grid's 1.0 — the predictor's (on a dense cloud of the surface) and the true-mesh
    /// re-scoring's alike: a cylinder grasped across its axis at depths from 8 mm (the fingertip
    /// line a chord near the surface, μ* = 1.11) through the axis (μ* = 0) to 14 mm past it, a
    /// box face pair held square and tilted by 25°, and a cup's rim pinched radially and 25° off.
    #[test]
    fn labels_agree_with_graspnetapi_on_analytic_cases() {
        use scenes::lathe::{Azimuth, revolve};
        let (r, h) = (0.031f32, 0.1f32);
        let can = revolve(
            &[glam::Vec2::new(0.0, 0.0), glam::Vec2::new(r, 0.0), glam::Vec2::new(r, h), glam::Vec2::new(0.0, h)],
            Azimuth::Smooth(256),
        );
        let can_sdf = move |p: Vec3| {
            let (dr, dz) = (p.truncate().length() - r, (p.z - 0.5 * h).abs() - 0.5 * h);
            glam::Vec2::new(dr.max(0.0), dz.max(0.0)).length() + dr.max(dz).min(0.0)
        };
        let half = Vec3::new(0.03, 0.025, 0.05);
        let block = scenes::scene::box_mesh(Vec3::new(0.0, 0.0, half.z), half);
        let block_sdf = move |p: Vec3| {
            let q = (p - Vec3::new(0.0, 0.0, half.z)).abs() - half;
            q.max(Vec3::ZERO).length() + q.max_element().min(0.0)
        };
        let (rc, wall) = (0.04f32, 0.003f32);
        let cup =
            Glassware::CylindricalCup(CylindricalCup { radius_bottom: rc, radius_top: rc, height: h, wall, base: 0.008 }).mesh();
        // The cup's wall near the rim (the only part the rim grasps reach).
        let wall_sdf = move |p: Vec3| {
            let rho = p.truncate().length();
            let radial = (rho - (rc - 0.5 * wall)).abs() - 0.5 * wall;
            let dz = p.z - h;
            glam::Vec2::new(radial.max(0.0), dz.max(0.0)).length() + radial.max(dz).min(0.0)
        };
        type Case<'a> = (&'a str, &'a scenes::TriMesh, &'a dyn Fn(Vec3) -> f32, Vec3, Mat3, f32);
        let side = rotation_from_approach(Vec3::X, 0.0);
        let tilted = rotation_from_approach(Vec3::X, 25f32.to_radians());
        let rim = rotation_from_approach(Vec3::NEG_Z, std::f32::consts::FRAC_PI_2);
        let rim_off = rotation_from_approach(Vec3::NEG_Z, std::f32::consts::FRAC_PI_2 - 25f32.to_radians());
        let rim_point = Vec3::new(rc - 0.5 * wall, 0.0, h);
        let mut cases: Vec<Case> = [0.008f32, 0.013, 0.017, 0.031, 0.045]
            .iter()
            .map(|&d| ("cylinder", &can, &can_sdf as &dyn Fn(Vec3) -> f32, Vec3::new(-r, 0.0, 0.05), side, d))
            .collect();
        cases.push(("box", &block, &block_sdf, Vec3::new(-half.x, 0.0, 0.05), side, 0.02));
        cases.push(("box tilted", &block, &block_sdf, Vec3::new(-half.x, 0.0, 0.05), tilted, 0.02));
        cases.push(("rim", &cup, &wall_sdf, rim_point, rim, 0.02));
        cases.push(("rim 25° off", &cup, &wall_sdf, rim_point, rim_off, 0.02));
        let cfg = GraspConfig::default();
        let mut seen = std::collections::BTreeSet::new();
        for (name, mesh, sdf, t, rotation, depth) in cases {
            let (points, normals): (Vec<Vec3>, Vec<Vec3>) = mesh.sample_surface(40_000, 3).into_iter().unzip();
            let cloud = PointCloud { points, normals, colors: Vec::new() };
            let scene = GraspScene::new(&[(1, &cloud)], &PointCloud::default()).unwrap();
            let truth = TruthScene::from_meshes(&[(1, name, mesh)]).unwrap();
            let predicted = evaluate_candidate(&scene, 1, t, rotation, depth, &cfg);
            // graspnetAPI judges the row the predictor writes (re-centred on what it holds); a
            // rejected candidate is judged as it was proposed, 5 mm wider than the surface.
            let row = predicted.unwrap_or_else(|_| {
                let mut g = side_grasp(0.05);
                (g.translation, g.rotation, g.depth, g.width) = (t, rotation, depth, 2.0 * r + 0.01);
                g
            });
            let quality = graspnet_quality(sdf, &row);
            let on_mesh = evaluate_grasp(&truth, &row, &cfg.gripper).unwrap();
            seen.insert((quality * 10.0).round() as i32);
            for mu in [0.2f32, 0.4, 0.6, 0.8, 1.0] {
                let theirs = quality > 0.0 && quality <= mu + 1e-6;
                let ours = predicted.as_ref().is_ok_and(|g| g.mu_min <= mu + 1e-6);
                assert_eq!(ours, theirs, "{name} at depth {depth}: predictor {predicted:?} vs graspnetAPI {quality} at μ {mu}");
                assert_eq!(
                    on_mesh.succeeds_at(mu),
                    theirs,
                    "{name} at depth {depth}: true mesh {on_mesh:?} vs graspnetAPI {quality} at μ {mu}"
                );
            }
        }
        // The cases span graspnetAPI's labels: 0.2, 0.6, 0.8 and beyond 1.0.
        assert!(
            seen.contains(&2) && seen.contains(&6) && seen.contains(&8) && (seen.contains(&12) || seen.contains(&-10)),
            "{seen:?}"
        );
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
