use nalgebra::{SMatrix, SVector};

/// ẋ = f(x, u) with its Jacobians ∂f/∂x and ∂f/∂u.
pub trait ContinuousModel<const NX: usize, const NU: usize> {
    fn derivative(&self, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> SVector<f64, NX>;
    fn jacobians(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> (SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>);

    /// One RK4 step of length `dt` [s] with `u` held: x⁺ only.
    fn step(&self, x: &SVector<f64, NX>, u: &SVector<f64, NU>, dt: f64) -> SVector<f64, NX> {
        let k1 = self.derivative(x, u);
        let k2 = self.derivative(&(x + k1 * (0.5 * dt)), u);
        let k3 = self.derivative(&(x + k2 * (0.5 * dt)), u);
        let k4 = self.derivative(&(x + k3 * dt), u);
        x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0)
    }

    /// One RK4 step with the Jacobians of x⁺ with respect to x and u.
    fn discretise(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        dt: f64,
    ) -> Discretised<NX, NU> {
        let id = SMatrix::<f64, NX, NX>::identity();
        let h = 0.5 * dt;
        let k1 = self.derivative(x, u);
        let (a1, b1) = self.jacobians(x, u);
        let x2 = x + k1 * h;
        let k2 = self.derivative(&x2, u);
        let (a2, b2) = self.jacobians(&x2, u);
        let (k2x, k2u) = (a2 * (id + a1 * h), a2 * b1 * h + b2);
        let x3 = x + k2 * h;
        let k3 = self.derivative(&x3, u);
        let (a3, b3) = self.jacobians(&x3, u);
        let (k3x, k3u) = (a3 * (id + k2x * h), a3 * k2u * h + b3);
        let x4 = x + k3 * dt;
        let k4 = self.derivative(&x4, u);
        let (a4, b4) = self.jacobians(&x4, u);
        let (k4x, k4u) = (a4 * (id + k3x * dt), a4 * k3u * dt + b4);
        let w = dt / 6.0;
        Discretised {
            next: x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * w,
            a: id + (a1 + k2x * 2.0 + k3x * 2.0 + k4x) * w,
            b: (b1 + k2u * 2.0 + k3u * 2.0 + k4u) * w,
        }
    }
}

/// x⁺ = g(x, u) and its Jacobians A = ∂g/∂x, B = ∂g/∂u at one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Discretised<const NX: usize, const NU: usize> {
    pub next: SVector<f64, NX>,
    pub a: SMatrix<f64, NX, NX>,
    pub b: SMatrix<f64, NX, NU>,
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Checks A and B of `discretise` against central differences of
    /// `step`, and `step` against a 2000-substep reference.
    pub fn check_model<const NX: usize, const NU: usize, M: ContinuousModel<NX, NU>>(
        m: &M,
        x: SVector<f64, NX>,
        u: SVector<f64, NU>,
        dt: f64,
        scheme_tol: f64,
    ) {
        let d = m.discretise(&x, &u, dt);
        assert!((d.next - m.step(&x, &u, dt)).norm() < 1e-12);
        let eps = 1e-6;
        for j in 0..NX {
            let mut e = SVector::<f64, NX>::zeros();
            e[j] = eps;
            let fd = (m.step(&(x + e), &u, dt) - m.step(&(x - e), &u, dt)) / (2.0 * eps);
            assert!(
                (fd - d.a.column(j)).norm() < 1e-7,
                "A column {j}: {fd} vs {}",
                d.a.column(j)
            );
        }
        for j in 0..NU {
            let mut e = SVector::<f64, NU>::zeros();
            e[j] = eps;
            let fd = (m.step(&x, &(u + e), dt) - m.step(&x, &(u - e), dt)) / (2.0 * eps);
            assert!(
                (fd - d.b.column(j)).norm() < 1e-7,
                "B column {j}: {fd} vs {}",
                d.b.column(j)
            );
        }
        let n = 2000;
        let mut r = x;
        for _ in 0..n {
            r = m.step(&r, &u, dt / n as f64);
        }
        assert!(
            (r - d.next).norm() < scheme_tol,
            "scheme error {}",
            (r - d.next).norm()
        );
    }
}
