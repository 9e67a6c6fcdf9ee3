//! The road surface as a triangle mesh, for the physics world's road
//! collider: ribs across Π from the rightmost to the leftmost lane
//! boundary (every lane kind, shoulders included), lifted by elevation and
//! superelevation.
//!
//! Ribs are first laid densely (every `max_spacing_m`, closer in curves),
//! then every rib that its neighbours' interpolation reproduces within
//! `merge_tolerance_m` is dropped: a straight, flat or evenly sloping
//! stretch becomes a few long quads. The surface stays the same within the
//! tolerance, and each wheel ray of the plant (16 every physics step)
//! descends a much shallower tree.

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
    /// A dense rib is dropped when the linear interpolation between the
    /// kept ribs around it places each of its vertices within this
    /// distance [m]; 0 keeps every rib.
    pub merge_tolerance_m: f64,
    /// Longest distance along Π between kept ribs [m]. Long: a wheel's
    /// ray descends the tree of the mesh's triangles, and with ribs 50 m
    /// apart on the paper's straight road (240 triangles) that descent was
    /// a tenth of the plant's step; at 400 m there are 32.
    pub max_merged_spacing_m: f64,
}

impl Default for MeshOptions {
    fn default() -> Self {
        Self {
            max_spacing_m: 2.0,
            max_turn_rad: 0.02,
            margin_m: 2.0,
            columns: 5,
            merge_tolerance_m: 1e-3,
            max_merged_spacing_m: 400.0,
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
        let stations = self.dense_stations(opts);
        let ribs = stations
            .iter()
            .map(|&s| self.rib(s, columns, opts.margin_m))
            .collect::<Result<Vec<_>, _>>()?;
        let kept = merged_ribs(&stations, &ribs, opts);
        let mut mesh = SurfaceMesh::default();
        for &i in &kept {
            mesh.vertices.extend_from_slice(&ribs[i]);
        }
        let cols = columns as u32;
        for i in 0..kept.len() as u32 - 1 {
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

    /// Stations of the dense ribs: `max_spacing_m` apart, closer where a
    /// curve turns Π by more than `max_turn_rad` between them.
    fn dense_stations(&self, opts: &MeshOptions) -> Vec<f64> {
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
        stations
    }

    /// The rib at `s`: `columns` vertices evenly across the paved extent
    /// and the apron, right to left.
    fn rib(&self, s: f64, columns: usize, margin_m: f64) -> Result<Vec<[f64; 3]>, RoadError> {
        let (lo, hi) = self.paved_extent(s);
        let (lo, hi) = (lo - margin_m, hi + margin_m);
        (0..columns)
            .map(|j| {
                let d = lo + (hi - lo) * j as f64 / (columns - 1) as f64;
                let c = self
                    .path
                    .to_cartesian(s, d)
                    .map_err(|e| RoadError::Invalid {
                        source_name: self.source.clone(),
                        road: self.id.clone(),
                        message: format!("road surface at s = {s:.2} m, d = {d:.2} m: {e}"),
                    })?;
                Ok([c.x, c.y, self.height(s, d)])
            })
            .collect()
    }
}

/// Indices of the ribs kept (the first and the last always): from each
/// kept rib, the furthest rib within `max_merged_spacing_m` such that every
/// rib between them lies within `merge_tolerance_m` of the two's linear
/// interpolation at its station.
fn merged_ribs(stations: &[f64], ribs: &[Vec<[f64; 3]>], opts: &MeshOptions) -> Vec<usize> {
    let last = ribs.len() - 1;
    if opts.merge_tolerance_m <= 0.0 {
        return (0..=last).collect();
    }
    let mut kept = vec![0];
    let mut a = 0;
    while a < last {
        let mut b = a + 1;
        while b < last
            && stations[b + 1] - stations[a] <= opts.max_merged_spacing_m
            && (a + 1..=b).all(|m| between(stations, ribs, (a, b + 1), m, opts.merge_tolerance_m))
        {
            b += 1;
        }
        kept.push(b);
        a = b;
    }
    kept
}

/// Whether rib `m` lies within `tol` of the interpolation of ribs a and b.
fn between(
    stations: &[f64],
    ribs: &[Vec<[f64; 3]>],
    (a, b): (usize, usize),
    m: usize,
    tol: f64,
) -> bool {
    let t = (stations[m] - stations[a]) / (stations[b] - stations[a]);
    ribs[m]
        .iter()
        .zip(&ribs[a])
        .zip(&ribs[b])
        .all(|((p, pa), pb)| {
            let e: f64 = (0..3)
                .map(|k| (pa[k] + t * (pb[k] - pa[k]) - p[k]).powi(2))
                .sum();
            e.sqrt() <= tol
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_straight_road_mesh() {
        let road = Road::paper();
        let dense = MeshOptions {
            merge_tolerance_m: 0.0,
            ..MeshOptions::default()
        };
        let mesh = road.surface_mesh(&dense).unwrap();
        assert_eq!(mesh.vertices.len(), 751 * 5);
        assert_eq!(mesh.triangles.len(), 750 * 4 * 2);
        // Flat and straight: merged ribs every 400 m (and the end at
        // 1500 m) reproduce it exactly.
        let merged = road.surface_mesh(&MeshOptions::default()).unwrap();
        assert_eq!(merged.vertices.len(), 5 * 5);
        let ys: Vec<f64> = mesh.vertices.iter().map(|v| v[1]).collect();
        assert_eq!(ys.iter().cloned().fold(f64::INFINITY, f64::min), -6.0);
        assert_eq!(ys.iter().cloned().fold(f64::NEG_INFINITY, f64::max), 6.0);
        for t in 0..mesh.triangles.len() {
            assert!(mesh.normal(t)[2] > 0.999_999);
        }
    }

    /// The mesh's height under (x, y), from the triangle that holds it.
    fn height_under(mesh: &SurfaceMesh, x: f64, y: f64) -> Option<f64> {
        mesh.triangles.iter().find_map(|t| {
            let [a, b, c] = t.map(|i| mesh.vertices[i as usize]);
            let det = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
            let l1 = ((x - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (y - a[1])) / det;
            let l2 = ((b[0] - a[0]) * (y - a[1]) - (x - a[0]) * (b[1] - a[1])) / det;
            let inside = l1 >= -1e-9 && l2 >= -1e-9 && l1 + l2 <= 1.0 + 1e-9;
            inside.then(|| a[2] + l1 * (b[2] - a[2]) + l2 * (c[2] - a[2]))
        })
    }

    #[test]
    fn merged_ribs_keep_the_dense_surface_within_the_tolerance() {
        // A crest 4 m high over [300, 700] m (as in `sight`), and a curve.
        let mut crest = Road::paper();
        let k = 1.0 / 20000.0;
        crest.elevation = crate::profile::Profile::new(vec![
            crate::profile::CubicPiece::constant(0.0, 2.0),
            crate::profile::CubicPiece {
                s_start: 300.0,
                a: 4.0 - 200.0 * 200.0 * k,
                b: 2.0 * 200.0 * k,
                c: -k,
                d: 0.0,
            },
            crate::profile::CubicPiece::constant(700.0, 2.0),
        ]);
        let dense_opts = MeshOptions {
            merge_tolerance_m: 0.0,
            ..MeshOptions::default()
        };
        let opts = MeshOptions::default();
        for road in [crest, Road::paper_curved()] {
            let dense = road.surface_mesh(&dense_opts).unwrap();
            let merged = road.surface_mesh(&opts).unwrap();
            assert!(merged.triangles.len() < dense.triangles.len() / 2);
            // Probes between the dense ribs and across the carriageway.
            for i in 0..400 {
                let s = 1.0 + (road.length() - 2.0) * (i as f64 + 0.37) / 400.0;
                let d = -5.5 + 11.0 * ((i * 7) % 13) as f64 / 12.0;
                let c = road.path.to_cartesian(s, d).unwrap();
                let (Some(zd), Some(zm)) = (
                    height_under(&dense, c.x, c.y),
                    height_under(&merged, c.x, c.y),
                ) else {
                    panic!("s {s} d {d}: off a mesh");
                };
                assert!(
                    (zd - zm).abs() <= opts.merge_tolerance_m,
                    "s {s}: {zd} vs {zm}"
                );
            }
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
