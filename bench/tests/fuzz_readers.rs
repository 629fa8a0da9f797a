//! Mutation fuzzing of every file reader (issue 22): scene spec, `scene.json`, `transforms.json`,
//! PLY, both NPY grasp readers, NeRF checkpoint and shape prior. Each reader gets
//! `GLASSGRASP_FUZZ_INPUTS` inputs (default 100 000), made from valid files by a deterministic
//! mutator (bit flips, interesting bytes and integers, deletions, duplications, truncations and,
//! for text, number, key and line edits; checksummed formats are re-sealed for half the inputs so
//! the parser behind the checksum is reached). A reader passes when no input panics, none hangs
//! (a watchdog aborts naming the reader and input when one takes over 30 s), the valid files are
//! accepted and most mutants are rejected with an error. Accepted mutants must also be usable: a
//! spec resolves or fails cleanly, a `scene.json` written back reads back the same.
use glam::Vec3;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// Inputs per reader.
fn inputs_per_reader() -> usize {
    std::env::var("GLASSGRASP_FUZZ_INPUTS").ok().and_then(|s| s.parse().ok()).unwrap_or(100_000)
}

/// splitmix64: the mutator's deterministic random numbers.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

const INTERESTING_BYTES: [u8; 16] = [0, 1, 0x7f, 0x80, 0xff, b'-', b'9', b'.', b'e', b'"', b',', b'{', b'}', b'[', b']', b'\n'];
const INTERESTING_WORDS: [u64; 10] = [
    0,
    1,
    u32::MAX as u64,
    u64::MAX,
    1 << 31,
    1 << 40,
    0x7fc0_0000,           // f32 NaN
    0x7f80_0000,           // f32 +inf
    0x7ff8_0000_0000_0000, // f64 NaN
    0x4415_af1d_78b5_8c40, // f64 1e20
];
const INTERESTING_NUMBERS: [&str; 14] = [
    "nan",
    "NaN",
    "inf",
    "-1",
    "0",
    "-0.0",
    "1e308",
    "1e-40",
    "18446744073709551615",
    "4294967296",
    "1e30",
    "65536",
    "3.5",
    "-1e9",
];

/// One mutant of `seed`: 1–4 random edits.
fn mutate(seed: &[u8], rng: &mut Rng, text: bool) -> Vec<u8> {
    let mut b = seed.to_vec();
    for _ in 0..1 + rng.below(4) {
        let kinds = if text { 10 } else { 6 };
        let n = b.len();
        match rng.below(kinds) {
            0 if n > 0 => {
                let i = rng.below(n);
                b[i] ^= 1 << rng.below(8);
            }
            1 if n > 0 => {
                let i = rng.below(n);
                b[i] = INTERESTING_BYTES[rng.below(INTERESTING_BYTES.len())];
            }
            2 if n > 0 => {
                let i = rng.below(n);
                let len = 1 + rng.below(16.min(n - i));
                b.drain(i..i + len);
            }
            3 if n > 0 => {
                let i = rng.below(n);
                let len = 1 + rng.below(64.min(n - i));
                let copy = b[i..i + len].to_vec();
                let at = rng.below(n + 1);
                b.splice(at..at, copy);
            }
            4 => b.truncate(rng.below(n + 1)),
            5 if n >= 8 => {
                let i = rng.below(n - 7);
                let w = INTERESTING_WORDS[rng.below(INTERESTING_WORDS.len())];
                let width = if rng.below(2) == 0 { 4 } else { 8 };
                b[i..i + width].copy_from_slice(&w.to_le_bytes()[..width]);
            }
            6 | 7 => replace_token(
                &mut b,
                rng,
                |t| t.first().is_some_and(|c| c.is_ascii_digit() || *c == b'-'),
                |rng, _| INTERESTING_NUMBERS[rng.below(INTERESTING_NUMBERS.len())].as_bytes().to_vec(),
            ),
            8 => {
                // Another key or word of the same file in place of one.
                let words = tokens(&b).into_iter().filter(|(s, e)| b[*s].is_ascii_alphabetic() && e - s > 1).collect::<Vec<_>>();
                if let (Some(&(s, e)), Some(&(s2, e2))) = (words.get(rng.below(words.len())), words.get(rng.below(words.len()))) {
                    let other = b[s2..e2].to_vec();
                    b.splice(s..e, other);
                }
            }
            9 => {
                // Delete or duplicate a line.
                let lines: Vec<usize> =
                    std::iter::once(0).chain(b.iter().enumerate().filter(|(_, c)| **c == b'\n').map(|(i, _)| i + 1)).collect();
                if lines.len() > 2 {
                    let k = rng.below(lines.len() - 1);
                    let (s, e) = (lines[k], lines[k + 1]);
                    if rng.below(2) == 0 {
                        b.drain(s..e);
                    } else {
                        let line = b[s..e].to_vec();
                        b.splice(e..e, line);
                    }
                }
            }
            _ => {}
        }
    }
    b
}

/// Spans of runs of alphanumerics, `.`, `-`, `+` and `_` (numbers, keys, words).
fn tokens(b: &[u8]) -> Vec<(usize, usize)> {
    let word = |c: u8| c.is_ascii_alphanumeric() || matches!(c, b'.' | b'-' | b'+' | b'_');
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if word(b[i]) {
            let s = i;
            while i < b.len() && word(b[i]) {
                i += 1;
            }
            out.push((s, i));
        } else {
            i += 1;
        }
    }
    out
}

fn replace_token(b: &mut Vec<u8>, rng: &mut Rng, pick: impl Fn(&[u8]) -> bool, with: impl Fn(&mut Rng, &[u8]) -> Vec<u8>) {
    let spans: Vec<(usize, usize)> = tokens(b).into_iter().filter(|(s, e)| pick(&b[*s..*e])).collect();
    if let Some(&(s, e)) = spans.get(rng.below(spans.len())) {
        let new = with(rng, &b[s..e]);
        b.splice(s..e, new);
    }
}

/// A reader's read of an input: its bytes and the file holding them (Err: a clean rejection).
type ReadFn = dyn Fn(&[u8], &Path) -> Result<(), String> + Sync;

/// A reader under test: its name, valid files, whether they are text, how to re-seal a mutant
/// (recompute its checksum), and the read (Err: a clean rejection) of the bytes or, for readers
/// that take a path (`file` names the scratch file, e.g. `x.npy`), of the file holding them.
struct Target {
    name: &'static str,
    file: Option<&'static str>,
    seeds: Vec<Vec<u8>>,
    text: bool,
    reseal: Option<fn(&mut [u8])>,
    read: Box<ReadFn>,
}

/// Outcome of fuzzing one target.
struct Tally {
    accepted: usize,
    rejected: usize,
    panics: Vec<String>,
}

/// Runs `count` mutants of `target` on two threads; for readers of paths each input is written to
/// the thread's scratch file first.
fn fuzz(target: &Target, count: usize, scratch: &Path) -> Tally {
    let file_of = |k: &str| scratch.join(format!("{}-{k}-{}", target.name, target.file.unwrap_or("input")));
    for (i, s) in target.seeds.iter().enumerate() {
        let p = file_of(&format!("seed{i}"));
        std::fs::write(&p, s).unwrap();
        if let Err(e) = (target.read)(s, &p) {
            panic!("{}: the valid seed file {i} is rejected: {e}", target.name);
        }
    }
    let accepted = AtomicUsize::new(0);
    let rejected = AtomicUsize::new(0);
    let panics = std::sync::Mutex::new(Vec::new());
    let threads = 2;
    // Per thread: the index of the input under way (u64::MAX: idle) and when it started, ms.
    let current: Vec<(AtomicU64, AtomicU64)> = (0..threads).map(|_| (AtomicU64::new(u64::MAX), AtomicU64::new(0))).collect();
    let t0 = Instant::now();
    let done = AtomicUsize::new(0);
    std::thread::scope(|s| {
        s.spawn(|| {
            while done.load(Ordering::SeqCst) < threads {
                std::thread::sleep(Duration::from_millis(200));
                for (k, (idx, since)) in current.iter().enumerate() {
                    let i = idx.load(Ordering::SeqCst);
                    let elapsed = t0.elapsed().as_millis() as u64 - since.load(Ordering::SeqCst);
                    if i != u64::MAX && elapsed > 30_000 {
                        eprintln!("{}: input {i} (thread {k}) has run for {elapsed} ms: a hang; aborting", target.name);
                        std::process::abort();
                    }
                }
            }
        });
        for k in 0..threads {
            let (accepted, rejected, panics, current, done, file_of) = (&accepted, &rejected, &panics, &current, &done, &file_of);
            s.spawn(move || {
                let path = file_of(&k.to_string());
                let mut rng = Rng(0x6675_7a7a ^ ((k as u64) << 32) ^ target.name.len() as u64);
                for i in (k..count).step_by(threads) {
                    let seed = &target.seeds[rng.below(target.seeds.len())];
                    let mut input = mutate(seed, &mut rng, target.text);
                    if let Some(reseal) = target.reseal
                        && rng.below(2) == 0
                    {
                        reseal(&mut input);
                    }
                    if target.file.is_some() {
                        std::fs::write(&path, &input).unwrap();
                    }
                    current[k].1.store(t0.elapsed().as_millis() as u64, Ordering::SeqCst);
                    current[k].0.store(i as u64, Ordering::SeqCst);
                    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| (target.read)(&input, &path)));
                    current[k].0.store(u64::MAX, Ordering::SeqCst);
                    match r {
                        Ok(Ok(())) => _ = accepted.fetch_add(1, Ordering::Relaxed),
                        Ok(Err(_)) => _ = rejected.fetch_add(1, Ordering::Relaxed),
                        Err(p) => {
                            let msg =
                                p.downcast_ref::<String>().cloned().or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()));
                            let keep = scratch.join(format!("{}-panic-{i}", target.name));
                            std::fs::write(&keep, &input).ok();
                            panics.lock().unwrap().push(format!("input {i} ({}): {}", keep.display(), msg.unwrap_or_default()));
                        }
                    }
                }
                done.fetch_add(1, Ordering::SeqCst);
            });
        }
    });
    Tally { accepted: accepted.into_inner(), rejected: rejected.into_inner(), panics: panics.into_inner().unwrap() }
}

/// A fresh scratch folder, in memory where the system has `/dev/shm` (a file write per input on a
/// disk would dominate the time).
fn scratch(name: &str) -> PathBuf {
    let shm = Path::new("/dev/shm");
    let base = if shm.is_dir() { shm.to_path_buf() } else { std::env::temp_dir() };
    let d = base.join(format!("gg-fuzz-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Fuzzes `target` and checks the tally.
fn check(target: Target) {
    let dir = scratch(target.name);
    let count = inputs_per_reader();
    let start = Instant::now();
    let t = fuzz(&target, count, &dir);
    eprintln!(
        "{}: {count} inputs in {:.1} s: {} rejected, {} accepted, {} panics",
        target.name,
        start.elapsed().as_secs_f64(),
        t.rejected,
        t.accepted,
        t.panics.len()
    );
    assert!(
        t.panics.is_empty(),
        "{}: {} inputs panicked (kept in {}):\n{}",
        target.name,
        t.panics.len(),
        dir.display(),
        t.panics[..t.panics.len().min(10)].join("\n")
    );
    assert!(
        t.rejected > count / 4,
        "{}: only {} of {count} mutants rejected: is the reader checking anything?",
        target.name,
        t.rejected
    );
    std::fs::remove_dir_all(&dir).ok();
}

fn tiny_scene() -> scenes::ResolvedScene {
    scenes::SceneSpec::load("tiny").unwrap().resolve().unwrap()
}

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

#[test]
fn scene_specs() {
    let seeds = scenes::spec::PRESETS.iter().map(|(_, text)| text.as_bytes().to_vec()).collect();
    check(Target {
        name: "scene_spec",
        file: None,
        seeds,
        text: true,
        reseal: None,
        read: Box::new(|bytes, path| {
            let text = std::str::from_utf8(bytes).map_err(err)?;
            let spec = scenes::SceneSpec::from_toml(text, path).map_err(err)?;
            // Accepted means usable: it resolves (or cannot place its objects, an error).
            spec.resolve().map_err(err)?;
            Ok(())
        }),
    });
}

#[test]
fn scene_json() {
    let dir = scratch("scene-json-seed");
    tiny_scene().export(&dir).unwrap();
    let seed = std::fs::read(dir.join("scene.json")).unwrap();
    check(Target {
        name: "scene_json",
        file: Some("scene.json"),
        seeds: vec![seed],
        text: true,
        reseal: None,
        read: Box::new(|_, path| {
            let scene = scenes::ResolvedScene::load(path).map_err(err)?;
            // Accepted means usable: what it writes back reads back the same (a NaN would not).
            let again = serde_json::to_string(&scene).expect("an accepted scene serialises");
            let back: scenes::ResolvedScene = serde_json::from_str(&again).expect("an accepted scene.json reads back");
            assert_eq!(serde_json::to_string(&back).unwrap(), again, "an accepted scene.json does not round-trip");
            Ok(())
        }),
    });
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn transforms_json() {
    let scene = tiny_scene();
    let aabb = [Vec3::new(-0.3, -0.3, 0.0), Vec3::new(0.3, 0.3, 0.3)];
    let seeds = scene
        .rigs
        .iter()
        .map(|rig| serde_json::to_vec_pretty(&scenes::frame::TransformsJson::from_rig(rig, aabb)).unwrap())
        .collect();
    check(Target {
        name: "transforms_json",
        file: Some("transforms.json"),
        seeds,
        text: true,
        reseal: None,
        read: Box::new(|_, path| {
            let t = scenes::frame::TransformsJson::load(path).map_err(err)?;
            t.cameras();
            Ok(())
        }),
    });
}

#[test]
fn ply_clouds() {
    use pipeline::cloud::PlyEncoding;
    let n = 40;
    let cloud = pipeline::PointCloud {
        points: (0..n).map(|i| Vec3::new(i as f32 * 0.01, (i % 7) as f32 * 0.02, 0.1)).collect(),
        normals: (0..n).map(|_| Vec3::Z).collect(),
        colors: (0..n).map(|i| Vec3::new(i as f32 / n as f32, 0.4, 0.8)).collect(),
    };
    let bare = pipeline::PointCloud { points: cloud.points.clone(), normals: Vec::new(), colors: Vec::new() };
    let mut seeds = Vec::new();
    for c in [&cloud, &bare] {
        for e in [PlyEncoding::Ascii, PlyEncoding::BinaryLittleEndian] {
            seeds.push(pipeline::cloud::ply::encode_ply(c, e).unwrap());
        }
    }
    check(Target {
        name: "ply",
        file: None,
        seeds,
        text: false,
        reseal: None,
        read: Box::new(|bytes, path| {
            let cloud = pipeline::cloud::ply::parse_ply(path, bytes).map_err(err)?;
            let finite = cloud.points.iter().chain(&cloud.normals).chain(&cloud.colors).all(|v| v.is_finite());
            assert!(finite, "an accepted PLY holds a non-finite point, normal or colour");
            Ok(())
        }),
    });
}

/// A valid 17-column graspnetAPI array of `rows` grasps.
fn grasp_rows(rows: usize) -> Vec<f64> {
    (0..rows)
        .flat_map(|i| {
            let x = 0.05 * i as f64;
            [0.8, 0.05, 0.02, 0.02, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, x, 0.0, 0.05, 1.0]
        })
        .collect()
}

#[test]
fn npy_grasps() {
    let seeds = [1, 3]
        .map(|rows| {
            pipeline::grasp::npy::encode_f64(&pipeline::grasp::npy::Array2 { rows, cols: 17, data: grasp_rows(rows) }).unwrap()
        })
        .to_vec();
    check(Target {
        name: "npy_grasps",
        file: Some("grasps.npy"),
        seeds,
        text: false,
        reseal: None,
        read: Box::new(|_, path| {
            let grasps = pipeline::grasp::io::read_grasps(path).map_err(err)?;
            assert!(grasps.iter().all(|g| g.to_row().iter().all(|v| v.is_finite())), "an accepted grasp is not finite");
            Ok(())
        }),
    });
}

#[test]
fn nerf_checkpoints() {
    use pipeline::nerf::{Aabb, BackgroundMode, Dataset, NerfConfig, OccupancyConfig, Trainer, View, checkpoint};
    use pipeline::nn::HashEncodingConfig;
    let bound = Aabb { min: Vec3::new(-0.5, -0.5, 0.0), max: Vec3::new(0.5, 0.5, 0.5) };
    let target = Vec3::new(0.0, 0.0, 0.2);
    let views = [Vec3::new(0.0, -1.5, 1.0), Vec3::new(1.5, 0.2, 0.8)]
        .iter()
        .enumerate()
        .map(|(i, &eye)| View {
            camera: scenes::Camera::look_at(format!("view_{i}"), 8, 6, 40f32.to_radians(), eye, target),
            rgba: vec![[0.5, 0.4, 0.3, 1.0]; 48],
            mask: None,
            depth: None,
        })
        .collect();
    let data = Dataset { path: PathBuf::from("tiny/transforms.json"), views, bound };
    let config = NerfConfig {
        encoding: HashEncodingConfig { levels: 2, log2_table_size: 6, features: 2, n_min: 2, n_max: 8 },
        density_hidden: 4,
        color_hidden: 4,
        geo_features: 2,
        occupancy: OccupancyConfig { resolution: 4, ..Default::default() },
        target_samples_per_step: 1 << 8,
        max_rays_per_step: 16,
        background: BackgroundMode::Random,
        ..Default::default()
    };
    let mut trainer = Trainer::new(config, &data, vec![0, 1]).unwrap();
    trainer.step(&data).unwrap();
    let dir = scratch("nerf-seed");
    checkpoint::save(&trainer, &dir.join("a.ckpt")).unwrap();
    let seed = std::fs::read(dir.join("a.ckpt")).unwrap();
    check(Target {
        name: "nerf_checkpoint",
        file: Some("nerf.ckpt"),
        seeds: vec![seed],
        text: false,
        reseal: Some(reseal_fnv_tail),
        read: Box::new(|_, path| {
            let trainer = checkpoint::load(path).map_err(err)?;
            trainer.check_finite().expect("an accepted checkpoint is finite");
            Ok(())
        }),
    });
    std::fs::remove_dir_all(dir).ok();
}

/// Recomputes the trailing FNV-1a checksum of a prior or NeRF checkpoint file.
fn reseal_fnv_tail(b: &mut [u8]) {
    if b.len() >= 8 {
        let body = b.len() - 8;
        let sum = pipeline::nn::fnv1a64(&b[..body]);
        b[body..].copy_from_slice(&sum.to_le_bytes());
    }
}

#[test]
fn shape_priors() {
    use pipeline::complete::decoder::DecoderConfig;
    use pipeline::complete::prior::{PriorConfig, TrainConfig};
    use pipeline::complete::sdf::SampleConfig;
    use pipeline::complete::shapes::ShapeSetConfig;
    let config = PriorConfig {
        seed: 3,
        shapes: ShapeSetConfig { count: 2, ..Default::default() },
        samples: SampleConfig { per_shape: 300, ..Default::default() },
        decoder: DecoderConfig { latent_dim: 3, hidden: 6, layers_before: 1, layers_after: 1, octaves: 1 },
        train: TrainConfig { epochs: 2, shapes_per_batch: 2, samples_per_shape: 64, ..Default::default() },
        ..Default::default()
    };
    let set = pipeline::complete::training_set(&config).unwrap();
    let prior = pipeline::complete::train_prior(&config, &set, |_| {}).unwrap();
    let seed = prior.to_bytes().unwrap();
    check(Target {
        name: "prior",
        file: None,
        seeds: vec![seed],
        text: false,
        reseal: Some(reseal_fnv_tail),
        read: Box::new(|bytes, path| {
            let prior = pipeline::complete::Prior::from_bytes(bytes, path).map_err(err)?;
            let finite = prior.codes.iter().chain(prior.decoder.params().into_iter().flatten()).all(|v| v.is_finite());
            assert!(finite, "an accepted prior holds a non-finite weight or code");
            Ok(())
        }),
    });
}
