//! The ego's stack below perception (the paper's Fig. 2): the LTP on its
//! [`schedule`], the trajectory resampling and sync of its plans
//! ([`planner::resample::ReferenceTrack`]), and the NMPC that tracks them
//! and commands the plant.

pub mod schedule;

use std::collections::BTreeSet;

use planner::committed::CommitEvent;
use planner::ltp::{EgoInput, Ltp, Plan, PlanStatus, Problem};
use planner::nmpc::{Nmpc, NmpcConfig, NmpcOutput};
use planner::phantoms::EgoReach;
use planner::resample::{frenet_at, ReferenceTrack};
use planner::tvapf::{Actor, EgoShape};
use planner::PlannerConfig;
use plant::{Command, VehicleState};
use roads::Road;
use vehicles::VehicleSpec;

use crate::error::{Error, Result};
use crate::perception::VisibleLane;
use crate::world::VehicleView;
pub use schedule::{Schedule, Trigger, TriggerCounts};

/// One LTP instance: the plan and the problem it solved.
pub struct Instance<'a> {
    pub t_s: f64,
    pub plan: Plan,
    pub problem: Problem<'a>,
    /// Ego state at the instance: [s, d, ψ, ν] of the rear axle.
    pub ego: [f64; 4],
    /// The visible region the phantoms of `plan.actors` stand at.
    pub visible: Vec<VisibleLane>,
}

/// What the NMPC last commanded, for the monitors and the recording.
#[derive(Debug, Clone, Default)]
pub struct ControlState {
    /// The last input u = [a, w_δ] [m/s², rad/s].
    pub input: [f64; 2],
    /// Rate of the acceleration command [m/s³].
    pub jerk_cmd_mps3: f64,
    /// Lateral tracking error [m].
    pub lateral_error_m: f64,
    /// The last predicted states χ = [x, y, ψ, v, δ].
    pub prediction: Vec<[f64; 5]>,
}

/// LTP, resampling and NMPC.
pub struct EgoStack {
    ltp: Ltp,
    nmpc: Nmpc,
    nmpc_config: NmpcConfig,
    track: ReferenceTrack,
    pub schedule: Schedule,
    shape: EgoShape,
    spec: VehicleSpec,
    nmpc_period_s: f64,
    pub control: ControlState,
    /// Plans that arrive late (an injected fault), with when they arrive.
    late: Vec<(f64, Plan)>,
    /// Every actor any instance has known.
    ever_known: BTreeSet<String>,
    /// The last instance ended in a fallback.
    in_fallback: bool,
    pub triggers: TriggerCounts,
}

impl EgoStack {
    pub fn new(
        planner: PlannerConfig,
        nmpc_config: NmpcConfig,
        schedule: Schedule,
        nmpc_period_s: f64,
        spec: &VehicleSpec,
    ) -> Result<Self> {
        let track = ReferenceTrack::new(planner.stop_decel_mps2);
        Ok(Self {
            ltp: Ltp::new(planner)?,
            nmpc: Nmpc::new(nmpc_config.clone(), spec.wheelbase_m, spec.limits),
            nmpc_config,
            track,
            schedule,
            shape: EgoShape::of(spec),
            spec: spec.clone(),
            nmpc_period_s,
            control: ControlState::default(),
            late: Vec::new(),
            ever_known: BTreeSet::new(),
            in_fallback: false,
            triggers: TriggerCounts::default(),
        })
    }

    pub fn planner_config(&self) -> &PlannerConfig {
        &self.ltp.config
    }

    /// ξ = [s, d, ψ, ν] of the ego's rear axle.
    pub fn frenet(ego: &VehicleView) -> [f64; 4] {
        let r = ego.rear.expect("the world view checks the ego is on Π");
        [r.s, r.d, ego.psi_rad, ego.state.speed_mps]
    }

    /// ξ as the LTP takes it. At a standstill the plant's speed jitters
    /// about zero (−3.6e-5 m/s behind a stopped lead): the LTP's model,
    /// and an exported instance (`tvapf plan` rejects v < 0), have v ≥ 0,
    /// as perception gives the actors.
    fn planner_state(ego: &VehicleView) -> [f64; 4] {
        let [s, d, psi, v] = Self::frenet(ego);
        [s, d, psi, v.max(0.0)]
    }

    fn input(&self, t_s: f64, ego: &VehicleView) -> EgoInput {
        let stop = self.ltp.config.stop_decel_mps2;
        // The yaw rate the plan in force commands now, the LTP's λ₋.
        let omega = self
            .track
            .active(t_s)
            .map_or(0.0, |p| frenet_at(p, t_s, stop).1[1]);
        EgoInput {
            state: Self::planner_state(ego),
            last_input: [self.control.input[0], omega],
            shape: self.shape,
            limits: self.spec.limits,
            emergency_decel_mps2: self.spec.emergency_decel_mps2,
        }
    }

    /// The detected `actors` and the phantoms of the `visible` region
    /// (`planner::phantoms`), as the LTP takes them.
    fn with_phantoms(
        &self,
        actors: &[Actor],
        visible: &[VisibleLane],
        ego: [f64; 4],
    ) -> Vec<Actor> {
        let c = &self.ltp.config;
        let top = c
            .desired_speed_mps
            .max(c.terminal_speed_max_mps)
            .max(ego[3]);
        let reach = EgoReach::new(ego[0], c.horizon_s(), top);
        planner::phantoms::with_phantoms(actors, visible, reach, &c.phantoms)
    }

    /// Solves an LTP instance at `t_s` against the detected `actors` and
    /// what may be hidden beyond the `visible` region; its plan takes over
    /// the reference from `t_s` on, or from `t_s + late_s` when it arrives
    /// late.
    pub fn plan<'s>(
        &'s mut self,
        road: &'s Road,
        t_s: f64,
        ego: &VehicleView,
        (actors, visible): (&[Actor], &[VisibleLane]),
        late_s: Option<f64>,
    ) -> Result<Instance<'s>> {
        let input = self.input(t_s, ego);
        let at = |e: planner::ltp::PlanError| Error::Run {
            t_s,
            message: e.to_string(),
        };
        let all = self.with_phantoms(actors, visible, input.state);
        let plan = self.ltp.plan(road, &input, &all, t_s).map_err(at)?;
        self.ever_known.extend(actors.iter().map(|a| a.id.clone()));
        self.in_fallback = plan.status == PlanStatus::Fallback;
        match late_s {
            Some(dt) => self.late.push((t_s + dt, plan.clone())),
            None => {
                self.track.push(plan.clone());
                self.track.prune(t_s);
            }
        }
        // The problem as solved: the actors within their committed bands.
        let problem = self.ltp.problem(road, &input, &plan.actors).map_err(at)?;
        Ok(Instance {
            t_s,
            plan,
            problem,
            ego: input.state,
            visible: visible.to_vec(),
        })
    }

    /// Whether an instance should run now, between periods, for the actors
    /// perceived at `t_s` (ego/schedule.rs), and why.
    pub fn trigger(
        &self,
        road: &Road,
        t_s: f64,
        ego: &VehicleView,
        (actors, visible): (&[Actor], &[VisibleLane]),
    ) -> Option<Trigger> {
        if self.in_fallback {
            return Some(Trigger::Fallback);
        }
        if actors.iter().any(|a| !self.ever_known.contains(&a.id)) {
            return Some(Trigger::NewActor);
        }
        let (committed, events) = self.ltp.committed(t_s, actors);
        if events
            .iter()
            .any(|e| matches!(e, CommitEvent::Outside { .. }))
        {
            return Some(Trigger::LeftCommittedSet);
        }
        // The phantoms of the view now: an edge that comes closer (a van
        // that starts to hide the lane) fails the plan as a new actor would.
        let all = self.with_phantoms(&committed, visible, Self::frenet(ego));
        self.plan_fails_check(road, t_s, ego, &all)
            .then_some(Trigger::PlanCheck)
    }

    /// Whether the plan being executed enters the collision rectangle of
    /// a zone of the current sets (interpolated between their steps) at its
    /// own knots over its rest: with nested sets it does not unless an
    /// actor left its set or was not known, or, beyond the worst-case
    /// window, a same-direction actor fell behind its constant-speed
    /// prediction (then the plan is revised early).
    fn plan_fails_check(&self, road: &Road, t_s: f64, ego: &VehicleView, actors: &[Actor]) -> bool {
        let Some(plan) = self.track.active(t_s) else {
            return false;
        };
        if actors.is_empty() {
            return false;
        }
        let Ok(pb) = self.ltp.problem(road, &self.input(t_s, ego), actors) else {
            return false;
        };
        let dt = plan.dt_s;
        let first = ((t_s - plan.t0_s) / dt).ceil().max(0.0) as usize;
        (first..plan.trajectory.xi.len()).any(|k| {
            let x = plan.trajectory.xi[k];
            let tau = (plan.t0_s + k as f64 * dt - t_s) / self.ltp.config.dt_s;
            pb.tvapf.actors.iter().any(|a| {
                let n = a.zones.len() - 1;
                if tau > n as f64 {
                    return false;
                }
                let j = (tau.floor() as usize).min(n - 1);
                let f = tau - j as f64;
                let lerp = |v: &[f64]| v[j] + f * (v[j + 1] - v[j]);
                let zone = a.shape.zone(
                    lerp(&a.planned.s_min),
                    lerp(&a.planned.s_max),
                    a.zones[0].d_o,
                );
                zone.contains(x[0], x[1])
            })
        })
    }

    /// Hands the late plans that have arrived by `t_s` to the reference.
    pub fn receive_late(&mut self, t_s: f64) {
        while let Some(k) = self.late.iter().position(|(at, _)| *at <= t_s + 1e-9) {
            let (_, plan) = self.late.remove(k);
            // A plan overtaken by a newer one while in flight is dropped.
            if !self.track.active(t_s).is_some_and(|p| p.t0_s > plan.t0_s) {
                self.track.push(plan);
            }
        }
    }

    /// One NMPC step on the resampled reference at `t_s`: the plant
    /// command, or `None` before the first plan.
    pub fn control(
        &mut self,
        road: &Road,
        t_s: f64,
        state: &VehicleState,
    ) -> Option<(Command, NmpcOutput)> {
        let c = &self.nmpc_config;
        let refs = self
            .track
            .horizon(road, self.spec.wheelbase_m, t_s, c.dt_s, c.steps + 1)?;
        let out = self.nmpc.step(state.chi(), &refs, self.control.input);
        let ctl = &mut self.control;
        ctl.jerk_cmd_mps3 = (out.input[0] - ctl.input[0]) / self.nmpc_period_s;
        ctl.lateral_error_m = out.lateral_error_m;
        ctl.prediction.clone_from(&out.predicted);
        ctl.input = out.input;
        let command = Command {
            accel_mps2: out.input[0],
            steer_rad: out.steer_command_rad,
        };
        Some((command, out))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ltp_sees_a_standstill_not_a_speed_below_zero() {
        let view = |speed_mps| VehicleView {
            id: "ego".into(),
            state: plant::VehicleState {
                speed_mps,
                ..Default::default()
            },
            footprint: nalgebra::Isometry3::identity(),
            half_extents_m: [2.25, 0.9, 0.75],
            rear: Some(roads::FrenetPoint { s: 268.2, d: -2.0 }),
            centre: Some(roads::FrenetPoint { s: 269.6, d: -2.0 }),
            psi_rad: -1e-3,
            direction: roads::Direction::Same,
        };
        assert_eq!(
            EgoStack::planner_state(&view(-3.6e-5)),
            [268.2, -2.0, -1e-3, 0.0]
        );
        assert_eq!(EgoStack::planner_state(&view(4.0))[3], 4.0);
        assert_eq!(EgoStack::frenet(&view(-3.6e-5))[3], -3.6e-5);
    }
}
