//! Whether any trajectory of the FHOCP can get past the lead at all: a
//! gate across the road, moving with the lead's zone, that the TVAPF
//! zones (Eqs. 7, 14–15) close from some step to the horizon's end. When one
//! exists the overtake hypotheses cannot reach what they aim at, and the
//! LTP does not solve them. In twelve cases of the adversarial sweep (373
//! instances) 87 % of their solves ended infeasible, squeezed between the
//! lead's zone and an oncoming phantom's, and took three quarters of the
//! planner's time (issue 17).
//!
//! The argument. A gate is the interval G_j = [c_j − g, c_j + g] of arc
//! lengths around c_j = s_c,L(j) + f·half_s,L(j), a fixed fraction f of the
//! lead's zone. It is closed at step j when every point (s, d) with s in
//! G_j, no farther than the ego can be at step j (Table 1's acceleration
//! and the hard speed bound), and d within the road's hard bounds violates
//! some zone's constraint h ≥ ρ by more than the feasibility tolerance.
//! Let G_j be closed for every j from k to N, and the ego unable to be
//! ahead of G_k at step k (beyond its reach, or, for k = 1, behind G_0
//! at the start). Then it is behind G_k at step k (it cannot stand in a
//! closed gate), and if it were ahead of G_j at a later step j it would
//! have been behind G_{j−1} at the step before and advanced more than
//! 2g + c_j − c_{j−1} in one step; with that above the most a step can
//! advance, this is impossible. So the ego ends the horizon behind
//! c_N + g, which a gate is only taken for when it lies within the lead's
//! zone (c_N + g ≤ s_c,L(N) + half_s,L(N)): no plan has passed the lead.
//!
//! Each zone closes only the lateral interval it closes over the whole
//! gate (at the gate's end farthest from its centre); the road's hard
//! bounds are the widest of the gate's ends and middle, and a step's
//! advance is bounded by the speed over 1 − |κ||d| with Π's curvature
//! sampled every 5 m. An open gate proves nothing: the overtake
//! hypotheses are solved as before.

use roads::Direction;

use super::problem::Problem;
use super::stage::{S, V};
use crate::tvapf::Zone;

/// Fractions f of the lead's zone half-length where gates are tried.
const GATE_FRACTIONS: [f64; 9] = [-0.8, -0.6, -0.4, -0.2, 0.0, 0.2, 0.4, 0.6, 0.8];

/// A gate the zones close from step `from_step` to the horizon's end, and
/// that the ego cannot be ahead of at `from_step`: G_j = [c_j − g, c_j + g]
/// with c_j = s_c,L(j) + f·half_s,L(j).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Gate {
    pub(crate) lead: usize,
    /// f.
    pub(crate) fraction: f64,
    /// g [m].
    pub(crate) half_width_m: f64,
    pub(crate) from_step: usize,
}

impl Gate {
    /// c_j [m].
    pub(crate) fn centre_m(&self, pb: &Problem, j: usize) -> f64 {
        let z = &pb.tvapf.actors[self.lead].zones[j];
        z.s_c + self.fraction * z.half_s
    }
}

/// A closed gate around actor `lead`'s zone (the module's argument: then
/// no plan is past the lead at the horizon's end), if there is one.
pub(crate) fn closed_gate(pb: &Problem, lead: usize) -> Option<Gate> {
    let a = pb.tvapf.actors.get(lead)?;
    if a.direction != Direction::Same {
        return None;
    }
    let n = pb.steps();
    let reach = EgoReach::new(pb);
    // Half a step's advance, and a little: 2g + c_j − c_{j−1} must exceed
    // the most a step advances.
    let g = 0.5 * reach.max_advance_m + 0.05;
    GATE_FRACTIONS.iter().find_map(|&fraction| {
        let gate = Gate {
            lead,
            fraction,
            half_width_m: g,
            from_step: 0,
        };
        let centre = |j| gate.centre_m(pb, j);
        // A gate that moves back by more than the margin could be jumped.
        let unjumpable = |j: usize| 2.0 * g + centre(j) - centre(j - 1) > reach.max_advance_m;
        let open = |j: usize| !gate_closed(pb, j, centre(j) - g, centre(j) + g, &reach);
        let last_open = (1..=n).rev().find(|&j| open(j)).unwrap_or(0);
        let first = last_open + 1;
        if first > n {
            return None;
        }
        let behind_at_first = reach.hi[first] <= centre(first) + g
            || (first == 1 && pb.x0[S] < centre(0) - g && unjumpable(1));
        let within_zone = centre(n) + g <= a.zones[n].s_c + a.zones[n].half_s;
        (behind_at_first && within_zone && (first + 1..=n).all(unjumpable)).then_some(Gate {
            from_step: first,
            ..gate
        })
    })
}

/// How far ahead the ego can be: s_hi,j under Table 1's acceleration and
/// the hard speed bound, and the most one step can advance.
struct EgoReach {
    hi: Vec<f64>,
    max_advance_m: f64,
}

impl EgoReach {
    fn new(pb: &Problem) -> Self {
        let c = pb.config;
        let l = &pb.limits;
        let n = pb.steps();
        let tol = c.feasibility_tol;
        let v_top = l.speed_max_mps.max(pb.x0[V]) + tol;
        // ds/dt = ν cos ψ / (1 − κd) ≤ ν / (1 − |κ| |d|): on a curve the
        // reference point's arc length runs ahead of its speed.
        let span = v_top * c.dt_s * n as f64;
        let (mut kappa, mut d_abs) = (0.0f64, 0.0f64);
        // Sampled on the road only (step_road clamps to it): a hostile
        // speed made the span astronomically long, and the loop endless
        // (found by scenario_fuzz's what_is_accepted_runs).
        let from = pb.x0[S].clamp(0.0, pb.road.length());
        let to = (pb.x0[S] + span + 5.0).clamp(from, pb.road.length());
        let samples = ((to - from) / 5.0).floor() as usize;
        for k in 0..=samples {
            let r = pb.step_road(0, from + 5.0 * k as f64);
            kappa = kappa.max(r.curvature.abs());
            d_abs = d_abs.max(r.d_min.abs()).max(r.d_max.abs());
        }
        let stretch = 1.0 / (1.0 - kappa * d_abs).max(0.5);
        let mut hi = vec![pb.x0[S]; n + 1];
        let mut v = pb.x0[V];
        // Within a step the speed may rise above the bound that holds at
        // its end, by up to α_max·T_s.
        let rise = l.accel_max_mps2.max(0.0) * c.dt_s;
        for j in 1..=n {
            hi[j] = hi[j - 1] + (v + 0.5 * rise) * c.dt_s * stretch;
            v = (v + rise).min(v_top);
        }
        Self {
            hi,
            max_advance_m: (v_top + 0.5 * rise) * c.dt_s * stretch,
        }
    }
}

/// Whether every admissible point of the gate [s1, s2] at step j violates
/// some zone: the union of the lateral intervals the zones close over
/// the whole gate covers the road's hard bounds there.
fn gate_closed(pb: &Problem, j: usize, s1: f64, s2: f64, reach: &EgoReach) -> bool {
    let s2 = s2.min(reach.hi[j]);
    if s1 > s2 {
        return true;
    }
    let (mut d_min, mut d_max) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in [s1, 0.5 * (s1 + s2), s2] {
        let r = pb.step_road(j, s);
        d_min = d_min.min(r.d_min - pb.config.feasibility_tol);
        d_max = d_max.max(r.d_max + pb.config.feasibility_tol);
    }
    let tv = &pb.tvapf;
    let rho = tv.norm_threshold - pb.config.feasibility_tol;
    let mut closed: Vec<(f64, f64)> = tv
        .actors
        .iter()
        .filter_map(|a| closed_interval(&a.zones[j], s1, s2, rho, tv.c))
        .collect();
    closed.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Open intervals cover the closed [d_min, d_max] when each point
    // reached so far lies strictly inside the next one.
    let mut reached = d_min;
    for (lo, hi) in closed {
        if lo >= reached {
            return false;
        }
        reached = reached.max(hi);
        if reached > d_max {
            return true;
        }
    }
    false
}

/// The open interval of d that zone `z` forbids (h < ρ) at every s of
/// [s1, s2], if any.
///
/// Each of the two superellipses' half-widths is quasi-concave in s, so
/// the zone's narrowest over [s1, s2] is at an end.
fn closed_interval(z: &Zone, s1: f64, s2: f64, rho: f64, c: u32) -> Option<(f64, f64)> {
    let w = z
        .half_width_at(s1, rho, c)?
        .min(z.half_width_at(s2, rho, c)?);
    Some((z.d_o - w, z.d_o + w))
}

#[cfg(test)]
mod tests {
    use roads::{Direction, Road};

    use super::*;
    use crate::config::PlannerConfig;
    use crate::ltp::hypotheses::{initial_guesses, pass_target};
    use crate::ltp::qp::QpModel;
    use crate::ltp::{sqp, EgoInput, Ltp, SolveStatus};
    use crate::oracle_cases;
    use crate::tvapf::Actor;

    /// The oracle test's instances, and each with the oncoming phantom of
    /// a view 100–300 m long instead of its oncoming cars, on the paper's
    /// straight road and its curved twin.
    fn instances() -> Vec<(Road, EgoInput, Vec<Actor>)> {
        let mut out = Vec::new();
        for road in [Road::paper(), Road::paper_curved()] {
            for (k, case) in oracle_cases::generate(31, 96).into_iter().enumerate() {
                let range_m = 100.0 + 25.0 * (k % 9) as f64;
                let phantom = oracle_cases::with_phantom(&case, range_m);
                for c in std::iter::once(case).chain(phantom) {
                    out.push((road.clone(), c.ego_input(), c.actors));
                }
            }
        }
        out
    }

    /// Every hypothesis solved from every instance: where a gate is
    /// closed, no feasible plan is ahead of it from its first closed step
    /// on. Some gates
    /// close and, where none does, some plans pass the lead, so neither
    /// half of the check is empty.
    #[test]
    fn no_feasible_plan_gets_through_a_closed_gate() {
        let ltp = Ltp::new(PlannerConfig::default()).unwrap();
        let (mut closed, mut passes_through_open) = (0, 0);
        for (road, ego, actors) in instances() {
            let pb = ltp.problem(&road, &ego, &actors).unwrap();
            let Some(target) = pass_target(&pb) else {
                continue;
            };
            let gate = closed_gate(&pb, target.lead);
            closed += usize::from(gate.is_some());
            let mut qp = QpModel::for_problem(&pb);
            for (h, guess) in initial_guesses(&pb, None) {
                let r = sqp::solve(&pb, guess, &mut qp);
                if r.stats.status == SolveStatus::Infeasible {
                    continue;
                }
                let xi = &r.trajectory.xi;
                match gate {
                    Some(g) => {
                        for (j, x) in xi.iter().enumerate().skip(g.from_step) {
                            assert!(
                                x[S] < g.centre_m(&pb, j) + g.half_width_m,
                                "{h:?} through the gate {g:?} at step {j}: s = {:.2} m",
                                x[S]
                            );
                        }
                    }
                    None => {
                        let z = &pb.tvapf.actors[target.lead].zones;
                        let n = xi.len() - 1;
                        passes_through_open += usize::from(xi[n][S] > z[n].s_c + z[n].half_s);
                    }
                }
            }
        }
        assert!(
            closed >= 80 && passes_through_open >= 40,
            "closed {closed}, passes where open {passes_through_open}"
        );
    }

    /// Leaving out the overtakes of a closed gate changes no decision:
    /// on the same instances, the plan with and without the skip has the
    /// same maneuver and, within 1 %, the same cost.
    #[test]
    fn skipping_closed_passes_changes_no_decision() {
        let skip = PlannerConfig::default();
        let solve_all = PlannerConfig {
            skip_closed_passes: false,
            ..skip.clone()
        };
        let mut skipped = 0;
        for (road, ego, actors) in instances() {
            let plan =
                |c: &PlannerConfig| Ltp::new(c.clone()).unwrap().plan(&road, &ego, &actors, 0.0);
            let (fast, full) = (plan(&skip).unwrap(), plan(&solve_all).unwrap());
            skipped += usize::from(fast.pass_closed);
            assert_eq!(fast.status, full.status, "{actors:?}");
            assert_eq!(fast.maneuver, full.maneuver, "{actors:?}");
            assert!(
                fast.cost <= full.cost * 1.01 + 1e-6,
                "{} against {} ({actors:?})",
                fast.cost,
                full.cost
            );
        }
        assert!(
            skipped >= 80,
            "only {skipped} instances skipped their overtakes"
        );
    }

    /// With a closed gate and nothing else feasible (the ego too fast to
    /// stop behind the lead in its lane), the overtake guesses are solved
    /// after all before the planner falls back.
    #[test]
    fn closed_passes_are_solved_when_nothing_else_is_feasible() {
        let road = Road::paper();
        let ego = EgoInput::new([200.0, -2.0, 0.0, 12.5]);
        let case = oracle_cases::OracleCase {
            name: "close".into(),
            ego: [200.0, -2.0, 0.0, 12.5],
            actors: vec![Actor::new("L", 245.0, -2.0, 2.0, Direction::Same)],
        };
        let actors = oracle_cases::with_phantom(&case, 150.0).unwrap().actors;
        let plan = Ltp::new(PlannerConfig::default())
            .unwrap()
            .plan(&road, &ego, &actors, 0.0)
            .unwrap();
        assert!(plan.pass_closed);
        let solved: Vec<_> = plan.hypotheses.iter().map(|h| h.hypothesis).collect();
        assert!(
            solved.contains(&crate::ltp::Hypothesis::Overtake),
            "{solved:?}"
        );
        assert!(plan
            .hypotheses
            .iter()
            .all(|h| h.stats.status == SolveStatus::Infeasible));
    }

    /// The case scenario_fuzz found at random (a hostile speed bound in a
    /// scenario's vehicle limits): the ego's reach samples the road, not
    /// the astronomically long span the speed gives, so it ends at once,
    /// and the reach stays finite and ahead of the ego.
    #[test]
    fn a_hostile_speed_bound_ends_the_reach_at_the_road() {
        let ltp = Ltp::new(PlannerConfig::default()).unwrap();
        let road = Road::paper();
        let mut posed = 0;
        for speed_max_mps in [1e300, 1e16, f64::MAX] {
            let mut ego = EgoInput::new([100.0, -2.0, 0.0, 8.0]);
            ego.limits.speed_max_mps = speed_max_mps;
            let actors = [Actor::new("L", 140.0, -2.0, 3.0, Direction::Same)];
            let Ok(pb) = ltp.problem(&road, &ego, &actors) else {
                continue;
            };
            posed += 1;
            let reach = EgoReach::new(&pb);
            assert!(reach.hi.windows(2).all(|w| w[1] >= w[0]));
            assert_eq!(reach.hi[0], 100.0);
        }
        assert!(posed > 0, "no hostile bound was posed");
    }
}
