//! The benchmark report: `report.md` (images beside it) and a self-contained `report.html`
//! (images inlined), both rendered from one list of blocks built from a [`Results`], plus the
//! plain-text tables `bench run` prints.
use crate::config::Method;
use crate::results::{KindSummary, PAPER_TABLE1, PAPER_TABLE2, Results};
use anyhow::Context;
use base64::Engine;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One piece of the report.
enum Block {
    Heading(u8, String),
    Para(String),
    Table {
        head: Vec<String>,
        rows: Vec<Vec<String>>,
    },
    /// Images (caption, path relative to the report folder).
    Images(Vec<(String, PathBuf)>),
}

fn pct(v: Option<f64>) -> String {
    v.map_or("–".into(), |x| format!("{:.1} %", 100.0 * x))
}
fn num(v: Option<f64>, digits: usize) -> String {
    v.map_or("–".into(), |x| format!("{x:.digits$}"))
}

/// The σ sweep per (extraction, σ, glass kind), completeness and accuracy averaged over scenes.
fn sweep_rows(r: &Results) -> Vec<Vec<String>> {
    // (extraction, σ, kind) → (completeness sum, accuracy sum, completeness count, accuracy count)
    type Key = (crate::config::CloudExtraction, u32, String);
    let mut sums: BTreeMap<Key, (f64, f64, usize, usize)> = BTreeMap::new();
    for p in r.scenes.iter().flat_map(|s| &s.sigma_sweep) {
        for (kind, c) in &p.completeness_5mm {
            let e = sums.entry((p.extraction, p.sigma.to_bits(), kind.clone())).or_default();
            e.0 += c;
            e.2 += 1;
            if let Some(a) = p.accuracy_5mm.get(kind) {
                e.1 += a;
                e.3 += 1;
            }
        }
    }
    let mut rows: Vec<((crate::config::CloudExtraction, f32), Vec<String>)> = sums
        .into_iter()
        .map(|((extraction, bits, kind), (c, a, nc, na))| {
            let sigma = f32::from_bits(bits);
            let acc = (na > 0).then(|| a / na as f64);
            ((extraction, sigma), vec![extraction.name().into(), format!("{sigma}"), kind, pct(Some(c / nc as f64)), pct(acc)])
        })
        .collect();
    rows.sort_by(|a, b| a.0.0.cmp(&b.0.0).then(a.0.1.total_cmp(&b.0.1)).then_with(|| a.1[2].cmp(&b.1[2])));
    rows.into_iter().map(|(_, r)| r).collect()
}

fn rows_of<'a>(r: &'a Results, method: &'a str) -> impl Iterator<Item = &'a KindSummary> {
    r.summary.rows.iter().filter(move |x| x.method == method)
}

fn method_blurb(name: &str) -> &'static str {
    let Some(m) = Method::from_name(name) else { return "a method added through the registry" };
    match m {
        Method::Truth => "a dense sample of the true meshes and the desk around them: the ceiling",
        Method::Sensor => "the simulated structured-light camera (top-down, Gray code + phase shift), no completion",
        Method::Nerf => "the CPU instant-ngp NeRF's density cloud (σ threshold), no completion",
        Method::NerfPrior => "the paper's method: the NeRF cloud with the mugs completed by the DeepSDF-style prior",
        Method::Colmap => "COLMAP 3.8 on the same RGB views with the known poses (CPU: features, matching, triangulation)",
    }
}

fn blocks(r: &Results) -> Vec<Block> {
    let mut b = Vec::new();
    header(r, &mut b);
    table_one(r, &mut b);
    table_two(r, &mut b);
    reconstruction(r, &mut b);
    segmentation(r, &mut b);
    nerf_views(r, &mut b);
    stages_and_failures(r, &mut b);
    scenes(r, &mut b);
    b
}

/// The title, the run's provenance and the methods.
fn header(r: &Results, b: &mut Vec<Block>) {
    b.push(Block::Heading(1, format!("glassgrasp benchmark: {}", r.config.name)));
    b.push(Block::Para(format!(
        "glassgrasp {} (revision `{}`, source `{}`) · schema {} · config hash `{}` · shards {} · {} scene(s), {} failed · {} method run(s) failed · {} threads · {}",
        r.glassgrasp_version,
        r.revision,
        r.source_hash,
        r.schema_version,
        r.config_hash,
        r.shards.join(", "),
        r.summary.scenes,
        r.summary.failed_scenes,
        r.summary.failed_methods,
        r.threads,
        time_line(r)
    )));
    let mut methods = String::from(
        "Methods, each followed by the same segmentation, pose, grasp prediction and execution in the MuJoCo twin (UR3e + Robotiq 2F-85, ",
    );
    methods += &format!("{} mode, top {} grasps per object): ", r.config.twin.mode.name(), r.config.grasp.top_k);
    methods += &r.summary.methods().iter().map(|m| format!("**{m}**: {}", method_blurb(m))).collect::<Vec<_>>().join("; ");
    methods += ". Ground truth joins the predictions only in the scoring.";
    b.push(Block::Para(methods));
}

/// Table I: predicted grasp quality per method and kind, with the paper's.
fn table_one(r: &Results, b: &mut Vec<Block>) {
    b.push(Block::Heading(2, "Table I: predicted grasp quality".into()));
    b.push(Block::Para("Mean over objects of the best, top-5 mean and top-10 mean predicted score (1.1 − μ_min of the force-closure test); an object without grasps scores 0. AP: GraspNet-style average precision of the grasps against the true meshes. Paper (real mugs, incomplete → completed): max 0.7259 → 0.9327, top-5 mean 0.4799 → 0.8132, top-10 mean 0.4273 → 0.7485.".into()));
    let mut rows = Vec::new();
    for m in r.summary.methods() {
        for k in rows_of(r, m) {
            rows.push(vec![
                m.into(),
                k.kind.clone(),
                k.objects.to_string(),
                num(k.score_max, 4),
                num(k.score_top5_mean, 4),
                num(k.score_top10_mean, 4),
                num(k.ap, 3),
            ]);
        }
    }
    let paper = |i: usize| format!("{:.4} → {:.4}", PAPER_TABLE1[i].1, PAPER_TABLE1[i].2);
    rows.push(vec!["paper".into(), "mug (incomplete → completed)".into(), "–".into(), paper(0), paper(1), paper(2), "–".into()]);
    b.push(Block::Table {
        head: ["method", "kind", "objects", "max", "top-5 mean", "top-10 mean", "AP"].map(String::from).to_vec(),
        rows,
    });
}

/// Table II: grasp execution in the twin per method and kind, with the paper's.
fn table_two(r: &Results, b: &mut Vec<Block>) {
    b.push(Block::Heading(2, "Table II: grasp execution in the twin".into()));
    b.push(Block::Para("Attempts are objects × top-k; attempts without a predicted grasp count as `no grasp`; `transit collision` counts the attempts for which the twin's planner found no collision-free way from home to the pre-grasp (or the robot hit something on the way), `collision` those that hit something on the approach; `unstable` counts the attempts (within the outcome columns) in which some object moved faster than 2 m/s, a failure of the simulation whose outcome is not to be trusted. Paper (real robot): cylindrical cup 90.77 %, prismatic cup 87.72 %, mug incomplete 27.27 %, mug completed 83.78 %.".into()));
    let mut rows = Vec::new();
    for m in r.summary.methods() {
        for k in rows_of(r, m) {
            let e = &k.execution;
            let paper = PAPER_TABLE2
                .iter()
                .find(|(kind, pm, _)| *kind == k.kind && *pm == m)
                .map(|(_, _, v)| pct(Some(*v)))
                .unwrap_or("–".into());
            rows.push(vec![
                m.into(),
                k.kind.clone(),
                e.attempts.to_string(),
                pct(k.success_rate),
                e.unreachable.to_string(),
                e.transit_collision.to_string(),
                e.collision.to_string(),
                e.empty.to_string(),
                e.slipped.to_string(),
                e.no_grasp.to_string(),
                e.unstable.to_string(),
                paper,
            ]);
        }
    }
    b.push(Block::Table {
        head: [
            "method",
            "kind",
            "attempts",
            "success",
            "unreachable",
            "transit collision",
            "collision",
            "empty",
            "slipped",
            "no grasp",
            "unstable",
            "paper",
        ]
        .map(String::from)
        .to_vec(),
        rows,
    });
    b.push(Block::Images(vec![("Twin success per object kind and method".into(), PathBuf::from("figures/success.svg"))]));
}

/// Reconstruction figures per method and kind, and the NeRF σ sweep.
fn reconstruction(r: &Results, b: &mut Vec<Block>) {
    b.push(Block::Heading(2, "Reconstruction".into()));
    b.push(Block::Para(format!(
        "Per object, the points of the cloud the grasp stage saw whose nearest true surface is that object's (within {:.0} mm, above the {:.0} mm desk band), against a dense sample of its true surface without the desk-contact faces; means over objects.",
        1e3 * crate::layout::ATTRIBUTION_M,
        1e3 * crate::layout::DESK_BAND_M
    )));
    let mut rows = Vec::new();
    for m in r.summary.methods() {
        for k in rows_of(r, m) {
            let g = |v: &Vec<f64>, i: usize| pct(v.get(i).copied());
            rows.push(vec![
                m.into(),
                k.kind.clone(),
                num(k.chamfer_mm, 2),
                g(&k.accuracy, 0),
                g(&k.accuracy, 1),
                g(&k.completeness, 0),
                g(&k.completeness, 1),
                g(&k.fscore, 0),
                g(&k.fscore, 1),
            ]);
        }
    }
    b.push(Block::Table {
        head: ["method", "kind", "Chamfer (mm)", "acc@2mm", "acc@5mm", "comp@2mm", "comp@5mm", "F@2mm", "F@5mm"]
            .map(String::from)
            .to_vec(),
        rows,
    });
    if r.scenes.iter().any(|s| !s.sigma_sweep.is_empty()) {
        b.push(Block::Images(vec![(
            "NeRF glass completeness at 5 mm vs the density threshold σ".into(),
            PathBuf::from("figures/sigma.svg"),
        )]));
        b.push(Block::Table {
            head: ["extraction", "σ (1/m)", "kind", "comp@5mm", "acc@5mm"].map(String::from).to_vec(),
            rows: sweep_rows(r),
        });
    }
}

/// Segmentation and pose errors per method and kind.
fn segmentation(r: &Results, b: &mut Vec<Block>) {
    b.push(Block::Heading(2, "Segmentation and pose".into()));
    let mut rows = Vec::new();
    for m in r.summary.methods() {
        for k in rows_of(r, m) {
            rows.push(vec![
                m.into(),
                k.kind.clone(),
                pct(Some(k.segmented)),
                num(k.iou, 3),
                num(k.centre_error_mm, 1),
                num(k.height_error_mm, 1),
                num(k.yaw_error_deg, 1),
            ]);
        }
    }
    b.push(Block::Table {
        head: ["method", "kind", "segmented", "IoU", "centre error (mm)", "|height error| (mm)", "mug yaw error (°)"]
            .map(String::from)
            .to_vec(),
        rows,
    });
}

/// The NeRF's held-out view figures per scene (where a NeRF ran).
fn nerf_views(r: &Results, b: &mut Vec<Block>) {
    if r.scenes.iter().any(|s| s.nerf_views.is_some()) {
        b.push(Block::Heading(2, "NeRF held-out views".into()));
        let rows = r
            .scenes
            .iter()
            .filter_map(|s| s.nerf_views.as_ref().map(|v| (s, v)))
            .map(|(s, v)| {
                vec![
                    s.key.clone(),
                    v.views.to_string(),
                    num(v.psnr_db, 2),
                    num(v.psnr_reference_db, 2),
                    num(v.noise_psnr_db, 2),
                    num(v.ssim, 3),
                    format!("{} / {}", num(v.depth_mae_glass_mm, 1), num(v.median_depth_mae_glass_mm, 1)),
                    format!("{} / {}", num(v.depth_mae_opaque_mm, 1), num(v.median_depth_mae_opaque_mm, 1)),
                    v.steps.to_string(),
                    format!("{:.0} k", v.samples_per_s / 1e3),
                    v.device.clone(),
                ]
            })
            .collect();
        b.push(Block::Table {
            head: [
                "scene",
                "views",
                "PSNR (dB)",
                "PSNR vs clean reference (dB)",
                "training images' noise PSNR (dB)",
                "SSIM",
                "depth MAE glass, expected / median (mm)",
                "depth MAE opaque, expected / median (mm)",
                "steps",
                "samples/s",
                "trained on",
            ]
            .map(String::from)
            .to_vec(),
            rows,
        });
    }
}

/// Time per stage and the recorded failures.
fn stages_and_failures(r: &Results, b: &mut Vec<Block>) {
    b.push(Block::Heading(2, "Time per stage".into()));
    let rows = r.summary.stage_s.iter().map(|(k, v)| vec![k.clone(), format!("{v:.1}")]).collect();
    b.push(Block::Table { head: vec!["stage".into(), "wall time, all scenes (s)".into()], rows });

    let failures = r.failures();
    if !failures.is_empty() {
        b.push(Block::Heading(2, "Failures".into()));
        for f in failures {
            b.push(Block::Para(format!("`{}`", f.replace('`', "'"))));
        }
    }
}

/// Per scene: its objects and figures.
fn scenes(r: &Results, b: &mut Vec<Block>) {
    b.push(Block::Heading(2, "Scenes".into()));
    for s in &r.scenes {
        b.push(Block::Heading(3, s.key.clone()));
        let objs: Vec<String> = s
            .objects
            .iter()
            .map(|o| format!("{} {} ({}{})", o.id, o.name, o.kind, if o.transparent { ", glass" } else { "" }))
            .collect();
        b.push(Block::Para(format!("Objects: {}.", objs.join(", "))));
        let fig = |name: &str| PathBuf::from("scenes").join(&s.key).join("figures").join(name);
        let mut images = vec![("Render (first panoramic view)".to_string(), fig("render.png"))];
        images.push(("Top-down depth: truth | structured-light sensor (black: no return)".into(), fig("depth_sensor.png")));
        images.push(("Held-out view depth: truth | NeRF expected depth".into(), fig("depth_nerf.png")));
        b.push(Block::Images(images));
        let mut clouds = Vec::new();
        let mut grasps = Vec::new();
        for m in &s.methods {
            let md = crate::layout::method_dir(&m.method);
            clouds.push((format!("{} cloud (colour: height 0–15 cm)", m.method), fig(&format!("cloud_{md}.png"))));
            grasps.push((
                format!("{} grasps (green success, yellow slipped, red other failure)", m.method),
                fig(&format!("grasps_{md}.png")),
            ));
        }
        b.push(Block::Images(clouds));
        b.push(Block::Images(grasps));
    }
}

fn markdown(blocks: &[Block], dir: &Path) -> String {
    let mut s = String::new();
    for b in blocks {
        match b {
            Block::Heading(level, t) => s += &format!("{} {t}\n\n", "#".repeat(*level as usize)),
            Block::Para(t) => s += &format!("{t}\n\n"),
            Block::Table { head, rows } => {
                s += &format!("| {} |\n|{}|\n", head.join(" | "), head.iter().map(|_| "---").collect::<Vec<_>>().join("|"));
                for r in rows {
                    s += &format!("| {} |\n", r.join(" | "));
                }
                s += "\n";
            }
            Block::Images(list) => {
                for (caption, path) in list.iter().filter(|(_, p)| dir.join(p).is_file()) {
                    s += &format!("![{caption}]({})\n*{caption}*\n\n", path.display());
                }
            }
        }
    }
    s
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// Markdown's `**bold**` and `` `code` `` in a paragraph, as HTML.
fn inline(s: &str) -> String {
    let mut out = String::new();
    let (mut bold, mut code) = (false, false);
    let e = html_escape(s);
    let mut rest = e.as_str();
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix("**") {
            out += if bold { "</b>" } else { "<b>" };
            bold = !bold;
            rest = r;
        } else if let Some(r) = rest.strip_prefix('`') {
            out += if code { "</code>" } else { "<code>" };
            code = !code;
            rest = r;
        } else {
            let c = rest.chars().next().unwrap_or(' ');
            out.push(c);
            rest = &rest[c.len_utf8()..];
        }
    }
    out
}

fn html(blocks: &[Block], dir: &Path, title: &str) -> anyhow::Result<String> {
    let mut s = format!(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>{}</title><style>body{{font-family:sans-serif;max-width:1200px;margin:2em auto;color:#222}}table{{border-collapse:collapse;margin:1em 0}}td,th{{border:1px solid #ccc;padding:3px 8px;text-align:right}}td:first-child,td:nth-child(2),th{{text-align:left}}figure{{display:inline-block;margin:6px;vertical-align:top}}figcaption{{font-size:12px;max-width:420px}}img{{image-rendering:pixelated;max-width:640px}}code{{background:#f4f4f4}}</style></head><body>",
        html_escape(title)
    );
    for b in blocks {
        match b {
            Block::Heading(level, t) => s += &format!("<h{level}>{}</h{level}>", html_escape(t)),
            Block::Para(t) => s += &format!("<p>{}</p>", inline(t)),
            Block::Table { head, rows } => {
                s += "<table><tr>";
                for h in head {
                    s += &format!("<th>{}</th>", html_escape(h));
                }
                s += "</tr>";
                for r in rows {
                    s += "<tr>";
                    for c in r {
                        s += &format!("<td>{}</td>", html_escape(c));
                    }
                    s += "</tr>";
                }
                s += "</table>";
            }
            Block::Images(list) => {
                for (caption, path) in list {
                    let full = dir.join(path);
                    let Ok(bytes) = std::fs::read(&full) else { continue };
                    let body = if path.extension().is_some_and(|e| e == "svg") {
                        String::from_utf8_lossy(&bytes).into_owned()
                    } else {
                        format!(
                            "<img src=\"data:image/png;base64,{}\" alt=\"{}\">",
                            base64::engine::general_purpose::STANDARD.encode(&bytes),
                            html_escape(caption)
                        )
                    };
                    s += &format!("<figure>{body}<figcaption>{}</figcaption></figure>", html_escape(caption));
                }
            }
        }
    }
    s += "</body></html>\n";
    Ok(s)
}

/// Writes `report.md`, `report.html` and the plots (`figures/*.svg`) into `dir`, the folder of
/// the results file (scene figures are read from `dir/scenes/<key>/figures/`).
pub fn write(dir: &Path, r: &Results) -> anyhow::Result<()> {
    let figs = dir.join("figures");
    std::fs::create_dir_all(&figs).with_context(|| format!("creating {}", figs.display()))?;
    scenes::mesh::write_atomic(&figs.join("success.svg"), crate::figures::success_svg(r).as_bytes())?;
    if let Some(svg) = crate::figures::sigma_svg(r) {
        scenes::mesh::write_atomic(&figs.join("sigma.svg"), svg.as_bytes())?;
    }
    let b = blocks(r);
    scenes::mesh::write_atomic(&dir.join("report.md"), markdown(&b, dir).as_bytes())?;
    scenes::mesh::write_atomic(
        &dir.join("report.html"),
        html(&b, dir, &format!("glassgrasp benchmark: {}", r.config.name))?.as_bytes(),
    )?;
    Ok(())
}

/// The main tables as aligned plain text, for the terminal.
pub fn tables_text(r: &Results) -> String {
    let mut s = format!(
        "\n{:<11} {:<16} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8}\n",
        "method", "kind", "success", "attempts", "F@5mm", "comp@5", "chamfer", "IoU", "max"
    );
    for row in &r.summary.rows {
        s += &format!(
            "{:<11} {:<16} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8}\n",
            row.method,
            row.kind,
            pct(row.success_rate),
            row.execution.attempts,
            pct(row.fscore.get(1).copied()),
            pct(row.completeness.get(1).copied()),
            num(row.chamfer_mm, 2),
            num(row.iou, 3),
            num(row.score_max, 3)
        );
    }
    s += &time_line(r);
    s += "\n";
    s
}

/// This run's wall time, what the stages took when they ran (cached ones included) and the
/// peak memory.
fn time_line(r: &Results) -> String {
    let cached: usize = r.scenes.iter().map(|s| s.cached_stages.len()).sum();
    let computed: f64 = r.summary.stage_s.values().sum();
    let mut line = format!("wall time {:.1} min", r.wall_s / 60.0);
    if cached > 0 {
        line += &format!(" ({cached} stages reused from the cache; the stages took {:.1} min when they ran)", computed / 60.0);
    }
    line + &format!(", peak memory {:.0} MB", r.peak_memory_mb)
}
