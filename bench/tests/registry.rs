//! The benchmark as a library: a method added through the registry without touching the driver,
//! and the stage cache redoing exactly the stages whose code changed (and those after them).
mod common;

use bench::code::CodeVersions;
use bench::config::BenchConfig;
use bench::driver::run_scene_with;
use bench::job::SceneJob;
use bench::registry::{CloudSource, GraspInputs, GraspPredictor, MethodSpec, SceneInputs};
use pipeline::PointCloud;
use pipeline::cloud::{PlyEncoding, write_ply};
use std::sync::Arc;

/// The toy method's source: the truth's surface sample with every second point dropped.
struct HalfTruth;

impl CloudSource for HalfTruth {
    fn name(&self) -> &str {
        "half_truth"
    }

    fn run(&self, job: &mut SceneJob, inputs: &SceneInputs) -> anyhow::Result<String> {
        let scene = &inputs.scene;
        job.stage(self.name(), &["bench::truth"], &inputs.scene_key, |dir| {
            let full = bench::truth::truth_cloud(scene, scene.seed, 0.08);
            let half = PointCloud::from_points(full.points.iter().step_by(2).copied().collect());
            Ok(write_ply(&dir.join("cloud.ply"), &half, PlyEncoding::BinaryLittleEndian)?)
        })
    }
}

/// A method that outputs grasps directly: the twin's reference grasps from the true geometry
/// (an oracle, scored by the chain since it writes no evaluation).
struct OracleGrasps;

impl GraspPredictor for OracleGrasps {
    fn run(&self, job: &mut SceneJob, stage: &str, scene: &SceneInputs, grasp: &GraspInputs) -> anyhow::Result<String> {
        let scene = &scene.scene;
        job.stage(stage, &["bench::cmd_twin"], grasp.match_key, |dir| {
            // Opened 10 mm wider than the object, as a real prediction would be.
            let mut grasps = bench::cmd_twin::reference_grasps(scene, 4);
            grasps.iter_mut().for_each(|g| g.width = (g.width + 0.01).min(0.085));
            Ok(pipeline::grasp::io::write_grasps_npy(&dir.join("grasps.npy"), &grasps)?)
        })
    }
}

/// The tiny scene (a glass cup and a box) with the truth method only, in the twin's floating-gripper
/// mode (no arm: the test checks the chain, not the robot).
fn config() -> BenchConfig {
    let text = "name = \"registry\"\nmethods = [\"truth\"]\n[[scenes]]\npreset = \"tiny\"\nseeds = [7]\n\
                [grasp]\ntop_k = 2\n[twin]\nmode = \"floating\"\n";
    let path = common::tmp("registry-config").with_extension("toml");
    std::fs::write(&path, text).unwrap();
    let config = BenchConfig::load(&path).unwrap();
    std::fs::remove_file(&path).ok();
    config
}

#[test]
fn a_method_added_through_the_registry_runs_the_whole_chain_and_reruns_only_what_changed() {
    let config = config();
    let out = common::tmp("registry");
    let mut methods = bench::sources::methods_of(&config);
    let predictor = methods[0].predictor.clone();
    methods.push(MethodSpec { name: "half_truth".into(), source: Arc::new(HalfTruth), completion: None, predictor });
    let truth_source = methods[0].source.clone();
    methods.push(MethodSpec { name: "oracle".into(), source: truth_source, completion: None, predictor: Arc::new(OracleGrasps) });
    let run = |code: CodeVersions| run_scene_with(&config, &out, "tiny", 7, false, &methods, code);

    let first = run(CodeVersions::built());
    assert!(first.error.is_none(), "{:?}", first.error);
    let truth = &first.methods[0];
    let toy = &first.methods[1];
    assert_eq!(toy.method, "half_truth");
    assert!(toy.error.is_none(), "{:?}", toy.error);
    for o in &toy.objects {
        // Points of the true surfaces: every one within 5 mm of its object, and each object found.
        let r = o.reconstruction.as_ref().unwrap();
        assert!(r.accuracy[1] > 0.99, "object {}: accuracy {:?}", o.object_id, r.accuracy);
        assert!(o.segment.is_some(), "object {} not segmented", o.object_id);
    }
    assert!(toy.cloud_points < truth.cloud_points, "{} vs {}", toy.cloud_points, truth.cloud_points);
    for stage in ["cloud", "segment", "match", "grasp", "twin"] {
        assert!(toy.stage_s.contains_key(stage), "the toy method has no {stage} stage: {:?}", toy.stage_s);
    }
    assert!(out.join("scenes/tiny-7/methods/half_truth/twin").is_dir());
    // The oracle's grasps are scored on the true meshes and executed.
    let oracle = &first.methods[2];
    assert!(oracle.error.is_none(), "{:?}", oracle.error);
    let ap: Vec<f64> = oracle.objects.iter().map(|o| o.grasps.as_ref().map_or(-1.0, |g| g.ap)).collect();
    assert!(ap.iter().all(|a| *a >= 0.0) && ap.iter().any(|a| *a > 0.0), "AP per object {ap:?}");
    assert!(oracle.objects.iter().any(|o| o.execution.success > 0), "no oracle grasp held its object");

    // The same code again: everything is reused.
    let again = run(CodeVersions::built());
    assert_eq!(again.cached_stages.len(), 17, "{:?}", again.cached_stages);

    // An edit of the segmentation redoes segment and what follows it, for every method, and
    // nothing before it.
    let edited = run(CodeVersions::built().with_change("pipeline::segment").unwrap());
    let cached = &edited.cached_stages;
    for stage in ["scene", "render", "truth", "half_truth", "methods/truth/cloud", "methods/half_truth/cloud"] {
        assert!(cached.iter().any(|s| s == stage), "{stage} was redone: cached {cached:?}");
    }
    for (method, stages) in [
        ("truth", &["segment", "match", "grasp", "twin"][..]),
        ("half_truth", &["segment", "match", "grasp", "twin"]),
        ("oracle", &["match", "grasp", "twin"]),
    ] {
        for stage in stages {
            let name = format!("methods/{method}/{stage}");
            assert!(!cached.contains(&name), "{name} was reused after the edit: cached {cached:?}");
        }
    }

    // A parameter is in the key of the stage it reaches, not before: another grasp sampling
    // redoes the antipodal predictor's grasp stages and their twins, and nothing else.
    let mut denser = config.clone();
    denser.grasp.seeds_per_object = Some(5);
    let redone = |r: &bench::results::SceneResult| -> Vec<String> {
        let all =
            ["match", "grasp", "twin"].iter().flat_map(|s| ["truth", "half_truth", "oracle"].map(|m| format!("methods/{m}/{s}")));
        all.filter(|s| !r.cached_stages.contains(s)).collect()
    };
    // (With the edited code the last run left stamped, so that only the parameter differs.)
    let edited_code = || CodeVersions::built().with_change("pipeline::segment").unwrap();
    let r = run_scene_with(&denser, &out, "tiny", 7, false, &methods, edited_code());
    let expected = ["methods/truth/grasp", "methods/half_truth/grasp", "methods/truth/twin", "methods/half_truth/twin"];
    assert_eq!(redone(&r), expected, "cached {:?}", r.cached_stages);
    // A trial parameter reaches only the twin stages.
    denser.twin.trial.lift_height = 0.08;
    let r = run_scene_with(&denser, &out, "tiny", 7, false, &methods, edited_code());
    assert_eq!(
        redone(&r),
        ["methods/truth/twin", "methods/half_truth/twin", "methods/oracle/twin"],
        "cached {:?}",
        r.cached_stages
    );
    std::fs::remove_dir_all(&out).ok();
}
