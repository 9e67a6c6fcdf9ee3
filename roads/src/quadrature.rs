//! 8-point Gauss–Legendre quadrature: exact for polynomials up to degree
//! 15, and to round-off for the smooth integrands of arc length and
//! clothoids over the short pieces they are applied to.

const NODES: [f64; 4] = [
    0.183_434_642_495_649_8,
    0.525_532_409_916_329,
    0.796_666_477_413_626_7,
    0.960_289_856_497_536_3,
];
const WEIGHTS: [f64; 4] = [
    0.362_683_783_378_362,
    0.313_706_645_877_887_3,
    0.222_381_034_453_374_5,
    0.101_228_536_290_376_3,
];

/// ∫ f over [a, b].
pub fn integrate(a: f64, b: f64, mut f: impl FnMut(f64) -> f64) -> f64 {
    let (mid, half) = (0.5 * (a + b), 0.5 * (b - a));
    let mut sum = 0.0;
    for (n, w) in NODES.iter().zip(WEIGHTS) {
        sum += w * (f(mid - half * n) + f(mid + half * n));
    }
    sum * half
}

#[cfg(test)]
mod tests {
    #[test]
    fn exact_for_degree_15() {
        let v = super::integrate(-1.0, 2.0, |x| x.powi(15) + 3.0 * x * x);
        let exact = (2f64.powi(16) - 1.0) / 16.0 + (8.0 + 1.0);
        assert!((v - exact).abs() < 1e-9 * exact);
    }
}
