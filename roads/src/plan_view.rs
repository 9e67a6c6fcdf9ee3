//! Analytic reference-line geometry in OpenDRIVE's vocabulary (line, arc,
//! clothoid spiral, parametric cubic), evaluated in f64 and turned into a C²
//! [`ReferencePath`] by sampling it densely at exact arc-length stations.
//!
//! The spline through those samples is what makes Π C² (Definition 1) even
//! where the source's curvature jumps (a line meeting an arc): the jump is
//! smoothed over about one sample spacing, and [`FitReport`] says how far
//! the fitted Π strays from the source geometry.

use crate::path::{PathError, ReferencePath};
use crate::quadrature::integrate;

/// Spacing of the samples the spline is fitted through [m].
pub const SAMPLE_SPACING_M: f64 = 1.0;

/// The shape of one plan-view record.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
// The aliases read xodr's serde form of the same records (opendrive.rs).
pub enum GeometryKind {
    #[serde(alias = "Line")]
    Line,
    /// Constant curvature [1/m], positive to the left.
    #[serde(alias = "Arc")]
    Arc { curvature: f64 },
    /// Clothoid: curvature linear in ds from `curv_start` to `curv_end`
    /// [1/m].
    #[serde(alias = "Spiral")]
    Spiral { curv_start: f64, curv_end: f64 },
    /// u(p), v(p) cubic in p ∈ [0, p_max] in the record's local frame
    /// (coefficients a, b, c, d); p runs linearly with ds. OpenDRIVE's
    /// `poly3` is the case u = p.
    #[serde(alias = "ParamPoly3")]
    ParamPoly3 {
        u: [f64; 4],
        v: [f64; 4],
        p_max: f64,
    },
}

/// One `<geometry>` record: a start pose and a shape over `length` metres.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PlanGeometry {
    /// Arc length at the start [m].
    pub s: f64,
    /// [m]
    pub x: f64,
    /// [m]
    pub y: f64,
    /// Start heading [rad].
    pub hdg: f64,
    /// [m]
    pub length: f64,
    #[serde(alias = "shape")]
    pub kind: GeometryKind,
}

/// Pose and curvature on a record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeometryPoint {
    pub x: f64,
    pub y: f64,
    pub heading: f64,
    pub curvature: f64,
}

impl PlanGeometry {
    /// The pose `ds` metres into the record (0 ≤ ds ≤ length).
    pub fn eval(&self, ds: f64) -> GeometryPoint {
        let (c, s) = (self.hdg.cos(), self.hdg.sin());
        let local = |u: f64, v: f64| (self.x + c * u - s * v, self.y + s * u + c * v);
        match self.kind {
            GeometryKind::Line => {
                let (x, y) = local(ds, 0.0);
                GeometryPoint {
                    x,
                    y,
                    heading: self.hdg,
                    curvature: 0.0,
                }
            }
            GeometryKind::Arc { curvature } => self.clothoid(ds, curvature, 0.0),
            GeometryKind::Spiral {
                curv_start,
                curv_end,
            } => {
                let rate = if self.length > 0.0 {
                    (curv_end - curv_start) / self.length
                } else {
                    0.0
                };
                self.clothoid(ds, curv_start, rate)
            }
            GeometryKind::ParamPoly3 { u, v, p_max } => {
                let p = if self.length > 0.0 {
                    ds * p_max / self.length
                } else {
                    0.0
                };
                let poly = |k: &[f64; 4]| {
                    (
                        k[0] + p * (k[1] + p * (k[2] + p * k[3])),
                        k[1] + p * (2.0 * k[2] + 3.0 * p * k[3]),
                        2.0 * k[2] + 6.0 * p * k[3],
                    )
                };
                let (pu, du, ddu) = poly(&u);
                let (pv, dv, ddv) = poly(&v);
                let (x, y) = local(pu, pv);
                let sp = du.hypot(dv);
                GeometryPoint {
                    x,
                    y,
                    heading: self.hdg + dv.atan2(du),
                    curvature: (du * ddv - dv * ddu) / (sp * sp * sp),
                }
            }
        }
    }

    /// θ(ds) = hdg + κ0·ds + ½·rate·ds²; the position is ∫cos θ, ∫sin θ by
    /// composite Gauss–Legendre, exact to round-off for pieces ≤ 1 m.
    fn clothoid(&self, ds: f64, k0: f64, rate: f64) -> GeometryPoint {
        let theta = |t: f64| self.hdg + t * (k0 + 0.5 * rate * t);
        let (mut x, mut y) = (self.x, self.y);
        if rate == 0.0 && k0.abs() > 1e-12 {
            // Closed form for an arc.
            let t1 = theta(ds);
            x += (t1.sin() - self.hdg.sin()) / k0;
            y -= (t1.cos() - self.hdg.cos()) / k0;
        } else {
            let n = (ds / 1.0).ceil().max(1.0) as usize;
            let h = ds / n as f64;
            for k in 0..n {
                let (a, b) = (k as f64 * h, (k + 1) as f64 * h);
                x += integrate(a, b, |t| theta(t).cos());
                y += integrate(a, b, |t| theta(t).sin());
            }
        }
        GeometryPoint {
            x,
            y,
            heading: theta(ds),
            curvature: k0 + rate * ds,
        }
    }

    /// The pose at the end of the record.
    pub fn end(&self) -> GeometryPoint {
        self.eval(self.length)
    }
}

/// How closely the fitted Π follows the source geometry, measured midway
/// between the samples (where a spline strays most).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct FitReport {
    /// Largest distance of a source point from Π: the shape error [m].
    pub max_position_error_m: f64,
    /// Largest |s on Π − s in the source| at the same point [m]: where the
    /// source's records are longer or shorter than the curves they
    /// describe (paramPoly3s whose p is not quite arc length), stations
    /// drift apart along the road.
    pub max_station_drift_m: f64,
    /// Largest heading difference [rad].
    pub max_heading_error_rad: f64,
    /// Length of Π minus the source's length [m].
    pub length_mismatch_m: f64,
    /// Largest jump between a record's end and the next record's start [m]
    /// (a gap in the source file).
    pub max_record_gap_m: f64,
    /// Number of samples Π was fitted through.
    pub samples: usize,
}

/// Π through a chain of plan-view records, and how well it fits them.
/// Records must be sorted by `s`, with positive lengths.
pub fn fit_plan_view(records: &[PlanGeometry]) -> Result<(ReferencePath, FitReport), PathError> {
    if records.is_empty() {
        return Err(PathError::TooFewPoints(0));
    }
    let s0 = records[0].s;
    let mut points = Vec::new();
    let mut stations = Vec::new();
    let mut max_gap: f64 = 0.0;
    for (i, rec) in records.iter().enumerate() {
        let n = (rec.length / SAMPLE_SPACING_M).ceil().max(1.0) as usize;
        if i > 0 {
            let prev = records[i - 1].end();
            max_gap = max_gap.max((prev.x - rec.x).hypot(prev.y - rec.y));
        }
        for k in 0..n {
            let ds = rec.length * k as f64 / n as f64;
            let p = rec.eval(ds);
            points.push([p.x, p.y]);
            stations.push(rec.s - s0 + ds);
        }
    }
    let last = records[records.len() - 1];
    let end = last.end();
    points.push([end.x, end.y]);
    stations.push(last.s - s0 + last.length);
    let path =
        ReferencePath::from_arc_length_samples(&points, &stations, records[0].hdg, end.heading)?;

    let mut report = FitReport {
        samples: points.len(),
        max_record_gap_m: max_gap,
        length_mismatch_m: path.length() - stations[stations.len() - 1],
        ..FitReport::default()
    };
    for rec in records {
        let n = (rec.length / SAMPLE_SPACING_M).ceil().max(1.0) as usize;
        for k in 0..n {
            let ds = rec.length * (k as f64 + 0.5) / n as f64;
            let truth = rec.eval(ds);
            let station = rec.s - s0 + ds;
            let foot = path
                .to_frenet_near(truth.x, truth.y, station)
                .unwrap_or(crate::FrenetPoint { s: station, d: 0.0 });
            let q = path.sample(foot.s);
            let shape_error = if foot.d == 0.0 {
                (q.x - truth.x).hypot(q.y - truth.y)
            } else {
                foot.d.abs()
            };
            report.max_position_error_m = report.max_position_error_m.max(shape_error);
            report.max_station_drift_m = report.max_station_drift_m.max((foot.s - station).abs());
            report.max_heading_error_rad = report
                .max_heading_error_rad
                .max(crate::frenet::wrap_angle(q.heading - truth.heading).abs());
        }
    }
    Ok((path, report))
}

/// Chains records end to end from a start pose: each kind with its length,
/// for building roads in code.
pub fn chain(x: f64, y: f64, hdg: f64, parts: &[(GeometryKind, f64)]) -> Vec<PlanGeometry> {
    let mut out: Vec<PlanGeometry> = Vec::with_capacity(parts.len());
    let (mut x, mut y, mut hdg, mut s) = (x, y, hdg, 0.0);
    for &(kind, length) in parts {
        let rec = PlanGeometry {
            s,
            x,
            y,
            hdg,
            length,
            kind,
        };
        let e = rec.end();
        (x, y, hdg, s) = (e.x, e.y, e.heading, s + length);
        out.push(rec);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn arc_and_spiral_closed_forms() {
        let arc = PlanGeometry {
            s: 0.0,
            x: 0.0,
            y: 0.0,
            hdg: 0.0,
            length: PI * 50.0,
            kind: GeometryKind::Arc { curvature: 0.02 },
        };
        let e = arc.end();
        assert!(e.x.abs() < 1e-9 && (e.y - 100.0).abs() < 1e-9 && (e.heading - PI).abs() < 1e-12);
        // A spiral with zero curvature rate is an arc: both integrators agree.
        let spiral = PlanGeometry {
            kind: GeometryKind::Spiral {
                curv_start: 0.02,
                curv_end: 0.02,
            },
            ..arc
        };
        let f = spiral.end();
        assert!((f.x - e.x).abs() < 1e-9 && (f.y - e.y).abs() < 1e-9);
        // Clothoid from 0 to κ over L turns by κL/2.
        let clothoid = PlanGeometry {
            length: 60.0,
            kind: GeometryKind::Spiral {
                curv_start: 0.0,
                curv_end: 0.01,
            },
            ..arc
        };
        assert!((clothoid.end().heading - 0.3).abs() < 1e-12);
        assert!((clothoid.eval(30.0).curvature - 0.005).abs() < 1e-15);
    }

    #[test]
    fn param_poly3_line_and_parabola() {
        let line = PlanGeometry {
            s: 0.0,
            x: 1.0,
            y: 2.0,
            hdg: PI / 2.0,
            length: 10.0,
            kind: GeometryKind::ParamPoly3 {
                u: [0.0, 1.0, 0.0, 0.0],
                v: [0.0; 4],
                p_max: 1.0 * 10.0,
            },
        };
        let e = line.end();
        assert!((e.x - 1.0).abs() < 1e-12 && (e.y - 12.0).abs() < 1e-12);
        let parabola = PlanGeometry {
            kind: GeometryKind::ParamPoly3 {
                u: [0.0, 1.0, 0.0, 0.0],
                v: [0.0, 0.0, 0.01, 0.0],
                p_max: 10.0,
            },
            hdg: 0.0,
            ..line
        };
        assert!((parabola.eval(0.0).curvature - 0.02).abs() < 1e-12);
    }

    #[test]
    fn fitted_path_follows_a_line_spiral_arc_chain() {
        let recs = chain(
            0.0,
            0.0,
            0.3,
            &[
                (GeometryKind::Line, 100.0),
                (
                    GeometryKind::Spiral {
                        curv_start: 0.0,
                        curv_end: 0.01,
                    },
                    40.0,
                ),
                (GeometryKind::Arc { curvature: 0.01 }, 80.0),
                (GeometryKind::Arc { curvature: -0.02 }, 50.0),
            ],
        );
        let (path, fit) = fit_plan_view(&recs).unwrap();
        assert!(fit.max_position_error_m < 1e-3, "{fit:?}");
        assert!(fit.max_heading_error_rad < 1e-3, "{fit:?}");
        assert!(fit.length_mismatch_m.abs() < 1e-3, "{fit:?}");
        assert!(fit.max_record_gap_m < 1e-9);
        // On the smooth stretches the curvature is the source's.
        assert!((path.curvature(180.0) - 0.01).abs() < 1e-5);
        assert!((path.curvature(120.0) - 0.005).abs() < 1e-5);
        assert!(path.curvature(50.0).abs() < 1e-6);
    }
}
