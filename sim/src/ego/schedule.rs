//! When the LTP runs: every instance period (Table 2: 5 s), counted in
//! physics steps from the start of the run, and when the NMPC runs (every
//! 0.2 s).

use crate::scenario::Rates;

/// The multi-rate schedule of the ego stack, in physics steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Schedule {
    pub ltp_every: usize,
    pub nmpc_every: usize,
}

impl Schedule {
    pub fn new(rates: &Rates) -> Self {
        let every = |period: f64| (period / rates.physics_dt_s).round().max(1.0) as usize;
        Self {
            ltp_every: every(rates.ltp_period_s),
            nmpc_every: every(rates.nmpc_period_s),
        }
    }

    /// Whether an LTP instance is due at physics step `k`.
    pub fn ltp_due(&self, k: usize) -> bool {
        k.is_multiple_of(self.ltp_every)
    }

    /// Whether an NMPC step is due at physics step `k`.
    pub fn nmpc_due(&self, k: usize) -> bool {
        k.is_multiple_of(self.nmpc_every)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_2_periods_in_physics_steps() {
        let s = Schedule::new(&Rates::default());
        assert_eq!((s.ltp_every, s.nmpc_every), (500, 20));
        assert!(s.ltp_due(0) && s.ltp_due(500) && !s.ltp_due(499));
        assert!(s.nmpc_due(40) && !s.nmpc_due(41));
    }
}
