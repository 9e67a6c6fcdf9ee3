//! The Safe-Stop terminal set (Section 4.2, Eqs. 16–17).

use serde::Serialize;

use crate::config::PlannerConfig;

/// Eq. (16): stopping distance from speed ν of the braking manoeuvre with
/// reaction time τ, jerk build-up to |α_min| at j_max, then constant
/// deceleration α_min; with its derivative in ν [m, s].
pub fn stopping_distance(v_mps: f64, config: &PlannerConfig) -> (f64, f64) {
    let a = config.stop_decel_mps2.abs();
    let k = config.stop_reaction_s + a / config.stop_jerk_mps3;
    let v = v_mps.max(0.0);
    (v * (k + v / (2.0 * a)), k + v / a)
}

/// The terminal set of Eq. (17) for one instance: the ego ends in the lane
/// centred at `d_centre`, nearly aligned with Π, at most at ν_ter, and able
/// to stop before `s_limit` (the worst-case rear of the nearest actor ahead
/// in that lane, minus the clearances: the DESIGN.md §6 reading of
/// s_t = s_o − δs − D, with D(ν_N) left in the constraint). The
/// constraints it makes are `ltp::constraints::terminal`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TerminalSet {
    pub d_centre: f64,
    pub d_tol: f64,
    pub psi_tol: f64,
    pub v_max: f64,
    /// s_N + D(ν_N) ≤ s_limit [m].
    pub s_limit: f64,
}

/// Eq. (17)'s stopping condition where the worst-case window ends
/// (`PlannerConfig::worst_case_window_s`): the next instance comes within
/// the window, and the fallback it may need, braking from there, must be
/// safe against the worst case. Beyond the window the plan is held to
/// the windowed rears (`reachable::windowed_rear`), which it may pass
/// only because it is revised before it gets there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WindowStop {
    /// The window's last step m.
    pub step: usize,
    /// s_m + D(ν_m) ≤ s_limit [m]: the worst-case rear at m of the nearest
    /// same-direction actor ahead whose zone's lateral band holds the ego
    /// there (the road's drivable end when none), minus the clearances.
    pub s_limit: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stopping_distance_by_hand() {
        let c = PlannerConfig::default();
        // τ = 0.5, j = 10, a = 4: 12·(0.5 + 0.4 + 1.5) = 28.8 m.
        let (d, dd) = stopping_distance(12.0, &c);
        assert!((d - 28.8).abs() < 1e-12);
        assert!((dd - (0.9 + 3.0)).abs() < 1e-12);
        assert_eq!(stopping_distance(0.0, &c).0, 0.0);
    }
}
