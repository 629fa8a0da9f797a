//! Circle fits to 2-D points (desk frame, m): the algebraic fit of Kåsa (1976), then the
//! geometric (orthogonal-distance) fit by Gauss–Newton, with iterative rejection of points
//! whose residual exceeds `k` robust standard deviations (1.4826 × the median absolute
//! residual). On top of them, the ring of an object's footprint ([`fit_footprint_ring`], through
//! its outer [`contour`]) and the ring of its vertical wall ([`fit_wall_ring`], RANSAC for the
//! densest annulus, [`fit_annulus`]), shared by the segmentation and the pose estimation.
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

/// The circle through three points, `None` when they are (nearly) collinear.
fn circumcircle(a: Vec2, b: Vec2, c: Vec2) -> Option<(Vec2, f32)> {
    let (a, b, c) = (a.as_dvec2(), b.as_dvec2(), c.as_dvec2());
    let (ab, ac) = (b - a, c - a);
    let d = 2.0 * ab.perp_dot(ac);
    if d.abs() < 1e-14 {
        return None;
    }
    let u = DVec2::new(
        ac.y * ab.length_squared() - ab.y * ac.length_squared(),
        ab.x * ac.length_squared() - ac.x * ab.length_squared(),
    ) / d;
    Some(((a + u).as_vec2(), u.length() as f32))
}

/// How [`fit_annulus`] searches (lengths in m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnnulusSearch {
    /// Half width of the annulus that counts a point as on the circle, m.
    pub half_width: f32,
    /// Smallest and largest radius tried, m.
    pub radius: [f32; 2],
    /// Circles tried (each through three points drawn at random).
    pub iterations: usize,
    /// Points that score each circle at most (a fixed random subset of the input).
    pub score_points: usize,
    /// Share of the points, the densest in the footprint, that the circles are drawn through.
    pub pool_fraction: f32,
    /// Seed of the draws.
    pub seed: u64,
}

impl Default for AnnulusSearch {
    /// 2.5 mm half width, radii 15–80 mm (the glassware, cans and their kin), 2000 circles
    /// through the densest fifth of the points, scored on 4000 points.
    fn default() -> Self {
        AnnulusSearch {
            half_width: 0.0025,
            radius: [0.015, 0.08],
            iterations: 2000,
            score_points: 4000,
            pool_fraction: 0.2,
            seed: 0,
        }
    }
}

/// The `fraction` of `points` (at least three, or all) with the most neighbours in the 3 × 3
/// cells of `cell` m around their own, densest first.
fn densest(points: &[Vec2], cell: f32, fraction: f32) -> Vec<Vec2> {
    let key = |p: &Vec2| ((p.x / cell).floor() as i64, (p.y / cell).floor() as i64);
    let mut counts: std::collections::HashMap<(i64, i64), usize> = std::collections::HashMap::new();
    for p in points {
        *counts.entry(key(p)).or_default() += 1;
    }
    let mut density: Vec<(usize, usize)> = points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let (x, y) = key(p);
            let around = (-1..=1).flat_map(|dy| (-1..=1).map(move |dx| (x + dx, y + dy))).filter_map(|c| counts.get(&c)).sum();
            (around, i)
        })
        .collect();
    density.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
    let keep = ((points.len() as f32 * fraction).ceil() as usize).clamp(3.min(points.len()), points.len());
    density[..keep].iter().map(|&(_, i)| points[i]).collect()
}

/// The circle that the most footprint points lie on (desk frame, m): RANSAC over circles through
/// three of the densest points (the `pool_fraction` with the most neighbours within about
/// `half_width`), the best refined by a geometric fit to its inliers and counted again. The
/// vertical wall of a glass, a cup or a can stacks its points from every height onto one thin
/// annulus, while haze around it spreads, so this finds the wall where a fit through the
/// footprint's outer contour is pulled out by the haze. `rms` and `inliers` are those of the
/// points within `half_width` of the returned circle; `None` for fewer than three points or when
/// no circle within the radius range has three points on it.
pub fn fit_annulus(points: &[Vec2], search: &AnnulusSearch) -> Option<Circle> {
    let n = points.len();
    if n < 3 {
        return None;
    }
    let draw = |a: u64, b: u64, n: usize| ((scenes::rng::uniform(search.seed, &[a, b]) as f64 * n as f64) as usize).min(n - 1);
    let scored: Vec<Vec2> = if n <= search.score_points {
        points.to_vec()
    } else {
        (0..search.score_points).map(|i| points[draw(1, i as u64, n)]).collect()
    };
    let pool = densest(points, search.half_width, search.pool_fraction);
    let near = |p: &Vec2, c: Vec2, r: f32| (p.distance(c) - r).abs() <= search.half_width;
    let on = |pts: &[Vec2], c: Vec2, r: f32| pts.iter().filter(|p| near(p, c, r)).count();
    let inliers_of = |c: &Circle| -> Vec<Vec2> { points.iter().copied().filter(|p| near(p, c.centre, c.radius)).collect() };
    let mut best: Option<(usize, Vec2, f32)> = None;
    for it in 0..search.iterations as u64 {
        let [a, b, c] = [0, 1, 2].map(|k| pool[draw(2, 3 * it + k, pool.len())]);
        let Some((centre, r)) = circumcircle(a, b, c) else { continue };
        if !(search.radius[0]..=search.radius[1]).contains(&r) {
            continue;
        }
        let count = on(&scored, centre, r);
        if best.is_none_or(|(n_best, _, _)| count > n_best) {
            best = Some((count, centre, r));
        }
    }
    let (_, centre, r) = best?;
    let mut circle = Circle { centre, radius: r, rms: 0.0, inliers: 0 };
    for _ in 0..3 {
        let inliers = inliers_of(&circle);
        if inliers.len() < 3 {
            return None;
        }
        match refine_geometric(&inliers, circle, 20) {
            Some(c) if (search.radius[0]..=search.radius[1]).contains(&c.radius) => circle = c,
            _ => break,
        }
    }
    let inliers = inliers_of(&circle);
    (inliers.len() >= 3).then(|| with_stats(&inliers, circle.centre.as_dvec2(), circle.radius as f64))
}

/// Share of `bins` sectors about `circle`'s centre that hold at least one of `points` within
/// `half_width` of it: how much of a ring the points cover (1 for a whole wall).
pub fn annulus_coverage(points: &[Vec2], circle: &Circle, half_width: f32, bins: usize) -> f32 {
    let mut hit = vec![false; bins];
    for p in points {
        if (p.distance(circle.centre) - circle.radius).abs() <= half_width {
            hit[sector(*p - circle.centre, bins)] = true;
        }
    }
    hit.iter().filter(|h| **h).count() as f32 / bins as f32
}

/// Sectors that [`fit_wall_ring`]'s coverage is counted in.
pub const WALL_SECTORS: usize = 36;
/// Share of [`WALL_SECTORS`] a wall ring's points must cover.
pub const WALL_MIN_COVERAGE: f32 = 0.75;
/// How many times the points of the band beside it (as wide, 5–10 mm outside) a wall ring's
/// annulus must hold.
pub const WALL_MIN_CONTRAST: f32 = 1.3;
/// Share of the footprint's height (its highest point) that the heights of a wall ring's points
/// must span, from their 10th to their 90th percentile.
pub const WALL_MIN_HEIGHT_SPAN: f32 = 0.3;

/// The ring of a vertical wall in a footprint (desk frame, m; `heights`, m above the desk, one
/// per point): the circle that the most points lie on ([`fit_annulus`] with
/// [`AnnulusSearch::default`]), when
/// - its points cover [`WALL_MIN_COVERAGE`] of the sectors around it,
/// - its annulus holds [`WALL_MIN_CONTRAST`] times the points of an equal band just outside it,
/// - and its points' heights span [`WALL_MIN_HEIGHT_SPAN`] of the footprint's height: a wall
///   stands, a face (a box's top) lies at one height;
///
/// `None` for fewer than 20 points or `heights` not one per point. A wall projects onto one
/// annulus from every height, so even a NeRF's fuzzy glass walls stand out of the haze around
/// them (1.5–2.6× the band beside them on the default preset's seeds 1–4; a true cloud's walls
/// 4–4000×).
pub fn fit_wall_ring(points: &[Vec2], heights: &[f32]) -> Option<Circle> {
    if points.len() < 20 || heights.len() != points.len() {
        return None;
    }
    let search = AnnulusSearch::default();
    let ring = fit_annulus(points, &search)?;
    let w = search.half_width;
    let offset = |p: &Vec2| p.distance(ring.centre) - ring.radius;
    let beside = points.iter().filter(|p| offset(p) > 2.0 * w && offset(p) <= 4.0 * w).count();
    let coverage = annulus_coverage(points, &ring, w, WALL_SECTORS);
    let mut on: Vec<f32> = points.iter().zip(heights).filter(|(p, _)| offset(p).abs() <= w).map(|(_, h)| *h).collect();
    on.sort_by(f32::total_cmp);
    let top = heights.iter().copied().fold(0.0f32, f32::max);
    let span = on[(on.len() - 1) * 9 / 10] - on[(on.len() - 1) / 10];
    (coverage >= WALL_MIN_COVERAGE
        && ring.inliers as f32 >= WALL_MIN_CONTRAST * beside as f32
        && span >= WALL_MIN_HEIGHT_SPAN * top)
        .then_some(ring)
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

    /// `n` points scattered uniformly by ±`spread` m about a circle (random numbers of `seed`).
    fn fuzzy_circle(centre: Vec2, radius: f32, spread: f32, n: u64, seed: u64) -> Vec<Vec2> {
        let u = |i: u64, d: u64| scenes::rng::uniform(seed, &[i, d]);
        (0..n).map(|i| centre + Vec2::from_angle(TAU * u(i, 0)) * (radius + spread * (2.0 * u(i, 1) - 1.0))).collect()
    }

    /// `n` points uniform in the rectangle from `lo` to `hi` (random numbers of `seed`).
    fn uniform_rect(lo: Vec2, hi: Vec2, n: u64, seed: u64) -> Vec<Vec2> {
        let u = |i: u64, d: u64| scenes::rng::uniform(seed, &[i, d]);
        (0..n).map(|i| lo + (hi - lo) * Vec2::new(u(i, 0), u(i, 1))).collect()
    }

    /// `n` heights uniform in [`lo`, `hi`) m (random numbers of `seed`).
    fn uniform_heights(lo: f32, hi: f32, n: usize, seed: u64) -> Vec<f32> {
        (0..n as u64).map(|i| lo + (hi - lo) * scenes::rng::uniform(seed, &[i])).collect()
    }

    /// A wall (600 points within ±2 mm of a 40 mm circle, 0–100 mm high) in a sheet of haze of 13
    /// times as many points (0–60 mm high) spread to one side of it, as a NeRF's fog around a mug
    /// at the scene's edge: the contour fit follows the sheet's outline, the wall ring finds the
    /// wall.
    #[test]
    fn the_wall_ring_finds_a_wall_in_haze_where_the_contour_ring_follows_the_haze() {
        let c = Vec2::new(0.1, -0.05);
        let mut fp = fuzzy_circle(c, 0.04, 0.002, 600, 1);
        fp.extend(uniform_rect(c + Vec2::new(-0.06, -0.1), c + Vec2::new(0.16, 0.1), 8000, 2));
        let mut heights = uniform_heights(0.0, 0.1, 600, 3);
        heights.extend(uniform_heights(0.0, 0.06, 8000, 4));
        let contour_ring = fit_footprint_ring(&fp, 90, 0.9).unwrap();
        assert!(contour_ring.centre.distance(c) > 0.01, "{contour_ring:?}");
        let wall = fit_wall_ring(&fp, &heights).expect("a wall ring");
        assert!(wall.centre.distance(c) < 0.001 && (wall.radius - 0.04).abs() < 0.001, "{wall:?}");
        // Without the haze it is the same wall, to a fraction of a millimetre.
        let alone = fit_wall_ring(&fp[..600], &heights[..600]).unwrap();
        assert!(alone.centre.distance(c) < 5e-4 && (alone.radius - 0.04).abs() < 5e-4, "{alone:?}");
    }

    /// A face (a box's top, 60 mm square, filled, at 80 mm) has no wall ring, though circles fit
    /// inside it with an empty band beside them: its points lie at one height. Nor has half a
    /// wall (too few sectors), nor a footprint of under 20 points or without a height per point.
    #[test]
    fn a_face_or_half_a_wall_has_no_wall_ring() {
        let top = uniform_rect(Vec2::splat(-0.03), Vec2::splat(0.03), 3000, 5);
        assert_eq!(fit_wall_ring(&top, &uniform_heights(0.079, 0.081, 3000, 6)), None);
        // The same points standing as a column of haze 0–80 mm high do show a ring: what rejects
        // the face is its height, not its outline.
        assert!(fit_wall_ring(&top, &uniform_heights(0.0, 0.08, 3000, 6)).is_some());
        let half: Vec<Vec2> = fuzzy_circle(Vec2::ZERO, 0.04, 0.001, 1200, 7).into_iter().filter(|p| p.y > 0.0).collect();
        assert_eq!(fit_wall_ring(&half, &uniform_heights(0.0, 0.1, half.len(), 8)), None);
        let few = fuzzy_circle(Vec2::ZERO, 0.04, 0.0, 19, 9);
        assert_eq!(fit_wall_ring(&few, &uniform_heights(0.0, 0.1, 19, 10)), None);
        let ring = fuzzy_circle(Vec2::ZERO, 0.04, 0.001, 100, 11);
        assert_eq!(fit_wall_ring(&ring, &uniform_heights(0.0, 0.1, 99, 12)), None);
        assert!(fit_wall_ring(&ring, &uniform_heights(0.0, 0.1, 100, 12)).is_some());
        assert_eq!(fit_annulus(&[Vec2::ZERO, Vec2::X], &AnnulusSearch::default()), None);
    }
}
