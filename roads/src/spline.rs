//! Interpolating cubic splines of one variable: the C² building block of the
//! reference path Π (Definition 1).

/// How the two free conditions of an interpolating cubic spline are fixed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EndCondition {
    /// Zero second derivative at both ends.
    Natural,
    /// Given first derivatives (dy/du) at the first and last knot.
    Clamped { start: f64, end: f64 },
}

/// A C² piecewise cubic y(u) through knots (u_i, y_i) with strictly
/// increasing u_i.
///
/// Stored as the value and the second derivative at each knot (the classic
/// "moments" form): evaluation is exact, and C² holds by construction.
#[derive(Debug, Clone, PartialEq)]
pub struct CubicSpline {
    u: Vec<f64>,
    y: Vec<f64>,
    /// Second derivative d²y/du² at each knot.
    m: Vec<f64>,
}

/// Value and first three derivatives of a spline at one parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SplineEval {
    pub y: f64,
    pub dy: f64,
    pub d2y: f64,
    pub d3y: f64,
}

/// One interval's cubic y(u) = y0 + t (c1 + t (c2 + t c3)), t = u − u0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cubic {
    u0: f64,
    y0: f64,
    c1: f64,
    c2: f64,
    c3: f64,
}

impl Cubic {
    /// Value and derivatives at `u`.
    pub fn eval(&self, u: f64) -> SplineEval {
        let t = u - self.u0;
        SplineEval {
            y: self.y0 + t * (self.c1 + t * (self.c2 + t * self.c3)),
            dy: self.dy(u),
            d2y: 2.0 * self.c2 + 6.0 * t * self.c3,
            d3y: 6.0 * self.c3,
        }
    }

    /// The first derivative at `u`.
    pub fn dy(&self, u: f64) -> f64 {
        let t = u - self.u0;
        self.c1 + t * (2.0 * self.c2 + 3.0 * t * self.c3)
    }
}

impl CubicSpline {
    /// Fits the spline. `u` must be strictly increasing, with `u.len() ==
    /// y.len() >= 2`; callers validate their data first (the path does).
    pub fn new(u: &[f64], y: &[f64], end: EndCondition) -> Self {
        assert!(
            u.len() == y.len() && u.len() >= 2,
            "spline needs >= 2 knots"
        );
        let n = u.len();
        let h: Vec<f64> = u.windows(2).map(|w| w[1] - w[0]).collect();
        let slope: Vec<f64> = (0..n - 1).map(|i| (y[i + 1] - y[i]) / h[i]).collect();
        // Tridiagonal system  a_i M_{i-1} + b_i M_i + c_i M_{i+1} = r_i.
        let mut a = vec![0.0; n];
        let mut b = vec![0.0; n];
        let mut c = vec![0.0; n];
        let mut r = vec![0.0; n];
        for i in 1..n - 1 {
            a[i] = h[i - 1];
            b[i] = 2.0 * (h[i - 1] + h[i]);
            c[i] = h[i];
            r[i] = 6.0 * (slope[i] - slope[i - 1]);
        }
        match end {
            EndCondition::Natural => {
                b[0] = 1.0;
                b[n - 1] = 1.0;
            }
            EndCondition::Clamped { start, end } => {
                b[0] = 2.0 * h[0];
                c[0] = h[0];
                r[0] = 6.0 * (slope[0] - start);
                a[n - 1] = h[n - 2];
                b[n - 1] = 2.0 * h[n - 2];
                r[n - 1] = 6.0 * (end - slope[n - 2]);
            }
        }
        let m = solve_tridiagonal(&a, &b, &c, &r);
        Self {
            u: u.to_vec(),
            y: y.to_vec(),
            m,
        }
    }

    /// Parameter of the first and last knot.
    pub fn domain(&self) -> (f64, f64) {
        (self.u[0], self.u[self.u.len() - 1])
    }

    /// Knot parameters.
    pub fn knots(&self) -> &[f64] {
        &self.u
    }

    /// Index i of the interval [u_i, u_{i+1}] that holds `u` (clamped to the
    /// first and last interval outside the domain).
    pub fn interval(&self, u: f64) -> usize {
        let last = self.u.len() - 2;
        match self.u.partition_point(|&k| k <= u) {
            0 => 0,
            p => (p - 1).min(last),
        }
    }

    /// Evaluates the spline on a known interval (see [`Self::interval`]).
    pub fn eval_in(&self, i: usize, u: f64) -> SplineEval {
        self.cubic(i).eval(u)
    }

    /// The polynomial of interval `i`: its coefficients computed once, for
    /// the many evaluations of one arc-length integral.
    pub fn cubic(&self, i: usize) -> Cubic {
        let h = self.u[i + 1] - self.u[i];
        let (m0, m1) = (self.m[i], self.m[i + 1]);
        Cubic {
            u0: self.u[i],
            y0: self.y[i],
            c1: (self.y[i + 1] - self.y[i]) / h - h * (2.0 * m0 + m1) / 6.0,
            c2: 0.5 * m0,
            c3: (m1 - m0) / (6.0 * h),
        }
    }

    /// Evaluates the spline (cubic extrapolation of the end intervals
    /// outside the domain).
    pub fn eval(&self, u: f64) -> SplineEval {
        self.eval_in(self.interval(u), u)
    }
}

/// Thomas algorithm; the spline systems are diagonally dominant, so no
/// pivoting is needed.
fn solve_tridiagonal(a: &[f64], b: &[f64], c: &[f64], r: &[f64]) -> Vec<f64> {
    let n = b.len();
    let mut cp = vec![0.0; n];
    let mut rp = vec![0.0; n];
    cp[0] = c[0] / b[0];
    rp[0] = r[0] / b[0];
    for i in 1..n {
        let den = b[i] - a[i] * cp[i - 1];
        cp[i] = c[i] / den;
        rp[i] = (r[i] - a[i] * rp[i - 1]) / den;
    }
    let mut x = vec![0.0; n];
    x[n - 1] = rp[n - 1];
    for i in (0..n - 1).rev() {
        x[i] = rp[i] - cp[i] * x[i + 1];
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reproduces_a_cubic_with_clamped_ends() {
        let f = |u: f64| 1.0 - 2.0 * u + 0.5 * u * u + 0.1 * u * u * u;
        let df = |u: f64| -2.0 + u + 0.3 * u * u;
        let u: Vec<f64> = vec![0.0, 0.7, 1.5, 2.0, 3.2, 4.0];
        let y: Vec<f64> = u.iter().map(|&u| f(u)).collect();
        let s = CubicSpline::new(
            &u,
            &y,
            EndCondition::Clamped {
                start: df(0.0),
                end: df(4.0),
            },
        );
        for k in 0..=40 {
            let x = k as f64 * 0.1;
            let e = s.eval(x);
            assert!((e.y - f(x)).abs() < 1e-12, "y at {x}");
            assert!((e.dy - df(x)).abs() < 1e-11, "dy at {x}");
            assert!((e.d2y - (1.0 + 0.6 * x)).abs() < 1e-10, "d2y at {x}");
            assert!((e.d3y - 0.6).abs() < 1e-9, "d3y at {x}");
        }
    }

    #[test]
    fn natural_spline_is_c2_at_knots_and_interpolates() {
        let u = [0.0, 1.0, 2.5, 3.0, 5.0];
        let y = [0.0, 2.0, -1.0, 0.5, 3.0];
        let s = CubicSpline::new(&u, &y, EndCondition::Natural);
        for i in 1..u.len() - 1 {
            let left = s.eval_in(i - 1, u[i]);
            let right = s.eval_in(i, u[i]);
            assert!((left.y - y[i]).abs() < 1e-12);
            assert!((left.y - right.y).abs() < 1e-12);
            assert!((left.dy - right.dy).abs() < 1e-12);
            assert!((left.d2y - right.d2y).abs() < 1e-12);
        }
        assert!(s.eval(0.0).d2y.abs() < 1e-12);
        assert!(s.eval(5.0).d2y.abs() < 1e-12);
    }

    #[test]
    fn interval_lookup_clamps_outside_the_domain() {
        let s = CubicSpline::new(&[0.0, 1.0, 2.0], &[0.0, 1.0, 0.0], EndCondition::Natural);
        assert_eq!(s.interval(-1.0), 0);
        assert_eq!(s.interval(0.0), 0);
        assert_eq!(s.interval(1.0), 1);
        assert_eq!(s.interval(2.0), 1);
        assert_eq!(s.interval(9.0), 1);
    }
}
