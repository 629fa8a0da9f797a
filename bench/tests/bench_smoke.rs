//! The benchmark end to end: the smoke config with its physical sanity checks, resuming an
//! interrupted run, and config errors caught before any work.
mod common;

use common::{bin, config_path, method, object, read, row, tmp};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

#[test]
fn the_smoke_config_runs_every_method_and_its_figures_are_physically_sane() {
    let out = tmp("smoke");
    let r = common::bench_run(&config_path("smoke.toml"), &out);
    assert_eq!(r["schema_version"], 1);
    for m in ["truth", "sensor"] {
        assert!(method(&r, m)["error"].is_null(), "{m} failed: {}", method(&r, m)["error"]);
    }

    // The truth cloud is a perfect (independently sampled) reconstruction: nearly every true
    // surface sample has a truth point within 5 mm, the segmentation isolates the cup, and the
    // pose stage finds its centre within a few millimetres.
    let cup = object(&r, "truth", "cylindrical_cup");
    assert!(cup["reconstruction"]["completeness"][1].as_f64().unwrap() > 0.95, "{cup}");
    assert!(cup["segment"]["iou"].as_f64().unwrap() > 0.8, "{cup}");
    assert!(cup["pose"]["centre_error_mm"].as_f64().unwrap() < 5.0, "{cup}");
    // A cup narrower than the 85 mm gripper, with exact geometry, is lifted by some top grasp.
    assert!(cup["execution"]["success"].as_u64().unwrap() >= 1, "{cup}");
    assert!(row(&r, "truth", "cylindrical_cup")["success_rate"].as_f64().unwrap() > 0.0);

    // Structured light loses transparent surfaces: the sensor sees less of the glass cup than of
    // the opaque box, and less of it than the NeRF's density does (the clouds are scored even
    // where a later stage of the method fails on them).
    let sensor_glass = object(&r, "sensor", "cylindrical_cup")["reconstruction"]["completeness"][1].as_f64().unwrap();
    let sensor_box = object(&r, "sensor", "box")["reconstruction"]["completeness"][1].as_f64().unwrap();
    let nerf_glass = object(&r, "nerf", "cylindrical_cup")["reconstruction"]["completeness"][1].as_f64().unwrap();
    assert!(sensor_glass < sensor_box, "sensor: glass {sensor_glass} vs box {sensor_box}");
    assert!(sensor_glass < nerf_glass, "glass completeness: sensor {sensor_glass} vs NeRF {nerf_glass}");

    // The held-out views' clean references (4× the samples, independent random numbers) are
    // nearer to the 8-spp images of the same cameras than a 40-step NeRF's renders are.
    let views = &r["scenes"][0]["nerf_views"];
    assert!(
        views["device"].as_str().unwrap().starts_with("cpu"),
        "the smoke config names the CPU trainer, not {}",
        views["device"]
    );
    let (psnr, noise) = (views["psnr_reference_db"].as_f64().unwrap(), views["noise_psnr_db"].as_f64().unwrap());
    assert!(psnr.is_finite() && noise > psnr, "NeRF {psnr} dB vs the images' own noise {noise} dB against the references");

    // The report stands alone: tables, and the images inlined in the HTML.
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("Table I") && md.contains("Table II") && md.contains("90.77 %"));
    assert!(md.contains("](scenes/tiny-7/figures/render.png)"));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("data:image/png;base64,") && html.contains("<svg"));

    // Comparing a run with itself changes nothing; a merge of the one shard reproduces its tables.
    let res = out.join("results.json");
    let o = bin().args(["bench", "compare"]).arg(&res).arg(&res).arg("--fail-on-regression").output().unwrap();
    assert!(o.status.success() && String::from_utf8_lossy(&o.stdout).contains("no figure changed"));
    let merged = out.join("merged");
    let o = bin().args(["bench", "merge", "--out"]).arg(&merged).arg(&res).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(read(&merged.join("results.json"))["summary"]["rows"], r["summary"]["rows"]);
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn the_wgpu_backend_runs_the_benchmarks_nerf_stage_end_to_end() {
    // The benchmark's GPU path (training, held-out renders, the cloud) on whatever Vulkan adapter
    // there is (lavapipe in CI, which the test command installs), on a network small enough for
    // lavapipe and a few steps: the figures are the CPU smoke run's business, this checks the path.
    let base = tmp("wgpu");
    std::fs::create_dir_all(&base).unwrap();
    let config = base.join("wgpu.toml");
    std::fs::write(
        &config,
        "name = \"wgpu\"\nmethods = [\"nerf\"]\n[[scenes]]\npreset = \"tiny\"\nseeds = [7]\n\
         [render]\nviews = 6\nwidth = 48\nheight = 36\nspp = 4\nreference_spp = 8\n\
         [nerf]\nsteps = 3\nbackend = \"wgpu\"\nholdout_every = 3\nresolution = 48\n\
         [nerf.model]\ndensity_hidden = 16\ncolor_hidden = 16\ntarget_samples_per_step = 4096\n\
         [nerf.model.encoding]\nlevels = 4\nlog2_table_size = 14\n",
    )
    .unwrap();
    let out = base.join("run");
    let r = common::bench_run(&config, &out);
    let views = &r["scenes"][0]["nerf_views"];
    assert!(views["device"].as_str().unwrap().starts_with("wgpu on "), "trained on {}", views["device"]);
    assert!(views["psnr_reference_db"].as_f64().unwrap().is_finite(), "{views}");
    let train = read(&out.join("scenes/tiny-7/nerf/train/train.json"));
    assert_eq!(train["steps"], 3, "{train}");
    assert!(out.join("scenes/tiny-7/nerf/cloud.ply").is_file(), "the stage wrote no cloud");
    std::fs::remove_dir_all(&base).ok();
}

/// A minimal, fast config: the truth method only, on the tiny scene.
fn truth_config(dir: &Path) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join("truth.toml");
    std::fs::write(
        &p,
        "name = \"resume\"\nmethods = [\"truth\"]\n[[scenes]]\npreset = \"tiny\"\nseeds = [7]\n[render]\nviews = 4\nwidth = 48\nheight = 36\nspp = 4\n[grasp]\ntop_k = 3\n",
    )
    .unwrap();
    p
}

/// The parts of a results file that must not depend on interruptions (everything but times).
fn figures(r: &Value) -> Value {
    let mut scenes = r["scenes"].clone();
    for s in scenes.as_array_mut().unwrap() {
        for timing in ["stage_s", "cached_stages", "peak_memory_mb"] {
            s.as_object_mut().unwrap().remove(timing);
        }
        for m in s["methods"].as_array_mut().unwrap() {
            m.as_object_mut().unwrap().remove("stage_s");
        }
    }
    scenes
}

#[test]
fn a_run_killed_after_its_first_stage_resumes_to_the_same_results() {
    let base = tmp("resume");
    let config = truth_config(&base);
    let whole = base.join("whole");
    let o = bin().args(["bench", "run", "--config"]).arg(&config).arg("--out").arg(&whole).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let cut = base.join("cut");
    let mut child = bin()
        .args(["bench", "run", "--config"])
        .arg(&config)
        .arg("--out")
        .arg(&cut)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let stamp = cut.join("scenes/tiny-7/scene/stage.json");
    let t0 = Instant::now();
    while !stamp.exists() && t0.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().ok();
    child.wait().unwrap();
    assert!(stamp.exists(), "the first stage never finished");
    assert!(!cut.join("results.json").exists(), "killed before the end");

    let o = bin().args(["bench", "run", "--config"]).arg(&config).arg("--out").arg(&cut).output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(stderr.contains("[tiny-7] scene: cached"), "the finished stage is reused:\n{stderr}");
    assert_eq!(figures(&read(&cut.join("results.json"))), figures(&read(&whole.join("results.json"))));
    std::fs::remove_dir_all(&base).ok();
}

#[test]
fn a_cached_stage_whose_output_was_damaged_is_redone_and_a_cached_run_reports_the_measured_times() {
    let base = tmp("cache");
    let config = truth_config(&base);
    let out = base.join("run");
    let first = common::bench_run(&config, &out);
    assert_eq!(first["scenes"][0]["cached_stages"], serde_json::json!([]), "a fresh run reuses nothing");
    assert!(first["revision"].as_str().is_some_and(|r| !r.is_empty()) && first["source_hash"].as_str().unwrap().len() == 16);

    // Everything cached: the stage times are those measured when the stages ran, and the run says
    // which stages it reused.
    let again = common::bench_run(&config, &out);
    let cached: Vec<&str> = again["scenes"][0]["cached_stages"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    assert!(cached.contains(&"scene") && cached.contains(&"truth") && cached.contains(&"methods/truth/twin"), "{cached:?}");
    assert_eq!(again["scenes"][0]["stage_s"], first["scenes"][0]["stage_s"]);
    assert_eq!(again["scenes"][0]["peak_memory_mb"], first["scenes"][0]["peak_memory_mb"]);
    assert!(again["peak_memory_mb"].as_f64().unwrap() >= first["scenes"][0]["peak_memory_mb"].as_f64().unwrap());
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("stages reused from the cache"), "{report}");

    // A truncated cloud under an intact stamp: that stage is redone, and the results are the same.
    let cloud = out.join("scenes/tiny-7/truth/cloud.ply");
    let bytes = std::fs::read(&cloud).unwrap();
    std::fs::write(&cloud, &bytes[..bytes.len() / 2]).unwrap();
    let o = bin().args(["bench", "run", "--config"]).arg(&config).arg("--out").arg(&out).output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(stderr.contains("not reusing its cached output") && stderr.contains("cloud.ply"), "{stderr}");
    assert!(stderr.contains("[tiny-7] truth: done"), "{stderr}");
    assert_eq!(std::fs::read(&cloud).unwrap(), bytes, "the stage wrote its cloud again");
    assert_eq!(figures(&read(&out.join("results.json"))), figures(&first));
    std::fs::remove_dir_all(&base).ok();
}

#[test]
fn a_second_run_into_a_folder_in_use_is_refused_and_an_empty_shard_writes_empty_results() {
    let base = tmp("lock");
    let config = truth_config(&base);
    let out = base.join("run");
    std::fs::create_dir_all(&out).unwrap();
    // This test process is alive: its lock holds.
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").map(|h| h.trim().to_string()).unwrap_or("unknown".into());
    std::fs::write(out.join("run.lock"), format!("pid {} host {host}\n", std::process::id())).unwrap();
    let o = bin().args(["bench", "run", "--config"]).arg(&config).arg("--out").arg(&out).output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "a locked folder was written");
    assert!(
        stderr.contains("in use by another benchmark run") && stderr.contains(&format!("pid {}", std::process::id())),
        "{stderr}"
    );
    assert!(!out.join("scenes").exists(), "refused before any work");
    std::fs::remove_file(out.join("run.lock")).unwrap();

    // A Slurm array larger than the scene list: the extra shard succeeds with no scenes.
    let o =
        bin().args(["bench", "run", "--config"]).arg(&config).arg("--out").arg(&out).args(["--shard", "3/4"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = read(&out.join("results-shard-3-of-4.json"));
    assert_eq!(r["scenes"], serde_json::json!([]));
    assert!(!out.join("run.lock").exists(), "the lock goes with the run");
    std::fs::remove_dir_all(&base).ok();
}

#[test]
fn bad_configs_are_named_errors_before_any_work() {
    let base = tmp("bad");
    std::fs::create_dir_all(&base).unwrap();
    let cases = [
        (
            "preset",
            "name = \"x\"\nmethods = [\"truth\"]\n[[scenes]]\npreset = \"no_such_preset\"\nseeds = [1]\n",
            "no_such_preset",
        ),
        ("method", "name = \"x\"\nmethods = [\"lidar\"]\n[[scenes]]\npreset = \"tiny\"\nseeds = [1]\n", "lidar"),
        ("field", "name = \"x\"\nmethods = [\"truth\"]\nspeed = 3\n[[scenes]]\npreset = \"tiny\"\nseeds = [1]\n", "speed"),
        (
            "range",
            "name = \"x\"\nmethods = [\"nerf\"]\n[[scenes]]\npreset = \"tiny\"\nseeds = [1]\n[nerf]\nbudget_s = -1\n",
            "nerf.budget_s",
        ),
        (
            "seeds",
            "name = \"x\"\nmethods = [\"truth\"]\n[[scenes]]\npreset = \"tiny\"\nseeds = [7, 7]\n",
            "seed 7 is listed twice",
        ),
        (
            "holdout",
            "name = \"x\"\nmethods = [\"nerf\"]\n[[scenes]]\npreset = \"tiny\"\nseeds = [1]\n[nerf]\nholdout_every = 1\n",
            "nerf.holdout_every",
        ),
        (
            "model",
            "name = \"x\"\nmethods = [\"nerf\"]\n[[scenes]]\npreset = \"tiny\"\nseeds = [1]\n[nerf.model]\ncolor_hidden = 0\n",
            "color_hidden",
        ),
        (
            "mode",
            "name = \"x\"\nmethods = [\"truth\"]\n[[scenes]]\npreset = \"tiny\"\nseeds = [1]\n[twin]\nmode = \"wheeled\"\n",
            "wheeled",
        ),
        (
            "classes",
            "name = \"x\"\nmethods = [\"truth\"]\n[[scenes]]\npreset = \"tiny\"\nseeds = [1]\n[prior]\nclasses = [\"teapot\"]\n",
            "teapot",
        ),
        (
            "trial",
            "name = \"x\"\nmethods = [\"truth\"]\n[[scenes]]\npreset = \"tiny\"\nseeds = [1]\n[twin.trial]\nlift_height = -0.1\n",
            "lift_height",
        ),
    ];
    for (name, text, expect) in cases {
        let p = base.join(format!("{name}.toml"));
        std::fs::write(&p, text).unwrap();
        let out = base.join(format!("out-{name}"));
        let o = bin().args(["bench", "run", "--config"]).arg(&p).arg("--out").arg(&out).output().unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{name}: accepted");
        assert!(stderr.contains(expect), "{name}: error does not name {expect:?}:\n{stderr}");
        assert!(!out.exists(), "{name}: work started before the config was checked");
    }
    std::fs::remove_dir_all(&base).ok();
}
