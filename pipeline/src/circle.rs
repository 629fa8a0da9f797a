//! Circle fits to 2-D points (desk frame, m): the algebraic fit of Kåsa (1976), then the
//! geometric (orthogonal-distance) fit by Gauss–Newton, with iterative rejection of points
//! whose residual exceeds `k` robust standard deviations (1.4826 × the median absolute
//! residual). On top of them, the ring of an object's footprint ([`fit_footprint_ring`], through
//! its outer [`contour`]), shared by the segmentation's merge and the pose estimation.
use glam::{DVec2, Vec2};
use nalgebra::{Matrix3, Vector3};
use std::f32::consts::TAU;

/// A fitted circle.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Circle {
    /// Centre, m.
    pub centre: Vec2,
    /// Radius, m.
    pub radius: f32,
    /// RMS of the inliers' radial residuals, m.
    pub rms: f32,
    /// Number of points kept as inliers.
    pub inliers: usize,
}

/// Kåsa's algebraic fit: least squares on `x² + y² + D x + E y + F = 0`. `None` for fewer than
/// three points or collinear points.
pub fn fit_kasa(points: &[Vec2]) -> Option<Circle> {
    if points.len() < 3 {
        return None;
    }
    // Centre the data for conditioning.
    let m = points.iter().map(|p| p.as_dvec2()).sum::<DVec2>() / points.len() as f64;
    let mut a = Matrix3::<f64>::zeros();
    let mut b = Vector3::<f64>::zeros();
    for p in points {
        let q = p.as_dvec2() - m;
        let row = Vector3::new(q.x, q.y, 1.0);
        a += row * row.transpose();
        b -= row * q.length_squared();
    }
    let sol = a.lu().solve(&b)?;
    let c = DVec2::new(-sol[0] / 2.0, -sol[1] / 2.0);
    let r2 = c.length_squared() - sol[2];
    if r2.is_nan() || r2 <= 0.0 || r2.is_infinite() {
        return None;
    }
    let centre = c + m;
    Some(with_stats(points, centre, r2.sqrt()))
}

fn with_stats(points: &[Vec2], centre: DVec2, radius: f64) -> Circle {
    let ss: f64 = points.iter().map(|p| (p.as_dvec2().distance(centre) - radius).powi(2)).sum();
    Circle {
        centre: centre.as_vec2(),
        radius: radius as f32,
        rms: (ss / points.len().max(1) as f64).sqrt() as f32,
        inliers: points.len(),
    }
}

/// Geometric fit from a starting circle: Gauss–Newton on the orthogonal distances.
pub fn refine_geometric(points: &[Vec2], start: Circle, iterations: usize) -> Option<Circle> {
    if points.len() < 3 {
        return None;
    }
    let (mut c, mut r) = (start.centre.as_dvec2(), start.radius as f64);
    for _ in 0..iterations {
        let mut jtj = Matrix3::<f64>::zeros();
        let mut jte = Vector3::<f64>::zeros();
        for p in points {
            let d = p.as_dvec2() - c;
            let len = d.length();
            if len < 1e-12 {
                continue;
            }
            let u = d / len;
            let e = len - r;
            let j = Vector3::new(-u.x, -u.y, -1.0);
            jtj += j * j.transpose();
            jte += j * e;
        }
        let step = jtj.lu().solve(&(-jte))?;
        c += DVec2::new(step[0], step[1]);
        r += step[2];
        if step.norm() < 1e-10 {
            break;
        }
    }
    if !(r > 0.0 && c.is_finite()) {
        return None;
    }
    Some(with_stats(points, c, r))
}

/// Robust fit: Kåsa start, geometric refinement, then `rounds` of rejecting points with
/// `|residual| > k σ` (σ robust, at least `floor` m) and refitting. Returns the circle and the
/// inlier mask.
pub fn fit_robust(points: &[Vec2], k: f32, floor: f32, rounds: usize) -> Option<(Circle, Vec<bool>)> {
    let mut circle = refine_geometric(points, fit_kasa(points)?, 20)?;
    let mut mask = vec![true; points.len()];
    for _ in 0..rounds {
        let res: Vec<f32> = points.iter().map(|p| p.distance(circle.centre) - circle.radius).collect();
        let mut abs: Vec<f32> = res.iter().zip(&mask).filter(|(_, m)| **m).map(|(r, _)| r.abs()).collect();
        abs.sort_by(f32::total_cmp);
        let sigma = (1.4826 * abs.get(abs.len() / 2).copied().unwrap_or(0.0)).max(floor);
        let next: Vec<bool> = res.iter().map(|r| r.abs() <= k * sigma).collect();
        let kept: Vec<Vec2> = points.iter().zip(&next).filter(|(_, m)| **m).map(|(p, _)| *p).collect();
        if kept.len() < 3 {
            break;
        }
        let Some(c) = refine_geometric(&kept, circle, 20) else { break };
        let stable = next == mask;
        circle = c;
        mask = next;
        if stable {
            break;
        }
    }
    Some((circle, mask))
}

/// The sector (of `bins` equal ones, counter-clockwise from +x) holding the direction `d`.
pub fn sector(d: Vec2, bins: usize) -> usize {
    ((d.y.atan2(d.x).rem_euclid(TAU) / TAU * bins as f32) as usize).min(bins - 1)
}

/// Contour samples of a footprint: per sector of `bins` around `centre`, the point at the `q`
/// quantile of radius, as (sector, point, radius); sectors with fewer than two points are left
/// out.
pub fn contour(points: &[Vec2], centre: Vec2, bins: usize, q: f32) -> Vec<(usize, Vec2, f32)> {
    let mut sectors: Vec<Vec<(f32, Vec2)>> = vec![Vec::new(); bins];
    for p in points {
        let d = *p - centre;
        sectors[sector(d, bins)].push((d.length(), *p));
    }
    sectors
        .into_iter()
        .enumerate()
        .filter(|(_, s)| s.len() >= 2)
        .map(|(b, mut s)| {
            s.sort_by(|a, b| a.0.total_cmp(&b.0));
            let (r, p) = s[((s.len() - 1) as f32 * q).round() as usize];
            (b, p, r)
        })
        .collect()
}

/// The ring of a footprint (desk frame, m), as described in [`crate::pose`]'s "Ring fit": a
/// robust circle through its outer contour in `bins` sectors (radius quantile `quantile`),
/// resampled about each new centre; `None` for fewer than three points or collinear points.
/// `inliers` counts the contour's sectors that the fit kept.
pub fn fit_footprint_ring(fp: &[Vec2], bins: usize, quantile: f32) -> Option<Circle> {
    let mut ring = fit_kasa(fp)?;
    for _ in 0..4 {
        let samples = contour(fp, ring.centre, bins, quantile);
        let pts: Vec<Vec2> = samples.iter().map(|s| s.1).collect();
        let Some((c, _)) = fit_robust(&pts, 3.0, 0.0005, 6) else { break };
        let moved = c.centre.distance(ring.centre);
        ring = c;
        if moved < 1e-5 {
            break;
        }
    }
    Some(ring)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_circle_and_arc_are_recovered() {
        let pts: Vec<Vec2> = (0..40).map(|i| Vec2::new(0.1, -0.2) + 0.04 * Vec2::from_angle(i as f32 * 0.05)).collect();
        let c = refine_geometric(&pts, fit_kasa(&pts).unwrap(), 20).unwrap();
        assert!((c.centre - Vec2::new(0.1, -0.2)).length() < 1e-6 && (c.radius - 0.04).abs() < 1e-6);
        assert!(fit_kasa(&[Vec2::ZERO, Vec2::X, Vec2::X * 2.0]).is_none());
    }

    #[test]
    fn a_protrusion_is_rejected_by_the_robust_fit() {
        let mut pts: Vec<Vec2> = (0..200).map(|i| 0.035 * Vec2::from_angle(i as f32 * std::f32::consts::TAU / 200.0)).collect();
        for i in 0..40 {
            // A "handle": a radial segment from r = 0.04 to 0.06 along +x.
            pts.push(Vec2::new(0.04 + 0.0005 * i as f32, 0.0));
        }
        let biased = fit_kasa(&pts).unwrap();
        assert!(biased.centre.x > 0.002);
        let (c, mask) = fit_robust(&pts, 3.0, 0.0005, 5).unwrap();
        assert!(c.centre.length() < 1e-4 && (c.radius - 0.035).abs() < 1e-4, "{c:?}");
        assert!(mask[..200].iter().all(|m| *m) && mask[205..].iter().all(|m| !*m));
    }
}
