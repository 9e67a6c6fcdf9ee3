use nalgebra::{SMatrix, Vector2, Vector5};

use super::ContinuousModel;

/// The NMPC's kinematic single-track model, Eq. (18): state
/// χ = [x, y, θ, v, δ] ([m, m, rad, m/s, rad]: rear-axle position, heading,
/// speed, steering angle) and input u = [a, w_δ] ([m/s², rad/s]); Eq. (19)
/// is its discretisation by [`ContinuousModel::discretise`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinematicSingleTrack {
    /// Wheelbase L [m].
    pub wheelbase_m: f64,
}

impl ContinuousModel<5, 2> for KinematicSingleTrack {
    fn derivative(&self, x: &Vector5<f64>, u: &Vector2<f64>) -> Vector5<f64> {
        let (theta, v, delta) = (x[2], x[3], x[4]);
        Vector5::new(
            v * theta.cos(),
            v * theta.sin(),
            v * delta.tan() / self.wheelbase_m,
            u[0],
            u[1],
        )
    }

    fn jacobians(
        &self,
        x: &Vector5<f64>,
        _u: &Vector2<f64>,
    ) -> (SMatrix<f64, 5, 5>, SMatrix<f64, 5, 2>) {
        let (theta, v, delta) = (x[2], x[3], x[4]);
        let (s, c) = theta.sin_cos();
        let l = self.wheelbase_m;
        let cd = delta.cos();
        let mut a = SMatrix::<f64, 5, 5>::zeros();
        a[(0, 2)] = -v * s;
        a[(0, 3)] = c;
        a[(1, 2)] = v * c;
        a[(1, 3)] = s;
        a[(2, 3)] = delta.tan() / l;
        a[(2, 4)] = v / (l * cd * cd);
        let mut b = SMatrix::<f64, 5, 2>::zeros();
        b[(3, 0)] = 1.0;
        b[(4, 1)] = 1.0;
        (a, b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::rk4::tests::check_model;

    #[test]
    fn jacobians_and_scheme() {
        let m = KinematicSingleTrack { wheelbase_m: 2.7 };
        // At Table 1's yaw-rate limit.
        check_model(
            &m,
            Vector5::new(10.0, -2.0, 0.3, 12.0, 0.017),
            Vector2::new(0.5, -0.05),
            0.2,
            4e-6,
        );
        // Three times the yaw-rate limit, steering at 0.2 rad/s.
        check_model(
            &m,
            Vector5::new(10.0, -2.0, 0.3, 12.0, 0.05),
            Vector2::new(0.5, -0.2),
            0.2,
            6e-5,
        );
        // Near full lock at the steering-rate limit.
        check_model(
            &m,
            Vector5::new(0.0, 0.0, -1.0, 2.0, -0.4),
            Vector2::new(-0.9, 0.5),
            0.2,
            5e-6,
        );
    }

    #[test]
    fn constant_steer_drives_a_circle() {
        let m = KinematicSingleTrack { wheelbase_m: 2.7 };
        let delta: f64 = 0.1;
        let r = 2.7 / delta.tan();
        let mut x = Vector5::new(0.0, 0.0, 0.0, 5.0, delta);
        let t_half = std::f64::consts::PI * r / 5.0;
        let n = 2000;
        for _ in 0..n {
            x = m.step(&x, &Vector2::zeros(), t_half / n as f64);
        }
        assert!(x[0].abs() < 1e-6 && (x[1] - 2.0 * r).abs() < 1e-6, "{x}");
    }
}
