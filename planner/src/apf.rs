//! The static artificial potential fields and the speed objective
//! (Section 3.1–3.2): the effective reference speed and speed cost
//! (Eqs. 1–2), the road-boundary Gaussians (Eqs. 3–4), the keep-right
//! sigmoid (Eq. 5), and the comfort term W_c's weights.
//!
//! Lateral fields are functions of d alone (the remark after Eq. 5); each
//! returns its value and first and second derivatives in d, which the LTP
//! uses for its Newton-type model.

use roads::{LaneSpan, RoadEdges};

/// A scalar field and its first two derivatives.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Field1 {
    pub value: f64,
    pub d1: f64,
    pub d2: f64,
}

impl std::ops::Add for Field1 {
    type Output = Field1;
    fn add(self, o: Field1) -> Field1 {
        Field1 {
            value: self.value + o.value,
            d1: self.d1 + o.d1,
            d2: self.d2 + o.d2,
        }
    }
}

impl Field1 {
    pub fn scale(self, k: f64) -> Field1 {
        Field1 {
            value: k * self.value,
            d1: k * self.d1,
            d2: k * self.d2,
        }
    }
}

/// Eq. (3): W_b^i(h) = exp(−(η h̃)⁴), with the distance h to the edge
/// normalised by half a lane width, h̃ = h / (w/2), so that η keeps its
/// meaning on any lane width (DESIGN.md §6). Derivatives are in h [m].
pub fn boundary_gaussian(h_m: f64, half_lane_m: f64, eta: f64) -> Field1 {
    let x = eta * h_m / half_lane_m;
    let dx = eta / half_lane_m;
    let x4 = x.powi(4);
    let w = (-x4).exp();
    // d/dx e^{−x⁴} = −4x³ e^{−x⁴};  d²/dx² = (16x⁶ − 12x²) e^{−x⁴}
    Field1 {
        value: w,
        d1: -4.0 * x.powi(3) * w * dx,
        d2: (16.0 * x.powi(6) - 12.0 * x * x) * w * dx * dx,
    }
}

/// Eq. (5): W_l(h_c) = 1 / (1 + e^{β h_c}); β = 1 /m is the paper's.
/// Derivatives are in h_c [m].
pub fn keep_right_sigmoid(h_c_m: f64, beta_per_m: f64) -> Field1 {
    let e = (beta_per_m * h_c_m).clamp(-700.0, 700.0).exp();
    let w = 1.0 / (1.0 + e);
    // σ(−x) with x = βh: σ' = −β e/(1+e)², σ'' = β² e (e − 1)/(1+e)³
    Field1 {
        value: w,
        d1: -beta_per_m * e * w * w,
        d2: beta_per_m * beta_per_m * e * (e - 1.0) * w * w * w,
    }
}

/// The static lateral field K_b W_b + K_l W_l as a function of d [m]:
/// Eq. (4) on the carriageway's edges plus Eq. (5) on the left boundary of
/// the rightmost free lane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticField {
    pub k_b: f64,
    pub k_l: f64,
    pub eta: f64,
    pub beta_per_m: f64,
    /// Half a lane width, the normalisation of Eq. (3) [m].
    pub half_lane_m: f64,
}

impl StaticField {
    /// The field at d, with road edges `edges` and the keep-right
    /// boundary at `d_keep` (the left boundary of the rightmost free lane).
    pub fn at(&self, d: f64, edges: &RoadEdges, d_keep: f64) -> Field1 {
        let left = boundary_gaussian(edges.h_left(d), self.half_lane_m, self.eta);
        let right = boundary_gaussian(edges.h_right(d), self.half_lane_m, self.eta);
        let keep = keep_right_sigmoid(d_keep - d, self.beta_per_m);
        // dh_l/dd = −1, dh_r/dd = +1, dh_c/dd = −1
        let flip = |f: Field1| Field1 {
            value: f.value,
            d1: -f.d1,
            d2: f.d2,
        };
        (flip(left) + right).scale(self.k_b) + flip(keep).scale(self.k_l)
    }
}

/// Implicit lane centring (Section 3.2, after CaCeBo24): the K_l that puts
/// the minimum of the static field at the centre of `lane`. At the centre
/// d_c the field's slope must vanish,
///
///   K_b (W_b^l′(d_c) + W_b^r′(d_c)) + K_l W_l′(d_c) = 0,
///
/// which fixes K_l given K_b, η and β; it is a minimum when the second
/// derivative there is positive (checked by the tests for the shipped
/// defaults). `None` when the sigmoid has no slope at d_c.
pub fn lane_centring_k_l(
    k_b: f64,
    eta: f64,
    beta_per_m: f64,
    edges: &RoadEdges,
    lane: &LaneSpan,
) -> Option<f64> {
    let probe = StaticField {
        k_b,
        k_l: 0.0,
        eta,
        beta_per_m,
        half_lane_m: 0.5 * lane.width(),
    };
    let d_c = lane.centre();
    let boundary_slope = probe.at(d_c, edges, lane.d_left).d1;
    let sigmoid_slope = -keep_right_sigmoid(lane.d_left - d_c, beta_per_m).d1;
    (sigmoid_slope.abs() > 1e-12).then(|| -boundary_slope / sigmoid_slope)
}

/// The effective reference speed of Eq. (1) without its yaw-rate term:
/// min(v_des, v_max, √(a_l,max/|κ|)) with κ the road's curvature [m/s].
///
/// Eq. (1) puts √(a_l,max/|ω|) inside the min; optimised over, that
/// rewards yawing (the planner lowers v̄ by weaving, DESIGN.md §6) and is
/// not the lateral limit dimensionally (a_y = vω gives v ≤ a/|ω|). tvapf
/// keeps the min of the static limits here and bounds v·|ω| one-sidedly in
/// [`speed_cost`].
pub fn reference_speed(
    desired_mps: f64,
    limit_mps: f64,
    curvature_per_m: f64,
    a_lat_max: f64,
) -> f64 {
    let curve = if curvature_per_m.abs() > 1e-9 {
        (a_lat_max / curvature_per_m.abs()).sqrt()
    } else {
        f64::INFINITY
    };
    desired_mps.min(limit_mps).min(curve)
}

/// Eq. (2) in one-sided form, as least-squares residuals:
/// W_v = (v − v̄)² + relu(v|ω| − a_l,max)², returned as
/// (r₁, ∂r₁/∂v) and (r₂, ∂r₂/∂v, ∂r₂/∂ω).
pub fn speed_cost(v: f64, omega: f64, v_ref: f64, a_lat_max: f64) -> ((f64, f64), (f64, f64, f64)) {
    let track = (v - v_ref, 1.0);
    let a_y = v * omega;
    let excess = a_y.abs() - a_lat_max;
    let lat = if excess > 0.0 {
        let sign = a_y.signum();
        (excess, sign * omega, sign * v)
    } else {
        (0.0, 0.0, 0.0)
    };
    (track, lat)
}

/// The weights and scales of the comfort term W_c, a sum of weighted
/// least-squares residuals: lateral acceleration v·ω over a_l,max, yaw
/// rate over ω_max, acceleration over a_max, jerk over j_max·T_s and yaw
/// acceleration over ω̇_max·T_s (the residuals are
/// `ltp::cost_terms::comfort`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Comfort {
    pub w_lateral: f64,
    /// On (ω / ω_max)²: keeps the heading still where v·ω vanishes (at
    /// low speed).
    pub w_yaw_rate: f64,
    pub yaw_rate_max: f64,
    pub w_accel: f64,
    pub w_jerk: f64,
    pub w_yaw_accel: f64,
    pub a_lat_max: f64,
    pub a_max: f64,
    pub jerk_step: f64,
    pub yaw_accel_step: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use roads::{Direction, LaneKind};

    fn fd(f: impl Fn(f64) -> f64, x: f64) -> (f64, f64) {
        let h = 1e-4;
        (
            (f(x + h) - f(x - h)) / (2.0 * h),
            (f(x + h) - 2.0 * f(x) + f(x - h)) / (h * h),
        )
    }

    #[test]
    fn boundary_gaussian_values() {
        // At the edge: 1. At a lane centre of a 4 m lane with η = 1.2:
        // exp(−1.2⁴) = exp(−2.0736).
        assert_eq!(boundary_gaussian(0.0, 2.0, 1.2).value, 1.0);
        let c = boundary_gaussian(2.0, 2.0, 1.2);
        assert!((c.value - (-2.0736f64).exp()).abs() < 1e-12);
        let (d1, d2) = fd(|h| boundary_gaussian(h, 2.0, 1.2).value, 1.3);
        let f = boundary_gaussian(1.3, 2.0, 1.2);
        assert!((f.d1 - d1).abs() < 1e-7 && (f.d2 - d2).abs() < 1e-5);
    }

    #[test]
    fn keep_right_sigmoid_values() {
        assert_eq!(keep_right_sigmoid(0.0, 1.0).value, 0.5);
        assert!((keep_right_sigmoid(2.0, 1.0).value - 1.0 / (1.0 + 2f64.exp())).abs() < 1e-15);
        let (d1, d2) = fd(|h| keep_right_sigmoid(h, 1.0).value, 0.7);
        let f = keep_right_sigmoid(0.7, 1.0);
        assert!((f.d1 - d1).abs() < 1e-7 && (f.d2 - d2).abs() < 1e-5);
    }

    fn paper_lane() -> (RoadEdges, LaneSpan) {
        let edges = RoadEdges {
            d_right: -4.0,
            d_left: 4.0,
        };
        let lane = LaneSpan {
            id: -1,
            kind: LaneKind::Driving,
            direction: Direction::Same,
            d_right: -4.0,
            d_left: 0.0,
            speed_limit_mps: 12.5,
        };
        (edges, lane)
    }

    #[test]
    fn derived_k_l_centres_the_ego_in_the_right_lane() {
        let (edges, lane) = paper_lane();
        let k_l = lane_centring_k_l(2.0, 1.2, 1.0, &edges, &lane).unwrap();
        let field = StaticField {
            k_b: 2.0,
            k_l,
            eta: 1.2,
            beta_per_m: 1.0,
            half_lane_m: 2.0,
        };
        let at = field.at(-2.0, &edges, 0.0);
        assert!(at.d1.abs() < 1e-12, "slope {}", at.d1);
        assert!(at.d2 > 0.0, "not a minimum: {}", at.d2);
        // The minimum over the right lane is its centre.
        let best = (0..=400)
            .map(|k| -4.0 + 4.0 * k as f64 / 400.0)
            .min_by(|a, b| {
                field
                    .at(*a, &edges, 0.0)
                    .value
                    .total_cmp(&field.at(*b, &edges, 0.0).value)
            })
            .unwrap();
        assert!((best + 2.0).abs() < 0.011, "minimum at {best}");
        // Hand check of the balance: K_b·4η⁴h̃³e^{−(ηh̃)⁴}/(w/2) = K_l·e²/(1+e²)²
        let lhs = 2.0 * 4.0 * 1.2f64.powi(4) * (-2.0736f64).exp() / 2.0;
        let rhs = k_l * 2f64.exp() / (1.0 + 2f64.exp()).powi(2);
        assert!((lhs - rhs).abs() < 1e-3 * lhs, "{lhs} vs {rhs}");
    }

    #[test]
    fn speed_objective() {
        assert_eq!(reference_speed(12.0, 12.5, 0.0, 1.0), 12.0);
        assert!((reference_speed(12.0, 12.5, 1.0 / 100.0, 1.0) - 10.0).abs() < 1e-12);
        let ((r1, _), (r2, dv, dw)) = speed_cost(10.0, 0.05, 12.0, 1.0);
        assert_eq!((r1, r2, dv, dw), (-2.0, 0.0, 0.0, 0.0));
        let (_, (r2, dv, dw)) = speed_cost(12.0, -0.1, 12.0, 1.0);
        assert!((r2 - 0.2).abs() < 1e-12 && (dv - 0.1).abs() < 1e-12 && (dw + 12.0).abs() < 1e-12);
    }
}
