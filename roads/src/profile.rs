//! Piecewise cubic functions of s, the form OpenDRIVE uses for lane widths,
//! lane offsets and elevation: f(s) = a + b·ds + c·ds² + d·ds³ with ds
//! measured from the start of the piece that holds s.

/// One cubic piece, valid from `s_start` [m] to the next piece's start.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CubicPiece {
    /// Start of the piece along Π [m].
    pub s_start: f64,
    pub a: f64,
    pub b: f64,
    pub c: f64,
    pub d: f64,
}

impl CubicPiece {
    /// The constant `value` from `s_start` on.
    pub fn constant(s_start: f64, value: f64) -> Self {
        Self {
            s_start,
            a: value,
            b: 0.0,
            c: 0.0,
            d: 0.0,
        }
    }

    /// Value and first derivative at ds from the piece's start.
    fn eval(&self, ds: f64) -> (f64, f64) {
        (
            self.a + ds * (self.b + ds * (self.c + ds * self.d)),
            self.b + ds * (2.0 * self.c + 3.0 * ds * self.d),
        )
    }
}

/// A function of s made of cubic pieces sorted by `s_start`; zero before
/// the first piece (and everywhere when empty).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Profile {
    pieces: Vec<CubicPiece>,
}

impl Profile {
    /// A profile from pieces in any order (they are sorted by `s_start`).
    pub fn new(mut pieces: Vec<CubicPiece>) -> Self {
        pieces.sort_by(|a, b| a.s_start.total_cmp(&b.s_start));
        Self { pieces }
    }

    /// The constant `value` everywhere from s = `s_start` on.
    pub fn constant(s_start: f64, value: f64) -> Self {
        Self::new(vec![CubicPiece::constant(s_start, value)])
    }

    pub fn pieces(&self) -> &[CubicPiece] {
        &self.pieces
    }

    pub fn is_empty(&self) -> bool {
        self.pieces.is_empty()
    }

    /// f(s).
    pub fn value(&self, s: f64) -> f64 {
        self.value_and_slope(s).0
    }

    /// f(s) and df/ds.
    pub fn value_and_slope(&self, s: f64) -> (f64, f64) {
        match self.pieces.partition_point(|p| p.s_start <= s) {
            0 => (0.0, 0.0),
            k => {
                let p = &self.pieces[k - 1];
                p.eval(s - p.s_start)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn evaluates_the_piece_holding_s() {
        let p = Profile::new(vec![
            CubicPiece {
                s_start: 10.0,
                a: 1.0,
                b: 0.5,
                c: 0.0,
                d: 0.0,
            },
            CubicPiece {
                s_start: 0.0,
                a: 3.0,
                b: 0.0,
                c: 0.01,
                d: -0.001,
            },
        ]);
        assert_eq!(p.value(-1.0), 0.0);
        assert!((p.value(2.0) - (3.0 + 0.04 - 0.008)).abs() < 1e-12);
        assert!((p.value_and_slope(2.0).1 - (0.04 - 0.012)).abs() < 1e-12);
        assert!((p.value(12.0) - 2.0).abs() < 1e-12);
    }
}
