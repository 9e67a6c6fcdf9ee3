//! The closed loop of the paper's Fig. 2 on the Rapier plant. Each physics
//! step reads as the figure: the actors' behaviours command their drivers;
//! at an LTP instance, perception → APF/LTP → resampling; at an NMPC step,
//! the NMPC commands the ego; the plant steps; the monitors (audit,
//! timeline) check the world; the observer sees what happened.
//!
//! A run is a pure function of its scenario (the seed included): the same
//! scenario gives the same run.

use std::path::PathBuf;
use std::time::Instant;

use planner::tvapf::Actor;
use roads::{Direction, Road};
use vehicles::VehicleSpec;

use crate::audit::{AuditEvent, Auditor, EventKind};
use crate::behaviour::{self, ActorBehaviour, Traffic};
use crate::bounds::BoundsMonitor;
use crate::ego::{EgoStack, Schedule, Trigger};
use crate::error::{Error, Result};
use crate::faults::{Faults, InstanceFault};
use crate::monitors::{speed_limit_at, Monitors};
use crate::observer::{Frame, InstanceFrame, NoObserver, Observer, VehicleFrame};
use crate::perception::{Broadcast, Percept, Perception, RangeSensor};
use crate::scenario::{load_road, Scenario};
use crate::summary::RunSummary;
use crate::world::{Placement, World, WorldView};

/// Runs a scenario to its end; `progress` prints the simulated time every
/// 10 s to stderr.
pub fn run(sc: &Scenario, progress: bool) -> Result<RunSummary> {
    run_observed(&Loaded::new(sc)?, progress, &mut NoObserver)
}

/// Runs a loaded scenario, showing `observer` every frame, instance and
/// audit finding. The observer hears how the run ended, failures included.
pub fn run_observed(
    loaded: &Loaded<'_>,
    progress: bool,
    observer: &mut dyn Observer,
) -> Result<RunSummary> {
    let out = run_loaded(loaded, progress, observer);
    match &out {
        Ok(summary) => observer.on_finish(Ok(summary)),
        Err(e) => {
            observer.on_event(&AuditEvent {
                t_s: f64::NAN,
                kind: EventKind::RunError,
                actor: None,
                message: e.to_string(),
            });
            observer.on_finish(Err(e));
        }
    }
    out
}

/// Everything a run reads from files, read before anything runs.
pub struct Loaded<'s> {
    pub scenario: &'s Scenario,
    pub road: Road,
    pub ego_spec: VehicleSpec,
    pub actor_specs: Vec<VehicleSpec>,
}

impl<'s> Loaded<'s> {
    pub fn new(scenario: &'s Scenario) -> Result<Self> {
        let loaded = Self {
            road: load_road(&scenario.road)?,
            ego_spec: vehicles::load_urdf(&scenario.ego.urdf)?,
            actor_specs: scenario
                .actors
                .iter()
                .map(actor_spec)
                .collect::<Result<_, _>>()?,
            scenario,
        };
        loaded.check_start_clear()?;
        Ok(loaded)
    }

    /// No actor's footprint overlaps the ego's at t = 0 (along s from the
    /// rear axles, across from the lane centres).
    fn check_start_clear(&self) -> Result<()> {
        let span = |s: f64, spec: &VehicleSpec, direction: Direction| match direction {
            Direction::Opposite => (s - spec.front_extent_m(), s + spec.rear_extent_m()),
            _ => (s - spec.rear_extent_m(), s + spec.front_extent_m()),
        };
        let ego = &self.scenario.ego;
        let (e0, e1) = span(ego.s, &self.ego_spec, Direction::Same);
        let ego_w = self.ego_spec.footprint.size_m[1];
        for (i, (a, spec)) in self
            .scenario
            .actors
            .iter()
            .zip(&self.actor_specs)
            .enumerate()
        {
            let (a0, a1) = span(a.s, spec, a.direction);
            let across = (a.d - ego.d).abs() < 0.5 * (spec.footprint.size_m[1] + ego_w);
            if across && a0 < e1 && e0 < a1 {
                return Err(Error::Scenario {
                    path: PathBuf::from(&self.scenario.name),
                    line: None,
                    field: format!("actors[{i}] (\"{}\").s", a.id),
                    message: format!(
                        "its footprint [{a0:.1}, {a1:.1}] m overlaps the ego's [{e0:.1}, {e1:.1}] m at t = 0"
                    ),
                });
            }
        }
        Ok(())
    }
}

/// An actor's vehicle: its URDF's, resized and held still as its setup
/// says.
fn actor_spec(a: &crate::scenario::ActorSetup) -> Result<VehicleSpec> {
    let mut spec = vehicles::load_urdf(&a.urdf)?;
    if let Some([length, width]) = a.footprint_m {
        spec.footprint.size_m[0] = length;
        spec.footprint.size_m[1] = width;
    }
    if a.parked {
        spec.limits.speed_min_mps = 0.0;
        spec.limits.speed_max_mps = 0.0;
    }
    if let crate::behaviour::BehaviourSetup::Replay { states } = &a.behaviour {
        widen_to_recording(&mut spec.limits, states);
    }
    Ok(spec)
}

/// A replayed actor's class covers its recording: its speeds (with 1 m/s
/// to spare, for the tracking law's error) and its accelerations (with
/// 0.5 m/s²), so the reachable sets the planner draws from the class hold
/// for it.
fn widen_to_recording(l: &mut vehicles::KinematicLimits, states: &[[f64; 4]]) {
    for k in states {
        l.speed_max_mps = l.speed_max_mps.max(k[3] + 1.0);
    }
    for w in states.windows(2) {
        let a = (w[1][3] - w[0][3]) / (w[1][0] - w[0][0]).max(1e-9);
        l.accel_max_mps2 = l.accel_max_mps2.max(a + 0.5);
        l.accel_min_mps2 = l.accel_min_mps2.min(a - 0.5);
    }
}

/// The parts of a running loop.
struct Parts<'r> {
    world: World<'r>,
    behaviours: Vec<Box<dyn ActorBehaviour>>,
    perception: Box<dyn Perception>,
    /// The last percept, which a sensor dropout leaves the planner.
    last_percept: Option<Percept>,
    ego: EgoStack,
    monitors: Monitors,
    faults: Faults,
    /// The ego at every recorded frame (for a CommonRoad solution).
    ego_trace: Vec<crate::commonroad::solution::TraceSample>,
}

impl<'r> Parts<'r> {
    fn new(l: &'r Loaded<'_>) -> Result<Self> {
        let sc = l.scenario;
        let ego = Placement {
            id: "ego",
            spec: l.ego_spec.clone(),
            s_m: sc.ego.s,
            d_m: sc.ego.d,
            direction: roads::Direction::Same,
            speed_mps: sc.ego.speed_mps,
        };
        let actors = sc
            .actors
            .iter()
            .zip(&l.actor_specs)
            .map(|(a, spec)| Placement {
                id: &a.id,
                spec: spec.clone(),
                s_m: a.s,
                d_m: a.d,
                direction: a.direction,
                speed_mps: a.speed_mps,
            })
            .collect();
        let world = World::new(&l.road, sc.rates.physics_dt_s, ego, actors)?;
        let behaviours = sc
            .actors
            .iter()
            .zip(&l.actor_specs)
            .enumerate()
            .map(|(i, (a, spec))| behaviour::for_actor(i, a, spec, &sc.planner, sc.seed))
            .collect();
        let ego = EgoStack::new(
            sc.planner.clone(),
            sc.nmpc.clone(),
            Schedule::new(&sc.rates),
            sc.rates.nmpc_period_s,
            &l.ego_spec,
        )?;
        let mut auditor = Auditor::new(&sc.name, l.ego_spec.limits);
        auditor.lateral_limit_mps2 = sc.planner.lateral_accel_max_mps2;
        auditor.config = sc.audit;
        auditor.bounds = BoundsMonitor::new(
            sc.actors
                .iter()
                .zip(&l.actor_specs)
                .map(|(a, spec)| (a.id.clone(), spec.limits))
                .collect(),
            sc.planner.envelope_speed_dev_mps,
        )
        .with_v2x_sigma(
            sc.planner.v2x_speed_sigma_mps,
            sc.planner.v2x_sigma_growth_mps_per_s,
            sc.planner.horizon_s(),
        );
        Ok(Self {
            world,
            behaviours,
            perception: Box::new(RangeSensor::new(
                sc.sensor_range_m,
                sc.v2x_latency_s + sc.faults.v2x_extra_latency_s,
            )),
            last_percept: None,
            ego,
            monitors: Monitors::new(auditor, sc.actors.len()),
            faults: Faults::new(sc.faults.clone(), sc.seed),
            ego_trace: Vec::new(),
        })
    }

    fn trace(&mut self, view: &WorldView) {
        let s = &view.ego.state;
        self.ego_trace
            .push(crate::commonroad::solution::TraceSample {
                t_s: view.t_s,
                x: s.x,
                y: s.y,
                yaw_rad: s.yaw_rad,
                speed_mps: s.speed_mps,
            });
    }

    /// Every present actor's behaviour commands its driver.
    fn drive_actors(&mut self, road: &Road, view: &WorldView, ltp_instant: bool) {
        let bands = self.monitors.auditor.bounds.bands_mps();
        let traffic = Traffic {
            road,
            view,
            t_s: view.t_s,
            ltp_instant,
            bands_mps: &bands,
        };
        let dt = self.world.dt_s();
        for (i, me) in view.present() {
            let cmd = self.behaviours[i].command(me, &traffic, dt);
            self.world.command_actor(i, cmd, me.rear);
        }
    }

    /// What the actors that broadcast over V2X send now (with `faults`, a
    /// message lost to an injected fault is `None`).
    fn broadcasts(
        &mut self,
        sc: &Scenario,
        view: &WorldView,
        faults: bool,
    ) -> Vec<Option<Broadcast>> {
        let mut out = Vec::with_capacity(sc.actors.len());
        for ((v, b), setup) in view.actors.iter().zip(&self.behaviours).zip(&sc.actors) {
            let plan = v
                .as_ref()
                .filter(|_| setup.broadcasts_intent)
                .and_then(|v| b.speed_plan(v));
            out.push(match plan {
                Some(_) if faults && self.faults.v2x_lost() => None,
                Some(speed_plan) => Some(Broadcast { speed_plan }),
                None => None,
            });
        }
        out
    }

    /// Between periods, at an NMPC tick: whether an event calls for an
    /// instance now (ego/schedule.rs).
    fn replan_trigger(&mut self, l: &Loaded<'_>, view: &WorldView) -> Option<Trigger> {
        let percept = if self
            .faults
            .config
            .sensor_dropouts
            .iter()
            .any(|w| w.contains(view.t_s))
        {
            self.last_percept.clone()
        } else {
            let broadcasts = self.broadcasts(l.scenario, view, false);
            Some(self.perception.perceive(&l.road, view, &broadcasts))
        };
        let (actors, visible) =
            percept.map_or_else(Default::default, |p| (p.planner_actors(), p.visible));
        self.ego
            .trigger(&l.road, view.t_s, &view.ego, (&actors, &visible))
    }

    /// What the ego knows now: a fresh percept, or during a sensor dropout
    /// the last one from before it.
    fn perceive(&mut self, l: &Loaded<'_>, view: &WorldView) -> Percept {
        if self.faults.sensor_dropout(view.t_s) {
            if let Some(p) = &self.last_percept {
                return p.clone();
            }
        }
        let broadcasts = self.broadcasts(l.scenario, view, true);
        let mut percept = self.perception.perceive(&l.road, view, &broadcasts);
        // The planner knows each actor's class (Table 1 for the shipped
        // vehicles; a parked or replayed CommonRoad obstacle's own).
        for (i, a) in percept.actors.iter_mut() {
            a.limits = (&l.actor_specs[*i].limits).into();
        }
        for (i, a) in &percept.actors {
            let bounds = &mut self.monitors.auditor.bounds;
            bounds.on_measured(*i, view.t_s, a.speed_mps);
            bounds.on_intent(*i, view.t_s, a.intent.as_ref());
        }
        self.last_percept = Some(percept.clone());
        percept
    }

    /// An LTP instance: perception, the plan, the monitors and observer.
    fn plan(
        &mut self,
        l: &Loaded<'_>,
        view: &WorldView,
        trigger: Trigger,
        observer: &mut dyn Observer,
    ) -> Result<()> {
        let t = view.t_s;
        self.ego.triggers.count(trigger);
        let late = match self.faults.instance(t, l.scenario.rates.ltp_period_s) {
            InstanceFault::Failed => {
                let message = "LTP instance failed (injected): no plan".to_string();
                self.monitors
                    .auditor
                    .event(t, EventKind::Fault, None, message);
                return Ok(());
            }
            InstanceFault::Late(dt) => {
                let message = format!(
                    "LTP instance late (injected): its plan arrives at {:.2} s",
                    t + dt
                );
                self.monitors
                    .auditor
                    .event(t, EventKind::Fault, None, message);
                Some(dt)
            }
            InstanceFault::None => None,
        };
        let percept = self.perceive(l, view);
        let known: Vec<Actor> = percept.planner_actors();
        let instance = self
            .ego
            .plan(&l.road, t, &view.ego, (&known, &percept.visible), late)?;
        let record = self.monitors.on_instance(
            &l.road,
            &instance,
            &known,
            l.scenario.rates.ltp_period_s,
            trigger,
        );
        observer.on_instance(&InstanceFrame {
            t_s: instance.t_s,
            plan: &instance.plan,
            problem: &instance.problem,
            known: &known,
            visible: &instance.visible,
            ego: instance.ego,
            lane_change_in_s: record.lane_change_in_s,
        });
        Ok(())
    }

    /// An NMPC step.
    fn control(&mut self, road: &Road, view: &WorldView, nmpc_period_s: f64) {
        if let Some((command, out)) = self.ego.control(road, view.t_s, &view.ego.state) {
            self.monitors.on_nmpc(&out, nmpc_period_s);
            let command = self.faults.saturate(view.t_s, command);
            self.world.command_ego(command);
        }
    }

    /// The recorded frame of the loop at `view`.
    fn frame<'a>(&'a self, l: &Loaded<'_>, view: &WorldView) -> Frame<'a> {
        let ego = VehicleFrame::of(&view.ego);
        let e = ego.clone();
        let limits = &l.ego_spec.limits;
        let limit = speed_limit_at(&l.road, e.s_m, e.d_m, limits.speed_max_mps);
        let ctl = &self.ego.control;
        Frame {
            t_s: view.t_s,
            ego,
            actors: view.present().map(|(_, a)| VehicleFrame::of(a)).collect(),
            accel_cmd_mps2: ctl.input[0],
            jerk_cmd_mps3: ctl.jerk_cmd_mps3,
            ref_speed_mps: planner::ltp::problem::reference_speed_at(
                &l.road,
                self.ego.planner_config(),
                limits,
                e.s_m,
                limit,
            ),
            speed_limit_mps: limit,
            lateral_error_m: ctl.lateral_error_m,
            nmpc_prediction: &ctl.prediction,
        }
    }
}

fn run_loaded(l: &Loaded<'_>, progress: bool, observer: &mut dyn Observer) -> Result<RunSummary> {
    let wall = Instant::now();
    let sc = l.scenario;
    observer.on_start(&l.road, sc);
    let mut parts = Parts::new(l)?;
    let dt = sc.rates.physics_dt_s;
    let steps = (sc.duration_s / dt).round() as usize;
    let record_every = (sc.rates.record_period_s / dt).round().max(1.0) as usize;
    let mut view = parts.world.view()?;
    // The start itself is a frame: transforms, the road and the vehicles
    // exist from t = 0, before the first instance's plan.
    observer.on_frame(&parts.frame(l, &view));
    parts.trace(&view);
    for k in 0..steps {
        if observer.stop_requested() {
            return Err(Error::Interrupted { t_s: view.t_s });
        }
        let ltp_due = parts.ego.schedule.ltp_due(k);
        parts.drive_actors(&l.road, &view, ltp_due);
        let trigger = if ltp_due {
            Some(Trigger::Period)
        } else if parts.ego.schedule.on_events && parts.ego.schedule.nmpc_due(k) {
            parts.replan_trigger(l, &view)
        } else {
            None
        };
        if let Some(trigger) = trigger {
            parts.plan(l, &view, trigger, observer)?;
        }
        parts.ego.receive_late(view.t_s);
        if parts.ego.schedule.nmpc_due(k) {
            parts.control(&l.road, &view, sc.rates.nmpc_period_s);
        }
        parts.world.step();
        view = parts.world.view()?;
        parts.monitors.after_step(&parts.world, &view);
        for e in parts.monitors.drain_events() {
            observer.on_event(&e);
        }
        if (k + 1) % record_every == 0 || k + 1 == steps {
            observer.on_frame(&parts.frame(l, &view));
            parts.trace(&view);
        }
        for i in parts.world.remove_departed(&view) {
            let id = &sc.actors[i].id;
            parts.monitors.on_left_world(id, view.t_s);
            observer.on_actor_left(view.t_s, id);
        }
        if progress && k > 0 && k % (10.0 / dt).round() as usize == 0 {
            eprintln!("  {:>5.1} s of {:.0} s", view.t_s, sc.duration_s);
        }
    }
    Ok(finish(l, parts, &view, steps as f64 * dt, wall))
}

/// The run's summary once its last step is done.
fn finish(
    l: &Loaded<'_>,
    mut parts: Parts<'_>,
    view: &WorldView,
    sim_s: f64,
    wall: Instant,
) -> RunSummary {
    let ego = view.ego.rear.expect("the view checks the ego is on Π");
    let passed = view
        .present()
        .filter(|(_, a)| a.direction == roads::Direction::Same)
        .filter(|(_, a)| a.rear.is_some_and(|r| r.s < ego.s))
        .map(|(_, a)| a.id.clone())
        .collect();
    parts.monitors.auditor.audit.faults = parts.faults.counts;
    parts.monitors.auditor.audit.solvers.ltp_triggers = parts.ego.triggers;
    let audit = parts
        .monitors
        .auditor
        .finish(sim_s, wall.elapsed().as_secs_f64());
    let t = parts.monitors.timeline;
    let (commonroad, solution_xml) = match &l.scenario.commonroad {
        Some(task) => {
            let (outcome, xml) = crate::commonroad::solve(task, &l.road, &parts.ego_trace, sim_s);
            (Some(outcome), Some(xml))
        }
        None => (None, None),
    };
    RunSummary {
        tool: "tvapf".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        scenario: l.scenario.name.clone(),
        scenario_file: l.scenario.source.as_ref().map(|p| p.display().to_string()),
        planner_config: serde_json::to_value(&l.scenario.planner).expect("config serialises"),
        ltp: t.ltp,
        met: t.met,
        left_lane_s: t.left_lane_s,
        returned_s: t.returned_s,
        passed,
        left_world: t.left_world,
        final_ego: EgoStack::frenet(&view.ego).into(),
        audit,
        commonroad,
        ego_trace: parts.ego_trace,
        solution_xml,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_actor_overlapping_the_ego_at_the_start_is_an_error() {
        let mut sc = Scenario::paper_overtake();
        assert!(Loaded::new(&sc).is_ok());
        // L1 (same lane) 3 m ahead of the ego's rear axle: inside its body.
        sc.actors[0].s = sc.ego.s + 3.0;
        let e = Loaded::new(&sc).err().expect("overlap").to_string();
        assert!(
            e.contains("actors[0] (\"L1\").s") && e.contains("overlaps"),
            "{e}"
        );
        // Beside it in the other lane is fine; so is a car's length ahead.
        sc.actors[0].d = 2.0;
        assert!(Loaded::new(&sc).is_ok());
        sc.actors[0].d = sc.ego.d;
        sc.actors[0].s = sc.ego.s + 10.0;
        assert!(Loaded::new(&sc).is_ok());
    }
}
