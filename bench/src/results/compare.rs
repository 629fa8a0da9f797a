//! `bench compare`: every changed figure of two results, and which changed for the worse by more
//! than its tolerance (in the figure's unit).
use super::{KindSummary, Summary};
use anyhow::{Context, bail};
use std::collections::BTreeMap;

/// One line of `bench compare`: a figure of a (method, kind) row in both files.
#[derive(Debug, Clone, PartialEq)]
pub struct Change {
    /// `method/kind`.
    pub row: String,
    /// Figure name.
    pub figure: &'static str,
    /// Value in the first file.
    pub before: Option<f64>,
    /// Value in the second file.
    pub after: Option<f64>,
    /// Whether the change is worse by more than the tolerance.
    pub regression: bool,
}

/// A figure of the summary rows that `bench compare` checks.
pub struct Figure {
    /// Name, as `bench compare` prints it and `--tolerance <name>=<value>` names it.
    pub name: &'static str,
    /// Unit of the figure and of its tolerance.
    pub unit: &'static str,
    /// Whether a higher value is better.
    pub higher_is_better: bool,
    /// Default tolerance: a change for the worse within it is no regression, in `unit`.
    pub tolerance: f64,
    /// The figure of a row.
    pub get: fn(&KindSummary) -> Option<f64>,
}

/// The figures `bench compare` checks, each with its unit and default tolerance.
pub const FIGURES: [Figure; 8] = [
    Figure { name: "success_rate", unit: "share", higher_is_better: true, tolerance: 0.05, get: |r| r.success_rate },
    Figure { name: "fscore@5mm", unit: "share", higher_is_better: true, tolerance: 0.05, get: |r| r.fscore.get(1).copied() },
    Figure {
        name: "completeness@5mm",
        unit: "share",
        higher_is_better: true,
        tolerance: 0.05,
        get: |r| r.completeness.get(1).copied(),
    },
    Figure { name: "chamfer_mm", unit: "mm", higher_is_better: false, tolerance: 0.5, get: |r| r.chamfer_mm },
    Figure { name: "iou", unit: "share", higher_is_better: true, tolerance: 0.05, get: |r| r.iou },
    Figure { name: "centre_error_mm", unit: "mm", higher_is_better: false, tolerance: 1.0, get: |r| r.centre_error_mm },
    Figure { name: "score_max", unit: "score (1.1 − μ)", higher_is_better: true, tolerance: 0.05, get: |r| r.score_max },
    Figure { name: "ap", unit: "share", higher_is_better: true, tolerance: 0.05, get: |r| r.ap },
];

/// The tolerance of every figure: the defaults of [`FIGURES`] with `overrides`
/// (`<figure>=<value>`, in the figure's unit) applied. Unknown figures and negative or
/// non-finite values are errors.
pub fn tolerances(overrides: &[String]) -> anyhow::Result<BTreeMap<&'static str, f64>> {
    let mut t: BTreeMap<&'static str, f64> = FIGURES.iter().map(|f| (f.name, f.tolerance)).collect();
    let names = || FIGURES.iter().map(|f| f.name).collect::<Vec<_>>().join(", ");
    for o in overrides {
        let Some((name, value)) = o.split_once('=') else {
            bail!("--tolerance {o:?}: expected <figure>=<value>, e.g. success_rate=0.03 (figures: {})", names())
        };
        let Some(f) = FIGURES.iter().find(|f| f.name == name.trim()) else {
            bail!("--tolerance {o:?}: no figure {:?} (figures: {})", name.trim(), names())
        };
        let v: f64 = value.trim().parse().with_context(|| format!("--tolerance {o:?}: {:?} is not a number", value.trim()))?;
        if !v.is_finite() || v < 0.0 {
            bail!("--tolerance {o:?}: the tolerance must be a finite value ≥ 0 ({})", f.unit);
        }
        t.insert(f.name, v);
    }
    Ok(t)
}

/// Compares the tables of two results. A figure regresses when it gets worse by more than its
/// tolerance (`tolerances`, in the figure's unit; see [`FIGURES`]), or disappears.
pub fn compare(a: &Summary, b: &Summary, tolerances: &BTreeMap<&'static str, f64>) -> Vec<Change> {
    let mut out = Vec::new();
    let find = |r: &Summary, method: &str, kind: &str| r.rows.iter().find(|x| x.method == method && x.kind == kind).cloned();
    // Rows in the order the results list them (methods in config order).
    let mut keys: Vec<(String, String)> = Vec::new();
    for r in a.rows.iter().chain(&b.rows) {
        if !keys.iter().any(|(m, k)| *m == r.method && *k == r.kind) {
            keys.push((r.method.clone(), r.kind.clone()));
        }
    }
    for (method, kind) in keys {
        let (ra, rb) = (find(a, &method, &kind), find(b, &method, &kind));
        for f in &FIGURES {
            let tolerance = tolerances.get(f.name).copied().unwrap_or(f.tolerance);
            let before = ra.as_ref().and_then(f.get);
            let after = rb.as_ref().and_then(f.get);
            let regression = match (before, after) {
                (Some(x), Some(y)) => {
                    if f.higher_is_better {
                        y < x - tolerance
                    } else {
                        y > x + tolerance
                    }
                }
                (Some(_), None) => true,
                _ => false,
            };
            if before != after {
                out.push(Change { row: format!("{method}/{kind}"), figure: f.name, before, after, regression });
            }
        }
    }
    out
}
