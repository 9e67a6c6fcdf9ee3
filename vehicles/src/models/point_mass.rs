use nalgebra::{Matrix2x4, Matrix4, SMatrix, Vector2, Vector4};

use super::ContinuousModel;

/// The LTP's material point in the Frenet frame, Eq. (11): state
/// ξ = [s, d, ψ, ν] ([m, m, rad, m/s]: arc length, lateral offset, heading
/// relative to Π, speed) and input λ = [α, ω] ([m/s², rad/s]); Eq. (12) is
/// its discretisation by [`ContinuousModel::discretise`].
///
/// As in the paper, the map ignores the curvature of Π (ṡ = ν cos ψ rather
/// than ν cos ψ / (1 − κd)): exact on straight roads, within |κd| (about
/// 1 % on the curved suburban road) elsewhere.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FrenetPointMass;

impl ContinuousModel<4, 2> for FrenetPointMass {
    fn derivative(&self, x: &Vector4<f64>, u: &Vector2<f64>) -> Vector4<f64> {
        let (psi, nu) = (x[2], x[3]);
        Vector4::new(nu * psi.cos(), nu * psi.sin(), u[1], u[0])
    }

    fn jacobians(&self, x: &Vector4<f64>, _u: &Vector2<f64>) -> (Matrix4<f64>, SMatrix<f64, 4, 2>) {
        let (psi, nu) = (x[2], x[3]);
        let (s, c) = psi.sin_cos();
        #[rustfmt::skip]
        let a = Matrix4::new(
            0.0, 0.0, -nu * s, c,
            0.0, 0.0, nu * c, s,
            0.0, 0.0, 0.0, 0.0,
            0.0, 0.0, 0.0, 0.0,
        );
        #[rustfmt::skip]
        let b = Matrix2x4::new(
            0.0, 0.0, 0.0, 1.0,
            0.0, 0.0, 1.0, 0.0,
        ).transpose();
        (a, b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::rk4::tests::check_model;

    #[test]
    fn jacobians_and_scheme() {
        let m = FrenetPointMass;
        check_model(
            &m,
            Vector4::new(100.0, -2.0, 0.05, 11.0),
            Vector2::new(0.9, -0.07),
            0.5,
            5e-8,
        );
        // Far beyond Table 1 (ω = 0.2 rad/s for 0.5 s): still a small error.
        check_model(
            &m,
            Vector4::new(0.0, 1.0, -0.3, 3.0),
            Vector2::new(-0.9, 0.2),
            0.5,
            1e-6,
        );
    }

    #[test]
    fn straight_constant_acceleration_is_exact() {
        let m = FrenetPointMass;
        let x = m.step(
            &Vector4::new(0.0, -2.0, 0.0, 8.0),
            &Vector2::new(0.9, 0.0),
            0.5,
        );
        assert!((x[0] - (8.0 * 0.5 + 0.5 * 0.9 * 0.25)).abs() < 1e-12);
        assert!((x[3] - 8.45).abs() < 1e-12 && x[1] == -2.0);
    }
}
