//! The Local Trajectory Planner (Section 4): one FHOCP (Eqs. 13–15, with
//! the Safe-Stop terminal set of Eqs. 16–17) per instance, solved by SQP
//! over Clarabel from several structured hypotheses on parallel threads;
//! the cheapest feasible plan wins, and the decision (keep lane, follow,
//! overtake, return, stop) is read off the plan it produced.
//!
//! When no hypothesis is feasible the planner returns the verified
//! fallback of Section 4's recursive-feasibility argument: the rest of the
//! last feasible plan continued by the Safe-Stop braking manoeuvre.

mod constraints;
mod cost_terms;
pub mod exhaustive;
mod fallback;
pub mod hypotheses;
pub(crate) mod ipm;
mod lane_switch;
pub(crate) mod ocp_qp;
mod pass_gate;
pub mod problem;
pub mod qp;
pub(crate) mod qp_clarabel;
mod rescue;
pub mod sqp;
mod stage;

use std::sync::atomic::{AtomicUsize, Ordering as AtomicOrdering};
use std::time::Instant;

use roads::{Direction, Road};
use serde::Serialize;
use vehicles::KinematicLimits;

use crate::apf::{lane_centring_k_l, Comfort, StaticField};
use crate::committed::CommitEvent;
use crate::config::PlannerConfig;
use crate::tvapf::{Actor, EgoShape, Tvapf};
pub use fallback::{BrakingTier, CandidateCheck, FallbackReport};
pub use hypotheses::Hypothesis;
pub use problem::{Input, Problem, State, Trajectory};
pub use sqp::SolveStatus;
use stage::{D, S, V};

/// The decision a plan expresses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Maneuver {
    KeepLane,
    /// Stay in lane, slowed by an actor ahead (an overtake delayed).
    Follow,
    Overtake,
    /// Back from another lane into the ego's own.
    Return,
    Stop,
}

/// The status of an instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum PlanStatus {
    Converged,
    FeasibleNotConverged,
    /// No hypothesis was feasible and no fallback could be built.
    Infeasible,
    /// No hypothesis was feasible: the previous plan continued by the
    /// Safe-Stop braking manoeuvre (or an emergency stop on the first
    /// instance).
    Fallback,
}

/// One hypothesis's solve.
#[derive(Debug, Clone, Serialize)]
pub struct HypothesisReport {
    pub hypothesis: Hypothesis,
    #[serde(flatten)]
    pub stats: sqp::SolveStats,
}

/// The ego as the planner sees it at an instance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EgoInput {
    /// ξ = [s, d, ψ, ν].
    pub state: State,
    /// The input λ applied before this instance.
    pub last_input: Input,
    pub shape: EgoShape,
    pub limits: KinematicLimits,
    /// Its emergency deceleration (the fallback's hardest braking)
    /// [m/s², magnitude].
    pub emergency_decel_mps2: f64,
}

impl EgoInput {
    /// The ego at Frenet state ξ with no previous input, the shipped
    /// sedan's footprint and Table 1 limits.
    pub fn new(state: State) -> Self {
        Self {
            state,
            last_input: [0.0, 0.0],
            shape: EgoShape::default(),
            limits: KinematicLimits::paper(),
            emergency_decel_mps2: 6.0,
        }
    }
}

/// The LTP's output Ξ*, stamped with its instance's absolute time.
#[derive(Debug, Clone, Serialize)]
pub struct Plan {
    /// Absolute time of ξ_0 [s].
    pub t0_s: f64,
    pub dt_s: f64,
    /// Ξ*: N steps from a solve; a fallback runs until its standstill.
    #[serde(skip)]
    pub trajectory: Trajectory,
    pub status: PlanStatus,
    pub maneuver: Maneuver,
    pub winner: Option<Hypothesis>,
    pub cost: f64,
    pub max_violation: f64,
    /// SQP iterations of the winner.
    pub iterations: usize,
    /// Wall time of the whole instance [s].
    pub time_s: f64,
    pub hypotheses: Vec<HypothesisReport>,
    /// For a fallback: whether it keeps out of every TVAPF zone and on the
    /// road over this instance's horizon.
    pub fallback_verified: Option<bool>,
    /// For a fallback: which candidate was taken and every candidate's check.
    pub fallback: Option<FallbackReport>,
    /// The actors as planned against: within their committed bands.
    #[serde(skip)]
    pub actors: Vec<Actor>,
    /// What the instance found of the actors' commitments (new actors,
    /// actors outside their committed sets).
    pub commit_events: Vec<crate::committed::CommitEvent>,
    /// Whether no plan could get past the lead (`pass_gate.rs`), so the
    /// overtake hypotheses were left out.
    pub pass_closed: bool,
}

impl Plan {
    /// Whether a hypothesis's solve is the plan (not a fallback).
    pub fn is_feasible(&self) -> bool {
        matches!(
            self.status,
            PlanStatus::Converged | PlanStatus::FeasibleNotConverged
        )
    }
}

/// Why an instance could not even be posed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error("config: {0}")]
    Config(String),
    #[error("ego state is not finite: {0:?}")]
    NonFiniteEgo(State),
    #[error("actor \"{0}\" has a non-finite state")]
    NonFiniteActor(String),
    #[error("the ego at s = {s:.1} m lies outside the road [0, {length:.1}] m")]
    EgoOffRoad { s: f64, length: f64 },
}

/// The planner, with the memory of its last feasible plan and of the sets
/// it has planned against.
pub struct Ltp {
    pub config: PlannerConfig,
    last_feasible: Option<Plan>,
    /// The last plan when it was a fallback.
    last_fallback: Option<Plan>,
    commitments: crate::committed::Commitments,
}

impl Ltp {
    pub fn new(config: PlannerConfig) -> Result<Self, PlanError> {
        config.validate().map_err(PlanError::Config)?;
        Ok(Self {
            config,
            last_feasible: None,
            last_fallback: None,
            commitments: Default::default(),
        })
    }

    pub fn last_feasible(&self) -> Option<&Plan> {
        self.last_feasible.as_ref()
    }

    /// The sets planned against so far.
    pub fn commitments(&self) -> &crate::committed::Commitments {
        &self.commitments
    }

    /// `actors` observed at `t_s` within their committed bands, and what
    /// is new or outside its commitment (without planning).
    pub fn committed(
        &self,
        t_s: f64,
        actors: &[Actor],
    ) -> (Vec<Actor>, Vec<crate::committed::CommitEvent>) {
        let mut actors = actors.to_vec();
        let events = self.commitments.apply(t_s, &mut actors);
        (actors, events)
    }

    /// Builds the FHOCP of one instance.
    pub fn problem<'a>(
        &'a self,
        road: &'a Road,
        ego: &EgoInput,
        actors: &[Actor],
    ) -> Result<Problem<'a>, PlanError> {
        let c = &self.config;
        if !ego
            .state
            .iter()
            .chain(&ego.last_input)
            .all(|v| v.is_finite())
        {
            return Err(PlanError::NonFiniteEgo(ego.state));
        }
        if !(0.0..=road.length()).contains(&ego.state[S]) {
            return Err(PlanError::EgoOffRoad {
                s: ego.state[S],
                length: road.length(),
            });
        }
        for a in actors {
            if ![a.s, a.d, a.speed_mps, a.length_m, a.width_m]
                .iter()
                .all(|v| v.is_finite())
            {
                return Err(PlanError::NonFiniteActor(a.id.clone()));
            }
        }
        let mut tvapf = Tvapf::new(actors, &ego.shape, c, road);
        tvapf.hold_behind((ego.state[S], ego.state[D]), c.sigma_s_m);
        let cs = road.cross_section(ego.state[S]);
        let home = cs
            .rightmost_lane(Direction::Same, |_| true)
            .copied()
            .ok_or(PlanError::EgoOffRoad {
                s: ego.state[S],
                length: road.length(),
            })?;
        let edges = cs.edges_near(home.centre()).unwrap_or(roads::RoadEdges {
            d_right: home.d_right,
            d_left: home.d_left,
        });
        let k_l = c
            .k_l
            .or_else(|| {
                lane_centring_k_l(c.k_b, c.eta, c.keep_right_steepness_per_m, &edges, &home)
            })
            .unwrap_or(0.0);
        let l = ego.limits;
        Ok(Problem {
            road,
            config: c,
            limits: l,
            ego: ego.shape,
            x0: ego.state,
            u_prev: [admissible_prev_accel(ego, c.dt_s), ego.last_input[1]],
            emergency_decel_mps2: ego.emergency_decel_mps2,
            actors: actors.to_vec(),
            drivable_end_m: road.drivable_end_m(),
            tvapf,
            field: StaticField {
                k_b: c.k_b,
                k_l,
                eta: c.eta,
                beta_per_m: c.keep_right_steepness_per_m,
                half_lane_m: 0.5 * home.width(),
            },
            comfort: Comfort {
                w_lateral: c.comfort_lateral,
                w_yaw_rate: c.comfort_yaw_rate,
                yaw_rate_max: l.yaw_rate_max_rps,
                w_accel: c.comfort_accel,
                w_jerk: c.comfort_jerk,
                w_yaw_accel: c.comfort_yaw_accel,
                a_lat_max: c.lateral_accel_max_mps2,
                a_max: l.accel_max_mps2,
                jerk_step: l.jerk_max_mps3 * c.dt_s,
                yaw_accel_step: c.yaw_accel_max_rps2 * c.dt_s,
            },
        })
    }

    /// Plans one instance at absolute time `time_s`.
    pub fn plan(
        &mut self,
        road: &Road,
        ego: &EgoInput,
        actors: &[Actor],
        time_s: f64,
    ) -> Result<Plan, PlanError> {
        let start = Instant::now();
        let (actors, commit_events) = self.posed(time_s, actors);
        // Declared before the problem, which borrows it in a rescue.
        let rescue_config;
        let mut pb = self.problem(road, ego, &actors)?;
        let (mut results, pass_closed) = self.solve_hypotheses(&pb, time_s);
        if self.config.rescue && all_infeasible(&results) {
            rescue_config = rescue::config(&self.config);
            pb.config = &rescue_config;
            let rescued = rescue::solve(&pb, &results);
            results.extend(rescued);
            // The fallback reads the planner's own parameters.
            pb.config = &self.config;
        }
        let mut plan = self.best_of(&pb, time_s, results);
        plan.pass_closed = pass_closed;
        if self.config.commit_sets {
            self.commitments.commit(time_s, self.config.dt_s, &pb.tvapf);
        }
        plan.actors = actors;
        plan.commit_events = commit_events;
        plan.time_s = start.elapsed().as_secs_f64();
        if plan.is_feasible() {
            self.last_feasible = Some(plan.clone());
            self.last_fallback = None;
        } else {
            self.last_fallback = Some(plan.clone());
        }
        Ok(plan)
    }

    /// Every hypothesis of the instance solved, and whether the pass was
    /// closed. Overtakes that no plan can complete (`pass_gate.rs`) are
    /// solved only if nothing else is feasible: from their guesses the SQP
    /// may still find a plan that stays behind the lead.
    fn solve_hypotheses(
        &self,
        pb: &Problem,
        time_s: f64,
    ) -> (Vec<(Hypothesis, sqp::SolveResult)>, bool) {
        let (guesses, overtake_covered) = hypotheses::stay_guesses(pb, self.previous_plan(time_s));
        let target = hypotheses::pass_target(pb).filter(|_| !overtake_covered);
        let pass_closed = self.config.skip_closed_passes
            && target.is_some_and(|t| pass_gate::closed_gate(pb, t.lead).is_some());
        let passes = || target.map_or(Vec::new(), |t| hypotheses::pass_guesses(pb, t));
        let heavy = Hypothesis::passes;
        let threads = self.config.threads;
        if !pass_closed {
            return (
                solve_all(pb, [guesses, passes()].concat(), threads, heavy),
                false,
            );
        }
        let mut results = solve_all(pb, guesses, threads, heavy);
        if all_infeasible(&results) {
            results.extend(solve_all(pb, passes(), threads, heavy));
        }
        (results, true)
    }

    /// The actors as this instance poses them: within their committed
    /// bands (committed.rs) when sets are committed, and what that found.
    fn posed(&self, time_s: f64, actors: &[Actor]) -> (Vec<Actor>, Vec<CommitEvent>) {
        if self.config.commit_sets {
            self.committed(time_s, actors)
        } else {
            (actors.to_vec(), Vec::new())
        }
    }

    /// The last feasible plan from `time_s` on, and the maneuver it
    /// expressed.
    fn previous_plan(&self, time_s: f64) -> Option<(hypotheses::Shifted<'_>, Maneuver)> {
        self.last_feasible.as_ref().map(|p| {
            let k = ((time_s - p.t0_s) / self.config.dt_s).round().max(0.0) as usize;
            (
                hypotheses::Shifted {
                    inputs: p.trajectory.lam.get(k..).unwrap_or(&[]),
                    states: p.trajectory.xi.get(k..).unwrap_or(&[]),
                },
                p.maneuver,
            )
        })
    }

    /// The cheapest feasible solve as the instance's plan, or the fallback
    /// when none is feasible.
    fn best_of(
        &self,
        pb: &Problem,
        time_s: f64,
        results: Vec<(Hypothesis, sqp::SolveResult)>,
    ) -> Plan {
        let reports: Vec<HypothesisReport> = results
            .iter()
            .map(|(h, r)| HypothesisReport {
                hypothesis: *h,
                stats: r.stats,
            })
            .collect();
        let best = results
            .iter()
            .filter(|(_, r)| r.stats.status != SolveStatus::Infeasible)
            .min_by(|a, b| a.1.stats.cost.total_cmp(&b.1.stats.cost));
        let Some((h, r)) = best else {
            return self.fallback(pb, time_s, reports);
        };
        Plan {
            t0_s: time_s,
            dt_s: pb.config.dt_s,
            maneuver: label(pb, &r.trajectory),
            trajectory: r.trajectory.clone(),
            status: if r.stats.status == SolveStatus::Converged {
                PlanStatus::Converged
            } else {
                PlanStatus::FeasibleNotConverged
            },
            winner: Some(*h),
            cost: r.stats.cost,
            max_violation: r.stats.max_violation,
            iterations: r.stats.iterations,
            time_s: 0.0,
            hypotheses: reports,
            fallback_verified: None,
            fallback: None,
            actors: Vec::new(),
            commit_events: Vec::new(),
            pass_closed: false,
        }
    }

    /// The recursive-feasibility fallback (`fallback.rs`): braking
    /// manoeuvres checked against every actor over their whole duration.
    fn fallback(&self, pb: &Problem, time_s: f64, reports: Vec<HypothesisReport>) -> Plan {
        let c = &self.config;
        let (trajectory, report) = fallback::fallback(
            pb,
            self.last_feasible.as_ref(),
            self.last_fallback.as_ref(),
            time_s,
        );
        let n = c.steps.min(trajectory.lam.len());
        let head = Trajectory {
            xi: trajectory.xi[..=n].to_vec(),
            lam: trajectory.lam[..n].to_vec(),
        };
        let worst = report
            .candidates
            .iter()
            .find(|k| k.name == report.chosen)
            .map_or(0.0, |k| (-k.min_clearance_m).max(0.0));
        Plan {
            t0_s: time_s,
            dt_s: c.dt_s,
            maneuver: Maneuver::Stop,
            cost: pb.cost(&head, &pb.road_data(&head)),
            trajectory,
            status: PlanStatus::Fallback,
            winner: None,
            max_violation: worst,
            iterations: 0,
            time_s: 0.0,
            hypotheses: reports,
            fallback_verified: Some(report.verified),
            fallback: Some(report),
            actors: Vec::new(),
            commit_events: Vec::new(),
            pass_closed: false,
        }
    }
}

/// Solves every guess on up to `threads` threads, the caller's among
/// them: each thread takes the next unsolved guess when it is done, the
/// guesses `heavy` picks (the slowest solves, usually) handed out first,
/// so that a long solve does not start last. With two overtakes and a
/// keep-lane on two threads, the fixed split of before gave one thread
/// both of the others' work behind the paper's van (slow_lead's overtaking
/// instances, 12–15 ms). Every solve starts cold, so which thread solves a
/// guess does not change its result.
fn solve_all<G: Copy + Send + Sync>(
    pb: &Problem,
    guesses: Vec<(G, Trajectory)>,
    threads: usize,
    heavy: impl Fn(&G) -> bool,
) -> Vec<(G, sqp::SolveResult)> {
    let pairs = qp::relevant_pairs(pb);
    let solver = pb.config.qp_solver;
    let n = pb.steps();
    let mut order: Vec<usize> = (0..guesses.len()).collect();
    order.sort_by_key(|&k| !heavy(&guesses[k].0));
    let next = AtomicUsize::new(0);
    let work = |pairs| {
        let mut qp = qp::QpModel::new(n, pairs, solver);
        let mut solved = Vec::new();
        while let Some(&k) = order.get(next.fetch_add(1, AtomicOrdering::Relaxed)) {
            let r = sqp::solve(pb, guesses[k].1.clone(), &mut qp);
            solved.push((k, lane_switch::polish(pb, r, &mut qp)));
        }
        solved
    };
    let threads = threads.clamp(1, guesses.len().max(1));
    let mut out = std::thread::scope(|scope| {
        let helpers: Vec<_> = (1..threads)
            .map(|_| {
                let pairs = pairs.clone();
                scope.spawn(|| work(pairs))
            })
            .collect();
        let mut out = work(pairs);
        for h in helpers {
            out.extend(h.join().expect("solver thread"));
        }
        out
    });
    out.sort_by_key(|(k, _)| *k);
    out.into_iter().map(|(k, r)| (guesses[k].0, r)).collect()
}

/// Whether no solve of `results` is feasible (the instance would fall
/// back).
fn all_infeasible(results: &[(Hypothesis, sqp::SolveResult)]) -> bool {
    results
        .iter()
        .all(|(_, r)| r.stats.status == SolveStatus::Infeasible)
}

/// Reads the decision off a plan.
pub fn label(pb: &Problem, t: &Trajectory) -> Maneuver {
    let n = pb.steps();
    let r0 = pb.step_road(0, pb.x0[S]);
    let cs = pb.road.cross_section(pb.x0[S]);
    let half_lane = cs.lane_at(r0.d_home).map_or(2.0, |l| 0.5 * l.width());
    let out_of_home =
        |j: usize| (t.xi[j][D] - pb.step_road(j, t.xi[j][S]).d_home).abs() > half_lane;
    let left_home = (1..=n).any(out_of_home);
    if t.xi[n][V] < 0.5 && pb.x0[V] > 0.5 {
        return Maneuver::Stop;
    }
    let passes = pb.tvapf.actors.iter().any(|a| {
        a.direction == Direction::Same
            && a.reach.centre(0) > pb.x0[S]
            && (1..=n).any(|j| t.xi[j][S] > a.reach.centre(j) && out_of_home(j))
    });
    if left_home && passes {
        return Maneuver::Overtake;
    }
    if out_of_home(0) && !out_of_home(n) {
        return Maneuver::Return;
    }
    let slowed = (1..=n).any(|j| {
        let r = pb.step_road(j, t.xi[j][S]);
        t.xi[j][V] < r.v_ref - 0.5
    });
    let lead_ahead = pb.tvapf.actors.iter().any(|a| {
        a.direction == Direction::Same
            && a.reach.centre(0) > pb.x0[S]
            && (a.zones[0].d_o - r0.d_home).abs() < half_lane
    });
    if slowed && lead_ahead {
        Maneuver::Follow
    } else {
        Maneuver::KeepLane
    }
}

/// The acceleration the first stage's jerk row counts from [m/s²]: the
/// one applied before the instance, made admissible. Measured from the
/// applied one, the jerk row would contradict the first stage's other
/// hard rows, and every QP of the instance would be infeasible (each
/// costing the Riccati method's iteration limit and Clarabel's): after
/// emergency braking (beyond Table 1's deceleration), and at a standstill
/// reached braking (a ≤ −ν/T_s would reverse the car). So it is clamped to
/// Table 1's bounds, then to what keeps ν ≥ 0 over the first step: the
/// plan eases the brake at once, as a car that has stopped does.
fn admissible_prev_accel(ego: &EgoInput, dt_s: f64) -> f64 {
    let l = &ego.limits;
    ego.last_input[0]
        .clamp(l.accel_min_mps2, l.accel_max_mps2)
        .max(-ego.state[V].max(0.0) / dt_s)
        .min(l.accel_max_mps2)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Which thread solves which guess does not change the plan: each
    /// solve starts cold. Behind the paper's van with and without the
    /// oncoming car and the phantom (two to three guesses, the overtakes
    /// handed out first), one thread and two give the same plan, bit for
    /// bit, and the same report for every hypothesis.
    #[test]
    fn the_plan_does_not_depend_on_the_solver_threads() {
        for name in [
            "paper_lead_only.json",
            "paper_lead_and_oncoming.json",
            "paper_phantom.json",
        ] {
            let l = ocp_qp::fixtures::load(name);
            let plan = |threads| {
                let config = PlannerConfig {
                    threads,
                    ..l.config.clone()
                };
                let mut ltp = Ltp::new(config).unwrap();
                ltp.plan(&l.road, &l.ego, &l.actors, l.time_s).unwrap()
            };
            let (one, two) = (plan(1), plan(2));
            assert!(one.hypotheses.len() >= 2, "{name}");
            assert_eq!(one.winner, two.winner, "{name}");
            assert_eq!(one.cost.to_bits(), two.cost.to_bits(), "{name}");
            assert_eq!(one.trajectory.xi, two.trajectory.xi, "{name}");
            for (a, b) in one.hypotheses.iter().zip(&two.hypotheses) {
                assert_eq!(a.hypothesis, b.hypothesis, "{name}");
                assert_eq!(a.stats.cost.to_bits(), b.stats.cost.to_bits(), "{name}");
                assert_eq!(a.stats.qp_iterations, b.stats.qp_iterations, "{name}");
            }
        }
    }

    #[test]
    fn fallback_continues_the_last_feasible_plan_to_a_stop() {
        let road = Road::paper();
        let mut ltp = Ltp::new(PlannerConfig::default()).unwrap();
        let ego = |s: f64| EgoInput::new([s, -2.0, 0.0, 12.0]);
        let first = ltp.plan(&road, &ego(100.0), &[], 0.0).unwrap();
        assert_eq!(first.status, PlanStatus::Converged);
        let pb = ltp.problem(&road, &ego(106.0), &[]).unwrap();
        let plan = ltp.fallback(&pb, 0.5, Vec::new());
        assert_eq!(plan.status, PlanStatus::Fallback);
        assert_eq!(plan.fallback_verified, Some(true));
        // The old plan's inputs from t = 0.5 s on, driven from where the
        // ego is (where the plan expected it), then braking to a
        // standstill after its horizon.
        assert_eq!(plan.trajectory.xi[0], pb.x0);
        assert_eq!(plan.trajectory.lam[..69], first.trajectory.lam[1..]);
        for (x, y) in plan.trajectory.xi[..70]
            .iter()
            .zip(&first.trajectory.xi[1..])
        {
            assert!((x[S] - y[S]).abs() < 0.05 && (x[D] - y[D]).abs() < 0.05);
        }
        let last = plan.trajectory.xi.last().unwrap();
        assert!(last[V] < 1e-9 && plan.trajectory.xi.len() > 71);
        for u in &plan.trajectory.lam[69..] {
            assert!(u[0] >= ltp.config.stop_decel_mps2 - 1e-12 && u[0] <= 0.0);
        }
    }

    /// Found by `sweeps/oncoming_grid_ranges.toml` (phantoms off, 200 m,
    /// case c0101): 12 s into a fallback the ego was 48 m behind where its
    /// last feasible plan would have been; the rest of that plan, checked
    /// where the plan was, was verified clear of the lead it was closing
    /// on, and the controller chased it into the lead. And with instances
    /// 0.2 s apart, the rest of a fallback from one instance to the next
    /// was the same trajectory stamped 0.2 s later. Every candidate starts
    /// where the ego is, and a fallback kept advances.
    #[test]
    fn fallback_candidates_start_where_the_ego_is() {
        let road = Road::paper();
        let mut ltp = Ltp::new(PlannerConfig::default()).unwrap();
        let first = ltp
            .plan(&road, &EgoInput::new([100.0, -2.0, 0.0, 12.0]), &[], 0.0)
            .unwrap();
        assert_eq!(first.status, PlanStatus::Converged);
        // 10 s on, far behind the plan (which is at 220 m), 15 m behind a
        // lead at 6 m/s.
        let lead = Actor::new("L", 180.0, -2.0, 6.0, Direction::Same);
        let ego = EgoInput::new([165.0, -2.0, 0.0, 8.0]);
        let pb = ltp
            .problem(&road, &ego, std::slice::from_ref(&lead))
            .unwrap();
        let plan = ltp.fallback(&pb, 10.0, Vec::new());
        assert_eq!(plan.trajectory.xi[0], pb.x0);
        let report = plan.fallback.as_ref().unwrap();
        let cont = report
            .candidates
            .iter()
            .find(|k| k.name == "continue_comfort")
            .unwrap();
        // The plan's 12 m/s driven from 15 m behind a 6 m/s lead.
        assert!(!cont.verified, "{report:?}");
        assert_ne!(report.chosen, "continue_comfort");
        // The next instance, 0.2 s on, keeps that fallback from the state
        // it led to, not from where it began.
        let kept = ltp.fallback(&pb, 10.0, Vec::new());
        ltp.last_fallback = Some(kept.clone());
        let x1 = [165.0 + 0.2 * 8.0, -2.0, 0.0, 7.9];
        let pb = ltp
            .problem(&road, &EgoInput::new(x1), std::slice::from_ref(&lead))
            .unwrap();
        let next = ltp.fallback(&pb, 10.2, Vec::new());
        assert_eq!(next.fallback.as_ref().unwrap().chosen, "keep");
        assert_eq!(next.trajectory.xi[0], x1);
        assert!(next.trajectory.xi[1][S] > kept.trajectory.xi[1][S]);
    }

    /// Found in `oncoming_grid_ranges` (phantoms off, c0101): after an
    /// emergency stop, and once stopped, every instance fell back (each
    /// QP infeasible, 150–250 ms an instance), so the fallback went on.
    /// From any applied acceleration the LTP plans.
    #[test]
    fn the_ltp_plans_after_emergency_braking_and_from_a_standstill() {
        let road = Road::paper();
        let lead = Actor::new("L", 160.0, -2.0, 6.0, Direction::Same);
        for (v, a) in [
            (8.0, -4.0),
            (3.0, -1.7),
            (0.2, -0.9),
            (0.0, -0.9),
            (0.0, -6.0),
        ] {
            let mut ltp = Ltp::new(PlannerConfig::default()).unwrap();
            let mut ego = EgoInput::new([120.0, -2.0, 0.0, v]);
            ego.last_input = [a, 0.0];
            let plan = ltp
                .plan(&road, &ego, std::slice::from_ref(&lead), 0.0)
                .unwrap();
            assert_ne!(plan.status, PlanStatus::Fallback, "v {v}, a {a}: {plan:?}");
            let qp_fallbacks: u32 = plan.hypotheses.iter().map(|h| h.stats.qp_fallbacks).sum();
            assert_eq!(qp_fallbacks, 0, "v {v}, a {a}");
        }
    }

    #[test]
    fn a_fallback_mid_lane_change_brakes_back_into_the_own_lane() {
        // Half into the oncoming lane, heading left, an oncoming car close:
        // no plan is verified; stopping back in the own lane is less unsafe
        // than stopping where the ego is.
        let oncoming = Actor::new("O", 260.0, 2.0, 12.0, Direction::Opposite);
        let plan = fallback_on_the_paper_road([200.0, -0.3, 0.08, 10.0], oncoming);
        assert_eq!(plan.status, PlanStatus::Fallback);
        let last = plan.trajectory.xi.last().unwrap();
        assert!(last[V] < 1e-9, "stopped");
        assert!((last[D] + 2.0).abs() < 0.6, "stopped at d = {}", last[D]);
        let report = plan.fallback.as_ref().unwrap();
        assert!(report.chosen.starts_with("home"), "{}", report.chosen);
        let clearance = |name: &str| {
            report
                .candidates
                .iter()
                .find(|k| k.name == name)
                .unwrap()
                .min_clearance_m
        };
        assert!(clearance(&report.chosen) > clearance("stay_comfort"));
    }

    #[test]
    fn a_fallback_does_not_brake_hard_in_front_of_a_follower() {
        // A car 25 m behind at the ego's speed: an emergency stop would be
        // rear-ended by it braking at its limit (0.9 m/s²), and so would a
        // comfort stop; both are checked and the verdict says so.
        let behind = Actor::new("F", 275.0, -2.0, 10.0, Direction::Same);
        let plan = fallback_on_the_paper_road([300.0, -2.0, 0.0, 10.0], behind);
        let report = plan.fallback.as_ref().unwrap();
        let check = |name: &str| {
            report
                .candidates
                .iter()
                .find(|k| k.name == name)
                .unwrap()
                .clone()
        };
        // Comfort braking keeps well ahead of the follower's braking; the
        // emergency stop does not.
        assert!(check("stay_comfort").verified, "{report:?}");
        assert!(!check("stay_emergency").verified, "{report:?}");
        assert!(!report.emergency);
        // Far behind, the emergency stop is safe too.
        let far = Actor::new("F", 150.0, -2.0, 10.0, Direction::Same);
        let plan = fallback_on_the_paper_road([300.0, -2.0, 0.0, 10.0], far);
        let report = plan.fallback.as_ref().unwrap();
        assert!(report.candidates.iter().all(|k| k.verified), "{report:?}");
    }

    /// A stopped car 40 m ahead of an ego at 10 m/s: Table 1's −0.9 m/s²
    /// needs 56 m, the Safe-Stop set's −4 m/s² (Eq. 16) about 15 m, so the
    /// fallback brakes at −4, not at the emergency −6 m/s² that is
    /// verified too.
    #[test]
    fn a_fallback_brakes_at_the_safe_stop_deceleration_before_the_emergency_one() {
        let stopped = Actor::new("S", 345.0, -2.0, 0.0, Direction::Same);
        let plan = fallback_on_the_paper_road([300.0, -2.0, 0.0, 10.0], stopped);
        let report = plan.fallback.as_ref().unwrap();
        let verified = |tag: &str| {
            report
                .candidates
                .iter()
                .any(|k| k.name.ends_with(tag) && k.verified)
        };
        assert!(!verified("_comfort"), "{report:?}");
        assert!(verified("_emergency"), "{report:?}");
        assert!(report.verified, "{report:?}");
        assert_eq!(report.braking, BrakingTier::SafeStop, "{report:?}");
        assert!(!report.emergency);
        let peak = plan
            .trajectory
            .lam
            .iter()
            .map(|u| -u[0])
            .fold(0.0, f64::max);
        assert!((peak - 4.0).abs() < 1e-9, "peak deceleration {peak}");
    }

    /// Stopped with a stopped car's zone over it, no candidate is verified
    /// and every one is the same standstill: the fallback is the gentlest,
    /// not an emergency stop from rest.
    #[test]
    fn an_unverified_fallback_at_a_standstill_is_no_emergency() {
        let stopped = Actor::new("S", 306.0, -2.0, 0.0, Direction::Same);
        let plan = fallback_on_the_paper_road([300.0, -2.0, 0.0, 0.0], stopped);
        let report = plan.fallback.as_ref().unwrap();
        assert!(!report.verified, "{report:?}");
        let least = |k: &CandidateCheck| k.min_clearance_m;
        assert!(report
            .candidates
            .iter()
            .all(|k| least(k) == least(&report.candidates[0])));
        assert_eq!(report.braking, BrakingTier::Comfort, "{report:?}");
        assert!(!report.emergency);
    }

    /// The fallback of an ego at ξ = [s, d, ψ, ν] on the paper's road with
    /// one actor, with the default configuration.
    /// Found by `sweeps/out_of_bounds.toml`, case c0093: stopped behind a
    /// lead that braked beyond its bounds, turned 0.23 rad to the left,
    /// the ego's fallbacks steered home by turning its heading at a
    /// standstill (ψ̇ = ω in the LTP's model, at any speed), 70 steps of
    /// them. The controller, which can turn only as it rolls, drove off
    /// to follow, accelerated to 5 m/s in a fallback that braked, and left
    /// the road 1.4 m at 59 s. Every step of a fallback now turns at most
    /// as the steering limit allows over the distance it rolls.
    #[test]
    fn a_stopped_fallback_does_not_turn_in_place() {
        let (l, ltp, plan) = planned("stopped_turned_in_a_fallback.json");
        assert_eq!(plan.status, PlanStatus::Fallback);
        let t = &plan.trajectory;
        assert!(t.xi[0][V] < 1e-9 && t.xi[0][stage::PSI] > 0.2);
        let pb = ltp.problem(&l.road, &l.ego, &l.actors).unwrap();
        let kappa = pb.ego.curvature_max_per_m(&pb.limits);
        for (k, (u, x)) in t.lam.iter().zip(&t.xi).enumerate() {
            let rolled = 0.5 * (x[V] + t.xi[k + 1][V]);
            // The vehicle's yaw rate: ω is the heading's rate against Π.
            let yaw = u[1] + pb.path_turn_rps(*x);
            assert!(
                yaw.abs() <= kappa * rolled + 1e-12,
                "step {k}: yaw rate {yaw} at {rolled} m/s"
            );
        }
    }

    /// Found by `sweeps/close_behind_lead.toml`, c0075 at 20 s: the ego's
    /// emergency stop behind the adversarial lead left it 2.43 m behind the
    /// stopped lead's bumper: 0.57 m inside the rear of its zone's
    /// rectangle, which reaches σ_s = 3 m behind the bumper. It cannot
    /// back out and the lead's rear stays, so every instance fell back,
    /// unverified, 200 of them until the run ended. With the zone held
    /// where the ego stands (`Tvapf::hold_behind`) it waits on a plan that
    /// gets no nearer.
    #[test]
    fn stopped_inside_a_stopped_lead_s_rear_margin_the_ego_waits_on_a_plan() {
        let (l, ltp, plan) = planned("stopped_inside_the_rear_margin_of_a_stopped_lead.json");
        let pb = ltp.problem(&l.road, &l.ego, &l.actors).unwrap();
        let hold = pb.tvapf.actors[0].shape.rear_hold_m;
        assert!(hold > 0.57 && hold < 2.0, "{hold}");
        assert!(plan.is_feasible(), "{:?}", plan.status);
        assert_eq!(plan.maneuver, Maneuver::Follow);
        let s0 = l.ego.state[S];
        for x in &plan.trajectory.xi {
            assert!(x[S] < s0 + 0.01, "{} from {s0}", x[S]);
        }
        // Nor does it turn in place while it waits.
        assert_turns_as_it_rolls(&pb, &plan.trajectory);
    }

    /// Found by sweeps/stopped_close_behind.toml, c0025 at 7.4 s: the lead
    /// drives off (2.1 m/s, 9.3 m ahead), the ego still stands where its
    /// stop behind it ended, and its overtake turned the heading in place
    /// at the full yaw rate, 0.27 rad in 3.5 s at 0 m/s, before it rolled.
    /// The FHOCP bounds |ω + κν| by the steering's curvature times ν
    /// (`constraints::input_bounds`): the plan rolls off as it turns.
    #[test]
    fn a_plan_from_a_standstill_turns_only_as_it_rolls() {
        let (l, ltp, plan) = planned("pull_out_from_a_standstill.json");
        assert_eq!(plan.maneuver, Maneuver::Overtake);
        let pb = ltp.problem(&l.road, &l.ego, &l.actors).unwrap();
        assert!(pb.x0[V] < 0.01);
        assert_turns_as_it_rolls(&pb, &plan.trajectory);
    }

    /// Every step's yaw rate ω + κν within the steering's curvature times
    /// the step's speed (to the feasibility tolerance).
    fn assert_turns_as_it_rolls(pb: &Problem, t: &Trajectory) {
        let kappa_max = pb.ego.curvature_max_per_m(&pb.limits);
        for (k, (u, x)) in t.lam.iter().zip(&t.xi).enumerate() {
            let yaw = u[1] + pb.path_turn_rps(*x);
            let bound = kappa_max * x[V] + pb.config.feasibility_tol;
            assert!(
                yaw.abs() <= bound,
                "step {k}: yaw rate {yaw} at {} m/s",
                x[V]
            );
        }
    }

    /// A shipped instance, its planner and the plan of its instance, from a
    /// fresh planner.
    fn planned(name: &str) -> (crate::instance::Loaded, Ltp, Plan) {
        let l = ocp_qp::fixtures::load(name);
        let mut ltp = Ltp::new(l.config.clone()).unwrap();
        let plan = ltp.plan(&l.road, &l.ego, &l.actors, l.time_s).unwrap();
        (l, ltp, plan)
    }

    fn fallback_on_the_paper_road(xi: [f64; 4], actor: Actor) -> Plan {
        let road = Road::paper();
        let ltp = Ltp::new(PlannerConfig::default()).unwrap();
        let pb = ltp.problem(&road, &EgoInput::new(xi), &[actor]).unwrap();
        ltp.fallback(&pb, 0.0, Vec::new())
    }
}
