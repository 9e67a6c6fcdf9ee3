//! The road surface as a triangle mesh, for the physics world's road
//! collider: ribs across Π from the rightmost to the leftmost lane
//! boundary (every lane kind, shoulders included), lifted by elevation and
//! superelevation.

use crate::road::{Road, RoadError};

/// How finely the surface is tessellated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshOptions {
    /// Longest spacing of ribs along Π [m].
    pub max_spacing_m: f64,
    /// Largest change of heading between ribs [rad]; tightens the spacing
    /// in curves.
    pub max_turn_rad: f64,
    /// Flat apron added beyond the outermost lane boundary on both sides
    /// [m], so that a wheel that leaves the paved edge still finds ground.
    pub margin_m: f64,
    /// Vertices per rib (≥ 2); the cross-section is planar, so more only
    /// shortens triangles.
    pub columns: usize,
}

impl Default for MeshOptions {
    fn default() -> Self {
        Self {
            max_spacing_m: 2.0,
            max_turn_rad: 0.02,
            margin_m: 2.0,
            columns: 5,
        }
    }
}

/// Vertices (world frame, Z up) [m] and counter-clockwise triangles seen
/// from above.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SurfaceMesh {
    pub vertices: Vec<[f64; 3]>,
    pub triangles: Vec<[u32; 3]>,
}

impl SurfaceMesh {
    /// Upward unit normal of triangle `t`.
    pub fn normal(&self, t: usize) -> [f64; 3] {
        let [a, b, c] = self.triangles[t].map(|i| self.vertices[i as usize]);
        let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let n = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        n.map(|x| x / len)
    }
}

impl Road {
    /// Tessellates the road surface.
    pub fn surface_mesh(&self, opts: &MeshOptions) -> Result<SurfaceMesh, RoadError> {
        let columns = opts.columns.max(2);
        let mut stations = vec![0.0];
        let length = self.length();
        while let Some(&s) = stations.last() {
            if s >= length {
                break;
            }
            let kappa = self.path.curvature(s).abs();
            let step = if kappa > 0.0 {
                opts.max_spacing_m.min(opts.max_turn_rad / kappa)
            } else {
                opts.max_spacing_m
            };
            stations.push((s + step.max(0.05)).min(length));
        }
        let mut mesh = SurfaceMesh::default();
        for &s in &stations {
            let (lo, hi) = self.paved_extent(s);
            let (lo, hi) = (lo - opts.margin_m, hi + opts.margin_m);
            for j in 0..columns {
                let d = lo + (hi - lo) * j as f64 / (columns - 1) as f64;
                let c = self
                    .path
                    .to_cartesian(s, d)
                    .map_err(|e| RoadError::Invalid {
                        source_name: self.source.clone(),
                        road: self.id.clone(),
                        message: format!("road surface at s = {s:.2} m, d = {d:.2} m: {e}"),
                    })?;
                mesh.vertices.push([c.x, c.y, self.height(s, d)]);
            }
        }
        let cols = columns as u32;
        for i in 0..stations.len() as u32 - 1 {
            for j in 0..cols - 1 {
                // Rib i runs right (j = 0) to left; +s is forward, so
                // (i, j) → (i+1, j) → (i+1, j+1) turns counter-clockwise.
                let (a, b) = (i * cols + j, (i + 1) * cols + j);
                mesh.triangles.push([a, b, b + 1]);
                mesh.triangles.push([a, b + 1, a + 1]);
            }
        }
        Ok(mesh)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_straight_road_mesh() {
        let road = Road::paper();
        let opts = MeshOptions::default();
        let mesh = road.surface_mesh(&opts).unwrap();
        assert_eq!(mesh.vertices.len(), 751 * 5);
        assert_eq!(mesh.triangles.len(), 750 * 4 * 2);
        let ys: Vec<f64> = mesh.vertices.iter().map(|v| v[1]).collect();
        assert_eq!(ys.iter().cloned().fold(f64::INFINITY, f64::min), -6.0);
        assert_eq!(ys.iter().cloned().fold(f64::NEG_INFINITY, f64::max), 6.0);
        for t in 0..mesh.triangles.len() {
            assert!(mesh.normal(t)[2] > 0.999_999);
        }
    }

    #[test]
    fn curves_get_denser_ribs() {
        let opts = MeshOptions {
            max_spacing_m: 10.0,
            ..MeshOptions::default()
        };
        let straight = Road::paper().surface_mesh(&opts).unwrap();
        let curved = Road::paper_curved().surface_mesh(&opts).unwrap();
        assert!(curved.vertices.len() > straight.vertices.len());
        for t in 0..curved.triangles.len() {
            assert!(curved.normal(t)[2] > 0.99, "triangle {t} faces down");
        }
    }
}
