//! The exhaustive reference mode (the oracle of the fast planner): the
//! same FHOCP (Eqs. 13–17, the same zones, bounds, terminal set and cost)
//! solved from many more initial guesses — lane-change and return times on
//! a grid, speed levels, every lane next to the ego's own, passing each
//! same-direction actor ahead — each with generous SQP limits and no early
//! exit; the cheapest feasible solve wins. It is slow on purpose: it tells
//! whether the fast planner's few structured hypotheses missed a cheaper
//! feasible plan, and is never part of the fast path.

use std::time::Instant;

use serde::Serialize;

use super::hypotheses::{self, Back, Hypothesis, Script};
use super::problem::{Problem, Trajectory};
use super::stage::S;
use super::{label, solve_all, EgoInput, Ltp, Maneuver, Plan, PlanError};
use crate::tvapf::Actor;

/// How hard the oracle looks.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExhaustiveOptions {
    /// Times at which a scripted guess leaves the ego's lane [s].
    pub out_times_s: Vec<f64>,
    /// Speed caps as fractions of the reference speed.
    pub speed_fractions: Vec<f64>,
    /// Return times [s] for guesses with no actor to pass.
    pub back_times_s: Vec<f64>,
    /// How many of the same-direction actors ahead a guess may pass.
    pub max_passed: usize,
    /// SQP iteration limit of every solve.
    pub sqp_max_iter: usize,
    /// QPs in a row that may need their slacks before a solve is given up
    /// (the fast planner's `sqp_relaxed_streak`; 0: never).
    pub sqp_relaxed_streak: usize,
    /// Threads (default: every core).
    pub threads: usize,
}

impl Default for ExhaustiveOptions {
    fn default() -> Self {
        Self {
            out_times_s: vec![
                0.0, 1.0, 2.0, 3.0, 4.5, 6.0, 8.0, 10.0, 12.5, 15.0, 18.0, 22.0,
            ],
            speed_fractions: vec![1.0, 0.75, 0.5],
            back_times_s: vec![2.0, 5.0, 10.0, 20.0],
            max_passed: 2,
            sqp_max_iter: 60,
            sqp_relaxed_streak: 15,
            threads: std::thread::available_parallelism().map_or(2, |n| n.get()),
        }
    }
}

/// Where one of the oracle's guesses came from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Guess {
    /// One of the fast planner's hypotheses.
    Fast(Hypothesis),
    Script(Script),
}

/// One of the oracle's solves.
#[derive(Debug, Clone, Serialize)]
pub struct Candidate {
    pub guess: Guess,
    pub maneuver: Maneuver,
    #[serde(flatten)]
    pub stats: super::sqp::SolveStats,
}

/// The oracle's answer: the plan (its `hypotheses` are every solve, the
/// scripted ones as `scripted`), the winning guess and every candidate.
#[derive(Debug, Clone, Serialize)]
pub struct ExhaustivePlan {
    #[serde(flatten)]
    pub plan: Plan,
    pub winning_guess: Option<Guess>,
    pub candidates: Vec<Candidate>,
}

impl Ltp {
    /// Plans the instance the way [`Ltp::plan`] would pose it (the same
    /// committed actors, the previous plan as one guess), exhaustively,
    /// without changing the planner's memory.
    pub fn plan_exhaustive(
        &self,
        road: &roads::Road,
        ego: &EgoInput,
        actors: &[Actor],
        time_s: f64,
        options: &ExhaustiveOptions,
    ) -> Result<ExhaustivePlan, PlanError> {
        let start = Instant::now();
        let (actors, commit_events) = self.posed(time_s, actors);
        let mut pb = self.problem(road, ego, &actors)?;
        let mut config = self.config.clone();
        config.sqp_max_iter = options.sqp_max_iter.max(config.sqp_max_iter);
        config.sqp_relaxed_streak = options.sqp_relaxed_streak;
        pb.config = &config;
        let mut guesses: Vec<(Guess, Trajectory)> =
            hypotheses::initial_guesses(&pb, self.previous_plan(time_s))
                .into_iter()
                .map(|(h, t)| (Guess::Fast(h), t))
                .collect();
        // The fast planner leaves out a fresh keep-lane or overtake guess
        // when its previous plan stands in for it; the oracle solves both.
        if self.last_feasible.is_some() {
            let fresh: Vec<_> = hypotheses::initial_guesses(&pb, None)
                .into_iter()
                .map(|(h, t)| (Guess::Fast(h), t))
                .filter(|(g, _)| !guesses.iter().any(|(have, _)| have == g))
                .collect();
            guesses.extend(fresh);
        }
        guesses.extend(
            scripts(&pb, options)
                .into_iter()
                .map(|s| (Guess::Script(s), hypotheses::scripted_guess(&pb, s))),
        );
        let results = solve_all(&pb, guesses, options.threads, |_| false);
        let candidates: Vec<Candidate> = results
            .iter()
            .map(|(g, r)| Candidate {
                guess: *g,
                maneuver: label(&pb, &r.trajectory),
                stats: r.stats,
            })
            .collect();
        let winning_guess = results
            .iter()
            .filter(|(_, r)| r.stats.status != super::SolveStatus::Infeasible)
            .min_by(|a, b| a.1.stats.cost.total_cmp(&b.1.stats.cost))
            .map(|(g, _)| *g);
        let as_hypotheses = results
            .into_iter()
            .map(|(g, r)| match g {
                Guess::Fast(h) => (h, r),
                Guess::Script(_) => (Hypothesis::Scripted, r),
            })
            .collect();
        // The problem's own config again, so the plan reports the
        // planner's (the fallback reads its parameters from it).
        pb.config = &self.config;
        let mut plan = self.best_of(&pb, time_s, as_hypotheses);
        plan.actors = actors;
        plan.commit_events = commit_events;
        plan.time_s = start.elapsed().as_secs_f64();
        Ok(ExhaustivePlan {
            plan,
            winning_guess,
            candidates,
        })
    }
}

/// The grid of scripted guesses: for every lane next to the ego's own and
/// every leaving time, a return after passing each of the nearest
/// same-direction actors ahead (or, with none, at fixed times), at every
/// speed level; and staying home at every speed level.
pub fn scripts(pb: &Problem, options: &ExhaustiveOptions) -> Vec<Script> {
    let r0 = pb.step_road(0, pb.x0[S]);
    let cs = pb.road.cross_section(pb.x0[S]);
    let Some(home) = cs.lane_at(r0.d_home).copied() else {
        return Vec::new();
    };
    let neighbours: Vec<f64> = cs
        .driving_lanes()
        .filter(|l| {
            (l.d_right - home.d_left).abs() < 1e-6 || (l.d_left - home.d_right).abs() < 1e-6
        })
        .map(|l| l.centre())
        .collect();
    let ahead = hypotheses::ahead_in_lane(pb, &home);
    let mut backs: Vec<Back> = ahead
        .iter()
        .take(options.max_passed)
        .map(|&actor| Back::AfterPassing { actor })
        .collect();
    if backs.is_empty() {
        backs = options
            .back_times_s
            .iter()
            .map(|&t_s| Back::At { t_s })
            .collect();
    }
    let speeds: Vec<f64> = options
        .speed_fractions
        .iter()
        .map(|f| f * r0.v_ref)
        .collect();
    let mut out: Vec<Script> = speeds
        .iter()
        .map(|&speed_mps| Script {
            out_at_s: None,
            d_pass_m: home.centre(),
            back: Back::At { t_s: 0.0 },
            speed_mps,
        })
        .collect();
    for &d_pass_m in &neighbours {
        for &t_out in &options.out_times_s {
            for &back in &backs {
                if let Back::At { t_s } = back {
                    if t_s <= t_out {
                        continue;
                    }
                }
                for &speed_mps in &speeds {
                    out.push(Script {
                        out_at_s: Some(t_out),
                        d_pass_m,
                        back,
                        speed_mps,
                    });
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::PlannerConfig;
    use roads::{Direction, Road};

    #[test]
    fn the_oracle_is_never_worse_than_the_fast_planner() {
        // Its guesses include the fast planner's, solved with more room.
        let road = Road::paper();
        let ego = EgoInput::new([100.0, -2.0, 0.0, 10.0]);
        let actors = [
            Actor::new("L", 150.0, -2.0, 4.0, Direction::Same),
            Actor::new("O", 700.0, 2.0, 12.0, Direction::Opposite),
        ];
        let mut ltp = Ltp::new(PlannerConfig::default()).unwrap();
        let oracle = ltp
            .plan_exhaustive(&road, &ego, &actors, 0.0, &ExhaustiveOptions::default())
            .unwrap();
        let fast = ltp.plan(&road, &ego, &actors, 0.0).unwrap();
        assert!(oracle.plan.is_feasible(), "{:?}", oracle.plan.status);
        assert!(
            oracle.plan.cost <= fast.cost + 1e-9,
            "{} > {}",
            oracle.plan.cost,
            fast.cost
        );
        let pb = ltp.problem(&road, &ego, &actors).unwrap();
        let grid = scripts(&pb, &ExhaustiveOptions::default()).len();
        assert!(
            oracle.candidates.len() >= grid + 2,
            "{}",
            oracle.candidates.len()
        );
        assert!(oracle.winning_guess.is_some());
    }

    #[test]
    fn the_grid_passes_each_actor_ahead_through_each_neighbour_lane() {
        let road = Road::paper();
        let ltp = Ltp::new(PlannerConfig::default()).unwrap();
        let ego = EgoInput::new([100.0, -2.0, 0.0, 10.0]);
        let actors = [
            Actor::new("A", 150.0, -2.0, 4.0, Direction::Same),
            Actor::new("B", 200.0, -2.0, 4.0, Direction::Same),
            Actor::new("behind", 50.0, -2.0, 4.0, Direction::Same),
        ];
        let pb = ltp.problem(&road, &ego, &actors).unwrap();
        let o = ExhaustiveOptions::default();
        let grid = scripts(&pb, &o);
        let passing: Vec<_> = grid.iter().filter(|s| s.out_at_s.is_some()).collect();
        // One neighbour lane (the oncoming one, centre +2 m), two actors
        // ahead to pass.
        assert!(passing.iter().all(|s| (s.d_pass_m - 2.0).abs() < 1e-9));
        assert_eq!(
            passing.len(),
            o.out_times_s.len() * 2 * o.speed_fractions.len()
        );
        assert!(passing
            .iter()
            .all(|s| matches!(s.back, Back::AfterPassing { actor: 0 | 1 })));
        assert_eq!(grid.len() - passing.len(), o.speed_fractions.len());
    }
}
