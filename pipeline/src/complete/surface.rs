//! Surface extraction from the decoder: its signed distance sampled on a regular grid over the
//! prior's domain, meshed by naive surface nets (`fast-surface-nets`).
//!
//! The grid is filled coarse-to-fine: the decoder is evaluated on every `coarse`-th node; in
//! coarse cells whose corners change sign or come within `band` of the surface the fine nodes are
//! evaluated too, elsewhere they are interpolated trilinearly from the coarse corners (only their
//! sign matters there). All positions are in the unit-height frame.
use super::decoder::SdfDecoder;
use crate::error::{PipelineError, Result};
use fast_surface_nets::ndshape::{RuntimeShape, Shape};
use fast_surface_nets::{SurfaceNetsBuffer, surface_nets};
use glam::Vec3;

/// A triangle mesh of the decoder's zero level set, unit-height frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SurfaceMesh {
    /// Vertex positions (one per grid cell the surface crosses).
    pub positions: Vec<Vec3>,
    /// Outward unit normals at the vertices (gradient of the sampled field).
    pub normals: Vec<Vec3>,
    /// Triangles (in the winding fast-surface-nets emits), indices into `positions`.
    pub triangles: Vec<[u32; 3]>,
}

/// Grid settings of the surface extraction.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridConfig {
    /// Fine cell edge, unit-height frame (1/60 ≈ 1.7 mm on a 0.1 m object).
    pub cell: f32,
    /// Fine cells per coarse cell edge (1: evaluate every node).
    pub coarse: usize,
}

impl Default for GridConfig {
    fn default() -> Self {
        GridConfig { cell: 1.0 / 60.0, coarse: 2 }
    }
}

/// Meshes the zero level of `decoder` with code `z` over the box `[lo, hi]` (unit-height frame).
pub fn extract_surface(decoder: &SdfDecoder, z: &[f32], lo: Vec3, hi: Vec3, grid: &GridConfig) -> Result<SurfaceMesh> {
    check_inputs(decoder, z, grid)?;
    let k = grid.coarse;
    // Fine node counts rounded up to whole coarse cells.
    let cells = ((hi - lo) / grid.cell).ceil();
    let dims: [usize; 3] = cells.to_array().map(|c| (c as usize).div_ceil(k) * k + 1);
    let total = dims[0] * dims[1] * dims[2];
    if total > 64_000_000 {
        return Err(PipelineError::invalid("grid", format!("{dims:?} nodes exceed 64 M; use a larger cell")));
    }
    let node = |i: usize, j: usize, l: usize| lo + Vec3::new(i as f32, j as f32, l as f32) * grid.cell;
    let cdims = dims.map(|d| (d - 1) / k + 1);
    let mut coarse_pts = Vec::with_capacity(cdims[0] * cdims[1] * cdims[2]);
    for l in 0..cdims[2] {
        for j in 0..cdims[1] {
            for i in 0..cdims[0] {
                coarse_pts.push(node(i * k, j * k, l * k));
            }
        }
    }
    let coarse_vals = decoder.eval(z, &coarse_pts);
    // Every point of a cube lies within √3/2 of its edge from a corner, so for a distance-like
    // field a cell the surface crosses has a corner with |f| below that (15 % margin).
    let band = 1.0 * k as f32 * grid.cell;
    let mut field = vec![0.0f32; total];
    let mut to_eval = fill_coarse_cells(&coarse_vals, cdims, dims, k, band, &mut field);
    to_eval.sort_unstable();
    let pts: Vec<Vec3> = to_eval
        .iter()
        .map(|&f| {
            let (i, rest) = (f % dims[0], f / dims[0]);
            node(i, rest % dims[1], rest / dims[1])
        })
        .collect();
    let vals = decoder.eval(z, &pts);
    for (&f, v) in to_eval.iter().zip(vals) {
        field[f] = v;
    }
    Ok(mesh_field(&field, dims, lo, grid.cell))
}

/// Fails on a grid cell that is not a positive number, a coarse factor outside [1, 16] or a code
/// of the wrong length.
fn check_inputs(decoder: &SdfDecoder, z: &[f32], grid: &GridConfig) -> Result<()> {
    if !(grid.cell.is_finite() && grid.cell > 0.0) || grid.coarse == 0 || grid.coarse > 16 {
        return Err(PipelineError::invalid(
            "grid",
            format!("cell {} must be > 0 and coarse {} within [1, 16]", grid.cell, grid.coarse),
        ));
    }
    if z.len() != decoder.config.latent_dim {
        return Err(PipelineError::invalid(
            "latent code",
            format!("{} values for a decoder of {}", z.len(), decoder.config.latent_dim),
        ));
    }
    Ok(())
}

/// Walks the coarse cells (`cdims` nodes, `k` fine cells per edge, fine grid `dims`): the fine
/// nodes of cells near or across the surface are returned for evaluation (each once, in walk
/// order), those of the other cells are interpolated trilinearly into `field`.
fn fill_coarse_cells(
    coarse_vals: &[f32],
    cdims: [usize; 3],
    dims: [usize; 3],
    k: usize,
    band: f32,
    field: &mut [f32],
) -> Vec<usize> {
    let cidx = |i: usize, j: usize, l: usize| i + cdims[0] * (j + cdims[1] * l);
    let fidx = |i: usize, j: usize, l: usize| i + dims[0] * (j + dims[1] * l);
    let mut to_eval: Vec<usize> = Vec::new();
    let mut seen = vec![false; field.len()];
    for cl in 0..cdims[2] - 1 {
        for cj in 0..cdims[1] - 1 {
            for ci in 0..cdims[0] - 1 {
                let c: [f32; 8] = std::array::from_fn(|n| coarse_vals[cidx(ci + (n & 1), cj + ((n >> 1) & 1), cl + (n >> 2))]);
                let active = c.iter().any(|v| v.abs() < band) || c.iter().any(|v| *v < 0.0) != c.iter().all(|v| *v < 0.0);
                for dl in 0..=k {
                    for dj in 0..=k {
                        for di in 0..=k {
                            let f = fidx(ci * k + di, cj * k + dj, cl * k + dl);
                            if seen[f] {
                                continue;
                            }
                            if active {
                                seen[f] = true;
                                to_eval.push(f);
                            } else {
                                let (u, v, w) = (di as f32 / k as f32, dj as f32 / k as f32, dl as f32 / k as f32);
                                let lerp = |a: f32, b: f32, t: f32| a + (b - a) * t;
                                let x00 = lerp(c[0], c[1], u);
                                let x10 = lerp(c[2], c[3], u);
                                let x01 = lerp(c[4], c[5], u);
                                let x11 = lerp(c[6], c[7], u);
                                field[f] = lerp(lerp(x00, x10, v), lerp(x01, x11, v), w);
                            }
                        }
                    }
                }
            }
        }
    }
    to_eval
}

/// Surface nets over the sampled `field` (grid `dims` of edge `cell` from `lo`).
fn mesh_field(field: &[f32], dims: [usize; 3], lo: Vec3, cell: f32) -> SurfaceMesh {
    let shape = RuntimeShape::<u32, 3>::new(dims.map(|d| d as u32));
    debug_assert_eq!(shape.linearize([1, 0, 0]), 1);
    let mut buffer = SurfaceNetsBuffer::default();
    surface_nets(field, &shape, [0; 3], dims.map(|d| d as u32 - 1), &mut buffer);
    let positions = buffer.positions.iter().map(|p| lo + Vec3::from_array(*p) * cell).collect();
    let normals = buffer.normals.iter().map(|n| Vec3::from_array(*n).normalize_or_zero()).collect();
    let triangles = buffer.indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
    SurfaceMesh { positions, normals, triangles }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::complete::decoder::DecoderConfig;

    /// A decoder whose output is exactly the plane's signed distance f = x − 0.1 (the tail reads
    /// the raw x of the re-injected input), so the extracted surface is known.
    fn plane_decoder() -> SdfDecoder {
        let cfg = DecoderConfig { latent_dim: 1, hidden: 2, layers_before: 1, layers_after: 1, octaves: 0 };
        let mut d = SdfDecoder::new(&cfg, 1).unwrap();
        d.head.layers[0].weights.iter_mut().for_each(|w| *w = 0.0);
        d.head.layers[0].bias.iter_mut().for_each(|b| *b = 0.0);
        // Tail input: [h(2), z(1), x, y, z]; output = x − 0.1.
        let t = &mut d.tail.layers[0];
        t.weights.iter_mut().for_each(|w| *w = 0.0);
        t.weights[3] = 1.0;
        t.bias[0] = -0.1;
        d
    }

    #[test]
    fn plane_is_extracted_where_it_lies_with_its_normal() {
        let d = plane_decoder();
        let grid = GridConfig { cell: 0.05, coarse: 2 };
        let m = extract_surface(&d, &[0.0], Vec3::splat(-0.5), Vec3::splat(0.5), &grid).unwrap();
        assert!(m.positions.len() > 100);
        for (p, n) in m.positions.iter().zip(&m.normals) {
            assert!((p.x - 0.1).abs() < 1e-4, "vertex off the plane: {p}");
            assert!((n.x - 1.0).abs() < 1e-4, "normal {n}");
        }
        assert!(!m.triangles.is_empty());
    }

    #[test]
    fn bad_grid_is_rejected() {
        let d = plane_decoder();
        assert!(extract_surface(&d, &[0.0], Vec3::ZERO, Vec3::ONE, &GridConfig { cell: 0.0, coarse: 2 }).is_err());
        assert!(extract_surface(&d, &[0.0, 1.0], Vec3::ZERO, Vec3::ONE, &GridConfig::default()).is_err());
    }
}
