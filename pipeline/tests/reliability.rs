//! Inputs that used to panic, abort or loop, and a NaN NeRF that used to train on unnoticed
//! (issue 22, items 1–3): each is now an error naming the element, field or step, and the valid
//! neighbour of each input still works.
use glam::Vec3;
use pipeline::PointCloud;
use pipeline::cloud::ply::{encode_ply, parse_ply};
use pipeline::cloud::{PlyEncoding, read_ply};
use pipeline::nerf::checkpoint;
use pipeline::nerf::{Aabb, BackgroundMode, Dataset, NerfConfig, OccupancyConfig, Trainer, View};
use pipeline::nn::{AdamConfig, HashEncodingConfig};
use scenes::Camera;
use std::path::{Path, PathBuf};

// ---------------------------------------------------------------------------------------------
// PLY element counts
// ---------------------------------------------------------------------------------------------

/// A binary little-endian PLY: `before` (header lines of elements ahead of the vertices), the
/// `vertex` element of `count` instances of `float x y z`, `after` (elements behind them), then
/// the given points as the body.
fn binary_ply(before: &str, count: &str, after: &str, points: &[[f32; 3]]) -> Vec<u8> {
    let mut b = format!(
        "ply\nformat binary_little_endian 1.0\n{before}element vertex {count}\nproperty float x\nproperty float y\nproperty float z\n{after}end_header\n"
    )
    .into_bytes();
    for p in points {
        for v in p {
            b.extend_from_slice(&v.to_le_bytes());
        }
    }
    b
}

fn ply_err(bytes: &[u8]) -> String {
    parse_ply(Path::new("hostile.ply"), bytes).unwrap_err().to_string()
}

const TWO: [[f32; 3]; 2] = [[1.0, 2.0, 3.0], [-4.0, 5.5, 6.0]];

#[test]
fn ply_vertex_count_of_u64_max_is_an_error_naming_the_element() {
    // Was: capacity overflow panic in `reserve`.
    let e = ply_err(&binary_ply("", "18446744073709551615", "", &TWO));
    assert!(e.contains("hostile.ply") && e.contains("element `vertex`") && e.contains("18446744073709551615"), "{e}");
    assert!(e.contains("do not fit in the 24 bytes after the header"), "{e}");
    // The same count in ASCII ends cleanly at the end of the file.
    let ascii = "ply\nformat ascii 1.0\nelement vertex 18446744073709551615\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n";
    let e = ply_err(ascii.as_bytes());
    assert!(e.contains("element `vertex` instance 1") && e.contains("file ends early"), "{e}");
}

#[test]
fn ply_vertex_count_larger_than_the_file_is_an_error_not_an_allocation() {
    // Was: an abort on a 12 TB allocation.
    let e = ply_err(&binary_ply("", "1000000000000", "", &TWO));
    assert!(e.contains("element `vertex`: 1000000000000 instances of at least 12 bytes"), "{e}");
    assert!(e.contains("12000000000000 bytes") && e.contains("24 bytes after the header"), "{e}");
    // Big endian too: a valid one-point file whose header claims one point more.
    let valid = encode_ply(&PointCloud::from_points(vec![Vec3::ONE]), PlyEncoding::BinaryBigEndian).unwrap();
    let text = String::from_utf8_lossy(&valid[..valid.len() - 12]).replace("element vertex 1\n", "element vertex 2\n");
    let mut grown = text.into_bytes();
    grown.extend_from_slice(&valid[valid.len() - 12..]);
    let e = ply_err(&grown);
    assert!(e.contains("element `vertex`: 2 instances") && e.contains("12 bytes after the header"), "{e}");
    // ASCII: the reservation is capped by the body, the count fails at the end of the file.
    let ascii = "ply\nformat ascii 1.0\nelement vertex 1000000000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n4 5 6\n";
    let e = ply_err(ascii.as_bytes());
    assert!(e.contains("element `vertex` instance 2") && e.contains("expected 1000000000000 instances"), "{e}");
    // An element ahead of the vertices counts too (each face holds its list count at least).
    let e = ply_err(&binary_ply("element face 1000000000000\nproperty list uchar int vertex_indices\n", "2", "", &TWO));
    assert!(e.contains("element `face`: 1000000000000 instances of at least 1 bytes"), "{e}");
}

#[test]
fn ply_element_without_properties_is_skipped_at_once() {
    // Was: 10¹⁵ iterations of an empty loop (the binary reader never finished).
    let start = std::time::Instant::now();
    let bytes = binary_ply("element junk 1000000000000000\n", "2", "", &TWO);
    let c = parse_ply(Path::new("junk.ply"), &bytes).unwrap();
    assert_eq!(c.points, vec![Vec3::new(1.0, 2.0, 3.0), Vec3::new(-4.0, 5.5, 6.0)]);
    let ascii = "ply\nformat ascii 1.0\nelement junk 1000000000000000\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n-4 5.5 6\n";
    let c = parse_ply(Path::new("junk.ply"), ascii.as_bytes()).unwrap();
    assert_eq!(c.points, vec![Vec3::new(1.0, 2.0, 3.0), Vec3::new(-4.0, 5.5, 6.0)]);
    assert!(start.elapsed().as_secs_f64() < 1.0, "{:?}", start.elapsed());
}

#[test]
fn ply_counts_that_fit_still_read() {
    // Exactly the bytes the count needs, elements behind the vertices are never read (their
    // count does not matter), and a written file reads back from disk.
    let c = parse_ply(
        Path::new("ok.ply"),
        &binary_ply("", "2", "element face 1000000000000\nproperty list uchar int vertex_indices\n", &TWO),
    )
    .unwrap();
    assert_eq!(c.len(), 2);
    assert!(ply_err(&binary_ply("", "3", "", &TWO)).contains("element `vertex`: 3 instances"));
    let dir = std::env::temp_dir().join(format!("gg-reliability-ply-{}", std::process::id()));
    let cloud = PointCloud::from_points(TWO.iter().map(|p| Vec3::from_array(*p)).collect());
    for enc in [PlyEncoding::Ascii, PlyEncoding::BinaryLittleEndian, PlyEncoding::BinaryBigEndian] {
        let p = dir.join(format!("{enc:?}.ply"));
        pipeline::cloud::write_ply(&p, &cloud, enc).unwrap();
        assert_eq!(read_ply(&p).unwrap().points, cloud.points, "{enc:?}");
    }
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn ply_list_longer_than_the_file_is_an_error() {
    let mut b = b"ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty list uint float ids\nproperty float x\nproperty float y\nproperty float z\nend_header\n".to_vec();
    b.extend_from_slice(&u32::MAX.to_le_bytes());
    b.extend_from_slice(&[0u8; 12]);
    let e = ply_err(&b);
    assert!(e.contains("element `vertex` instance 0 property `ids`") && e.contains("list"), "{e}");
}

// ---------------------------------------------------------------------------------------------
// NeRF configuration and training
// ---------------------------------------------------------------------------------------------

const BOUND: Aabb = Aabb { min: Vec3::new(-0.5, -0.5, 0.0), max: Vec3::new(0.5, 0.5, 0.5) };

/// Two 8×6 views of the bound, every pixel `rgba`.
fn tiny_data(rgba: [f32; 4]) -> Dataset {
    let target = Vec3::new(0.0, 0.0, 0.2);
    let views = [Vec3::new(0.0, -1.5, 1.0), Vec3::new(1.5, 0.2, 0.8)]
        .iter()
        .enumerate()
        .map(|(i, &eye)| View {
            camera: Camera::look_at(format!("view_{i}"), 8, 6, 40f32.to_radians(), eye, target),
            rgba: vec![rgba; 48],
            mask: None,
            depth: None,
        })
        .collect();
    Dataset { path: PathBuf::from("tiny/transforms.json"), views, bound: BOUND }
}

/// A NeRF small enough for a step to take milliseconds.
fn tiny_config() -> NerfConfig {
    NerfConfig {
        encoding: HashEncodingConfig { levels: 2, log2_table_size: 8, features: 2, n_min: 2, n_max: 8 },
        density_hidden: 8,
        color_hidden: 8,
        geo_features: 4,
        occupancy: OccupancyConfig { resolution: 8, ..Default::default() },
        target_samples_per_step: 1 << 10,
        max_rays_per_step: 64,
        background: BackgroundMode::Random,
        ..Default::default()
    }
}

fn trainer_err(cfg: NerfConfig) -> String {
    Trainer::new(cfg, &tiny_data([0.5, 0.5, 0.5, 1.0]), vec![0, 1]).unwrap_err().to_string()
}

#[test]
fn zero_width_nerf_layers_are_errors_naming_the_field() {
    // Was: "chunk size must be non-zero" from the first forward pass.
    let e = trainer_err(NerfConfig { density_hidden: 0, ..tiny_config() });
    assert!(e.contains("config.density_hidden") && e.contains("0:"), "{e}");
    let e = trainer_err(NerfConfig { color_hidden: 0, ..tiny_config() });
    assert!(e.contains("config.color_hidden"), "{e}");
    let e = trainer_err(NerfConfig { geo_features: 0, ..tiny_config() });
    assert!(e.contains("config.geo_features"), "{e}");
    let e = trainer_err(NerfConfig { color_layers: 1_000_000, ..tiny_config() });
    assert!(e.contains("config.color_layers") && e.contains("1000000"), "{e}");
}

#[test]
fn out_of_range_optimiser_and_sampling_settings_are_errors_naming_the_field() {
    // Was: β₁ = 1 trained to a NaN model and saved it.
    let adam = |a: AdamConfig| NerfConfig { adam: a, ..tiny_config() };
    for (cfg, field) in [
        (adam(AdamConfig { beta1: 1.0, ..Default::default() }), "config.adam.beta1"),
        (adam(AdamConfig { beta2: 1.0, ..Default::default() }), "config.adam.beta2"),
        (adam(AdamConfig { lr: 0.0, ..Default::default() }), "config.adam.lr"),
        (adam(AdamConfig { lr: f32::NAN, ..Default::default() }), "config.adam.lr"),
        (adam(AdamConfig { epsilon: -1e-15, ..Default::default() }), "config.adam.epsilon"),
        (NerfConfig { max_samples_per_ray: 0, ..tiny_config() }, "config.max_samples_per_ray"),
        (NerfConfig { min_transmittance: 0.0, ..tiny_config() }, "config.min_transmittance"),
        (NerfConfig { min_transmittance: 1.0, ..tiny_config() }, "config.min_transmittance"),
    ] {
        let e = trainer_err(cfg);
        assert!(e.contains(field), "{field}: {e}");
    }
}

#[test]
fn a_checkpoint_with_a_zero_width_layer_is_an_error_not_a_panic() {
    let data = tiny_data([0.5, 0.5, 0.5, 1.0]);
    let t = Trainer::new(tiny_config(), &data, vec![0, 1]).unwrap();
    let dir = std::env::temp_dir().join(format!("gg-reliability-ckpt-{}", std::process::id()));
    let path = dir.join("model.ggnerf");
    checkpoint::save(&t, &path).unwrap();
    assert!(checkpoint::load(&path).is_ok());
    // Rewrite the header's `color_hidden` to 0 (same length, so the layout stays valid).
    let mut bytes = std::fs::read(&path).unwrap();
    let n = u64::from_le_bytes(bytes[8..16].try_into().unwrap()) as usize;
    let header = String::from_utf8(bytes[16..16 + n].to_vec()).unwrap();
    assert!(header.contains("\"color_hidden\":8"), "{header}");
    bytes.splice(16..16 + n, header.replace("\"color_hidden\":8", "\"color_hidden\":0").into_bytes());
    reseal(&mut bytes);
    std::fs::write(&path, &bytes).unwrap();
    let e = checkpoint::load(&path).unwrap_err().to_string();
    assert!(e.contains("model.ggnerf") && e.contains("config.color_hidden"), "{e}");
    std::fs::remove_dir_all(dir).ok();
}

/// Replaces the trailing checksum of an edited checkpoint with that of its new contents.
fn reseal(bytes: &mut Vec<u8>) {
    bytes.truncate(bytes.len() - 8);
    let sum = pipeline::nn::fnv1a64(bytes);
    bytes.extend_from_slice(&sum.to_le_bytes());
}

/// A saved checkpoint of the tiny model, in its own folder (removed by the caller).
fn saved_checkpoint(tag: &str) -> (Trainer, PathBuf) {
    let data = tiny_data([0.5, 0.5, 0.5, 1.0]);
    let t = Trainer::new(tiny_config(), &data, vec![0, 1]).unwrap();
    let dir = std::env::temp_dir().join(format!("gg-reliability-{tag}-{}", std::process::id()));
    let path = dir.join("model.ggnerf");
    checkpoint::save(&t, &path).unwrap();
    (t, path)
}

/// Was: a flipped bit in the tensors was loaded as a different model (issue 22 item 3).
#[test]
fn a_checkpoint_with_a_flipped_byte_is_refused_naming_the_checksum() {
    let (_, path) = saved_checkpoint("flip");
    let mut bytes = std::fs::read(&path).unwrap();
    let n = u64::from_le_bytes(bytes[8..16].try_into().unwrap()) as usize;
    // A byte inside the first tensor (the hash encoding).
    bytes[16 + n + 5] ^= 0x10;
    std::fs::write(&path, &bytes).unwrap();
    let e = checkpoint::load(&path).unwrap_err().to_string();
    assert!(e.contains("model.ggnerf") && e.contains("checksum mismatch"), "{e}");
    std::fs::remove_dir_all(path.parent().unwrap()).ok();
}

/// Was: an all-NaN model (written by hand or by an old build) loaded and rendered black.
#[test]
fn a_checkpoint_with_nan_weights_is_refused_naming_the_tensor() {
    let (t, path) = saved_checkpoint("nan");
    let mut bytes = std::fs::read(&path).unwrap();
    let n = u64::from_le_bytes(bytes[8..16].try_into().unwrap()) as usize;
    let start = 16 + n;
    let len = t.model.encoding.params.len();
    for v in bytes[start..start + 4 * len].chunks_exact_mut(4) {
        v.copy_from_slice(&f32::NAN.to_le_bytes());
    }
    reseal(&mut bytes);
    std::fs::write(&path, &bytes).unwrap();
    let e = checkpoint::load(&path).unwrap_err().to_string();
    assert!(e.contains("model.ggnerf") && e.contains("`encoding`[0] is NaN"), "{e}");
    // The first layout (no checksum) is checked for finiteness too.
    bytes.truncate(bytes.len() - 8);
    bytes[..8].copy_from_slice(b"GGNERF01");
    std::fs::write(&path, &bytes).unwrap();
    let e = checkpoint::load(&path).unwrap_err().to_string();
    assert!(e.contains("model.ggnerf") && e.contains("`encoding`[0] is NaN"), "{e}");
    std::fs::remove_dir_all(path.parent().unwrap()).ok();
}

/// A checkpoint written before `floor_coverage` and `loss` existed was trained in the scene bound
/// with L2: it loads so, not with the new defaults (which would give its network another bound).
#[test]
fn a_checkpoint_from_before_the_floor_bound_keeps_the_scene_bound() {
    let data = tiny_data([0.5, 0.5, 0.5, 1.0]);
    let t = Trainer::new(tiny_config(), &data, vec![0, 1]).unwrap();
    assert_ne!(t.model.bound, t.model.region, "the default bound reaches over the floor");
    let dir = std::env::temp_dir().join(format!("gg-reliability-old-ckpt-{}", std::process::id()));
    let path = dir.join("model.ggnerf");
    checkpoint::save(&t, &path).unwrap();
    let mut bytes = std::fs::read(&path).unwrap();
    let n = u64::from_le_bytes(bytes[8..16].try_into().unwrap()) as usize;
    let header = String::from_utf8(bytes[16..16 + n].to_vec()).unwrap();
    let old = header.replace("\"floor_coverage\":0.9,", "").replace("\"loss\":\"huber\",", "");
    assert_eq!(old.len() + 36, header.len(), "both fields removed: {header}");
    bytes.splice(8..16 + n, (old.len() as u64).to_le_bytes().into_iter().chain(old.into_bytes()));
    // The first layout: magic GGNERF01 and no checksum.
    bytes.truncate(bytes.len() - 8);
    bytes[..8].copy_from_slice(b"GGNERF01");
    std::fs::write(&path, &bytes).unwrap();
    let loaded = checkpoint::load(&path).unwrap();
    assert_eq!(loaded.model.bound, loaded.model.region);
    assert_eq!(loaded.model.config.loss, pipeline::nerf::ColorLoss::L2);
    assert_eq!(loaded.model.encoding.params, t.model.encoding.params);
    std::fs::remove_dir_all(dir).ok();
}

/// `nerf cloud --first-hit-weight nan` (or a weight ≥ 1, which no sample reaches) is an error
/// naming the setting, before the grid is queried.
#[test]
fn a_density_cloud_with_an_impossible_first_hit_weight_is_an_error() {
    let data = tiny_data([0.5, 0.5, 0.5, 1.0]);
    let t = Trainer::new(tiny_config(), &data, vec![0, 1]).unwrap();
    for w in [f32::NAN, 1.0, -0.5] {
        let cfg = pipeline::nerf::DensityCloudConfig { first_hit_weight: w, visible_only: true, ..Default::default() };
        let e = pipeline::nerf::density_cloud(&t.model, &t.grid, &t.cameras, &cfg).unwrap_err().to_string();
        assert!(e.contains("first_hit_weight"), "{w}: {e}");
    }
}

#[test]
fn a_finite_run_trains_through_the_checked_step() {
    let data = tiny_data([0.8, 0.3, 0.2, 1.0]);
    let mut t = Trainer::new(tiny_config(), &data, vec![0, 1]).unwrap();
    for k in 1..=3 {
        let s = t.step(&data).unwrap();
        assert_eq!(s.step, k);
        assert!(s.loss.is_finite() && s.samples > 0, "{s:?}");
    }
    t.check_finite().unwrap();
}

#[test]
fn a_non_finite_loss_stops_training_naming_the_step_and_leaves_the_model_as_it_was() {
    // Every pixel NaN: the first batch's loss is NaN.
    let data = tiny_data([f32::NAN, 0.5, 0.5, 1.0]);
    let mut t = Trainer::new(tiny_config(), &data, vec![0, 1]).unwrap();
    let before = t.model.clone();
    let e = t.step(&data).unwrap_err().to_string();
    assert!(e.contains("training step 1") && e.contains("loss NaN") && e.contains("not applied"), "{e}");
    assert_eq!(t.model, before, "the refused step changed the model");
    t.check_finite().unwrap();
}

#[test]
fn a_non_finite_parameter_is_found_and_named() {
    let data = tiny_data([0.5, 0.5, 0.5, 1.0]);
    let mut t = Trainer::new(tiny_config(), &data, vec![0, 1]).unwrap();
    t.model.color.layers[1].weights[5] = f32::INFINITY;
    let e = t.check_finite().unwrap_err().to_string();
    assert!(e.contains("after step 0") && e.contains("`color.1.w`[5] is inf"), "{e}");
    // Training on it stops too (through its gradient or the check after the update).
    assert!(t.step(&data).is_err());
    t.model.color.layers[1].weights[5] = 0.0;
    t.adam_encoding.v[7] = f32::NAN;
    let e = t.check_finite().unwrap_err().to_string();
    assert!(e.contains("`adam.encoding.v`[7] is NaN"), "{e}");
}
