//! The closed loop of the paper's Fig. 2 on the Rapier plant: perception →
//! APF/LTP (every LTP period) → resampling → NMPC (every 0.2 s) → actuator
//! loops and physics (every physics step), with every actor a physical
//! vehicle driven by its own lane keeping and speed behaviour. Parry
//! checks the ego's footprint against every actor's at every step.

use std::time::Instant;

use planner::ltp::{EgoInput, Ltp, Maneuver, PlanStatus};
use planner::nmpc::{Nmpc, NmpcConfig};
use planner::reachable::Direction;
use planner::resample::{frenet_at, ReferenceTrack};
use planner::tvapf::{Actor, EgoShape};
use rapier3d::parry::query;
use rapier3d::parry::shape::Cuboid;
use roads::Road;
use serde::Serialize;
use vehicles::plant::convert;
use vehicles::plant::driver::{LaneKeepingDriver, Travel};
use vehicles::{Command, Plant, PlantConfig, VehicleId, VehicleSpec};

use crate::audit::{Audit, AuditEvent, Auditor, EventKind};
use crate::observer::{Frame, InstanceFrame, NoObserver, Observer, VehicleFrame};
use crate::scenario::{Scenario, Trigger};

/// One LTP instance as the loop saw it.
#[derive(Debug, Clone, Serialize)]
pub struct LtpRecord {
    pub t_s: f64,
    pub maneuver: Maneuver,
    pub status: PlanStatus,
    pub winner: Option<planner::ltp::Hypothesis>,
    pub solve_time_s: f64,
    /// Actors the planner knew of.
    pub known: Vec<String>,
    /// Ego state at the instance: [s, d, ψ, ν].
    pub ego: [f64; 4],
    /// When the plan first leaves the ego's own lane, from the instance
    /// [s]: a delayed overtake plans its lane change for later.
    pub lane_change_in_s: Option<f64>,
}

/// What a run produced: the maneuver timeline, the audit, and the final
/// state.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    pub scenario: String,
    /// One record per LTP instance.
    pub ltp: Vec<LtpRecord>,
    /// When each actor and the ego passed each other along s [s].
    pub met: Vec<(String, f64)>,
    /// When the ego's reference point first left its own lane [s]
    /// (an overtake started).
    pub left_lane_s: Option<f64>,
    /// When it was back in its own lane after that [s].
    pub returned_s: Option<f64>,
    /// Same-direction actors the ego ended ahead of.
    pub passed: Vec<String>,
    /// Final ego state [s, d, ψ, ν].
    pub final_ego: [f64; 4],
    pub audit: Audit,
}

impl RunSummary {
    /// The one-screen summary `tvapf run` prints.
    pub fn one_screen(&self) -> String {
        use std::fmt::Write;
        let a = &self.audit;
        let mut out = String::new();
        let _ = writeln!(out, "scenario      {}", self.scenario);
        let _ = writeln!(
            out,
            "verdict       {}",
            if a.pass { "PASS" } else { "FAIL" }
        );
        for f in &a.failures {
            let _ = writeln!(out, "  failed:     {f}");
        }
        let _ = writeln!(
            out,
            "collisions    {} (min clearance {:.2} m to {} at {:.1} s)",
            a.collisions.contacts,
            a.collisions.min_clearance_m,
            a.collisions.min_clearance_actor,
            a.collisions.min_clearance_t_s
        );
        let _ = writeln!(
            out,
            "soundness     {} checks, {} violations; zones: {} checks, {} entries",
            a.soundness.checks,
            a.soundness.violations.len(),
            a.plan_safety.zone_checks,
            a.plan_safety.zone_entries.len()
        );
        let _ = writeln!(
            out,
            "road          min edge margin {:.2} m, {} departure steps",
            a.road.min_edge_margin_m, a.road.departure_steps
        );
        let _ = writeln!(
            out,
            "limits        |a_long| {:.2} m/s², |a_lat| {:.2} m/s², |jerk| {:.2} m/s³, |yaw rate| {:.2}°/s, |δ| {:.1}°",
            a.comfort.max_abs_accel_long_mps2,
            a.comfort.max_abs_accel_lat_mps2,
            a.comfort.max_abs_jerk_mps3,
            a.comfort.max_abs_yaw_rate_rps.to_degrees(),
            a.comfort.max_abs_steer_rad.to_degrees()
        );
        let _ = writeln!(
            out,
            "tracking      lateral error max {:.3} m, rms {:.3} m",
            a.tracking.max_lateral_error_m, a.tracking.rms_lateral_error_m
        );
        let _ = writeln!(
            out,
            "solvers       LTP {} instances ({} fallbacks), median {:.1} ms, max {:.1} ms, {} QPs ({} IP iterations, {} to Clarabel); NMPC {} steps ({} fallbacks), median {:.2} ms, max {:.2} ms",
            a.solvers.ltp_instances,
            a.solvers.ltp_fallbacks,
            a.solvers.ltp_median_s * 1e3,
            a.solvers.ltp_max_s * 1e3,
            a.solvers.ltp_qp_solves,
            a.solvers.ltp_qp_iterations,
            a.solvers.ltp_qp_fallbacks,
            a.solvers.nmpc_steps,
            a.solvers.nmpc_fallbacks,
            a.solvers.nmpc_median_s * 1e3,
            a.solvers.nmpc_max_s * 1e3
        );
        let timeline: Vec<String> = self
            .ltp
            .iter()
            .map(|r| match (r.maneuver, r.lane_change_in_s) {
                (Maneuver::Overtake, Some(dt)) if dt > 0.0 => {
                    format!("{:.0}s Overtake (lane change in {dt:.1} s)", r.t_s)
                }
                (m, _) => format!("{:.0}s {m:?}", r.t_s),
            })
            .collect();
        let _ = writeln!(out, "timeline      {}", timeline.join(", "));
        let _ = writeln!(
            out,
            "overtake      left the lane at {}, back at {}; passed {:?}",
            self.left_lane_s.map_or("-".into(), |t| format!("{t:.1} s")),
            self.returned_s.map_or("-".into(), |t| format!("{t:.1} s")),
            self.passed
        );
        let _ = writeln!(
            out,
            "time          {:.1} s simulated in {:.2} s wall: {:.0}x real time",
            a.sim_time_s, a.wall_time_s, a.real_time_factor
        );
        out
    }
}

struct ActorRun {
    id: String,
    vehicle: VehicleId,
    spec: VehicleSpec,
    driver: LaneKeepingDriver,
    direction: Direction,
    target_mps: f64,
    accel_mps2: f64,
    pending: Vec<crate::scenario::SpeedChange>,
    broadcasts: bool,
    s_guess: f64,
    was_ahead: Option<bool>,
}

/// The road a scenario or instance names.
pub fn load_road(r: &planner::instance::RoadRef) -> Result<Road, String> {
    match r {
        planner::instance::RoadRef::Builtin(n) => Road::builtin(n).map_err(|e| e.to_string()),
        planner::instance::RoadRef::OpenDrive { opendrive, road_id } => roads::load_road(
            opendrive,
            road_id.as_deref(),
            roads::ImportOptions::default(),
        )
        .map_err(|e| e.to_string()),
    }
}

/// Runs a scenario to its end; `progress` prints the simulated time every
/// 10 s to stderr.
pub fn run(sc: &Scenario, progress: bool) -> Result<RunSummary, String> {
    run_observed(sc, progress, &mut NoObserver)
}

/// [`run`], showing `observer` every frame, instance and audit finding.
/// The observer hears how the run ended, failures included.
pub fn run_observed(
    sc: &Scenario,
    progress: bool,
    observer: &mut dyn Observer,
) -> Result<RunSummary, String> {
    let out = run_inner(sc, progress, observer);
    match &out {
        Ok(summary) => observer.on_finish(Ok(summary)),
        Err(e) => {
            observer.on_event(&AuditEvent {
                t_s: f64::NAN,
                kind: EventKind::RunError,
                actor: None,
                message: e.clone(),
            });
            observer.on_finish(Err(e));
        }
    }
    out
}

fn run_inner(
    sc: &Scenario,
    progress: bool,
    observer: &mut dyn Observer,
) -> Result<RunSummary, String> {
    let wall = Instant::now();
    let road = load_road(&sc.road)?;
    observer.on_start(&road, sc);
    let rates = sc.rates;
    let mut plant = Plant::new(
        &road,
        PlantConfig {
            dt_s: rates.physics_dt_s,
            ..PlantConfig::default()
        },
    )
    .map_err(|e| e.to_string())?;
    let place = |plant: &mut Plant, spec: VehicleSpec, s: f64, d: f64, backwards: bool, v: f64| {
        let c = road
            .path
            .to_cartesian(s, d)
            .map_err(|e| format!("{}: {e}", spec.name))?;
        let yaw = c.heading + if backwards { std::f64::consts::PI } else { 0.0 };
        let pose = plant
            .ground_pose(&spec, c.x, c.y, yaw)
            .map_err(|e| e.to_string())?;
        plant.add_vehicle(spec, pose, v).map_err(|e| e.to_string())
    };
    let ego_spec = vehicles::load_urdf(&sc.ego.urdf).map_err(|e| e.to_string())?;
    let ego = place(
        &mut plant,
        ego_spec.clone(),
        sc.ego.s,
        sc.ego.d,
        false,
        sc.ego.speed_mps,
    )?;
    let mut actors = Vec::new();
    for a in &sc.actors {
        let spec = vehicles::load_urdf(&a.urdf).map_err(|e| e.to_string())?;
        let back = a.direction == Direction::Opposite;
        let vehicle = place(&mut plant, spec.clone(), a.s, a.d, back, a.speed_mps)?;
        actors.push(ActorRun {
            id: a.id.clone(),
            vehicle,
            spec,
            driver: LaneKeepingDriver::new(
                a.d,
                if back {
                    Travel::Backward
                } else {
                    Travel::Forward
                },
            ),
            direction: a.direction,
            target_mps: a.speed_mps,
            accel_mps2: 0.9,
            pending: a.changes.clone(),
            broadcasts: a.broadcasts_intent,
            s_guess: a.s,
            was_ahead: None,
        });
    }

    let shape = EgoShape {
        front_m: ego_spec.front_extent_m(),
        rear_m: ego_spec.rear_extent_m(),
        width_m: ego_spec.footprint.size_m[1],
    };
    let mut ltp = Ltp::new(sc.planner.clone()).map_err(|e| e.to_string())?;
    let nmpc_config = NmpcConfig::default();
    let mut nmpc = Nmpc::new(nmpc_config.clone(), ego_spec.wheelbase_m, ego_spec.limits);
    let mut track = ReferenceTrack::new(sc.planner.stop_decel_mps2);

    let dt = rates.physics_dt_s;
    let steps = (sc.duration_s / dt).round() as usize;
    let nmpc_every = (rates.nmpc_period_s / dt).round().max(1.0) as usize;
    let ltp_every = (rates.ltp_period_s / dt).round().max(1.0) as usize;
    let record_every = (rates.record_period_s / dt).round().max(1.0) as usize;
    let mut nmpc_prediction: Vec<[f64; 5]> = Vec::new();
    let mut jerk_cmd = 0.0;
    let mut lateral_error = 0.0;
    let mut ego_s = sc.ego.s;
    let mut u_prev = [0.0, 0.0];
    let mut ltp_records = Vec::new();
    let mut met = Vec::new();
    let mut left_lane_s = None;
    let mut returned_s = None;
    let mut auditor = Auditor::new(&sc.name, ego_spec.limits);
    let ego_box = cuboid(&plant, ego);
    for k in 0..steps {
        let t = k as f64 * dt;
        if observer.stop_requested() {
            return Err(format!("interrupted at t = {t:.2} s"));
        }
        let es = plant.state(ego);
        let ef = road
            .to_frenet_near(es.x, es.y, ego_s)
            .map_err(|e| format!("t = {t:.2} s: ego off the road: {e}"))?;
        ego_s = ef.s;
        let psi = roads::wrap_angle(es.yaw_rad - road.path.heading(ef.s));
        let ego_frenet = [ef.s, ef.d, psi, es.speed_mps];

        // Actors: behaviour triggers, then lane keeping and speed.
        for a in &mut actors {
            let st = plant.state(a.vehicle);
            if let Ok(f) = road.to_frenet_near(st.x, st.y, a.s_guess) {
                a.s_guess = f.s;
            }
            a.pending.retain(|ch| {
                let fire = match ch.trigger {
                    Trigger::AtTime(at) => t >= at,
                    Trigger::EgoWithin(dist) => (a.s_guess - ego_s).abs() <= dist,
                };
                if fire {
                    a.target_mps = ch.speed_mps;
                    a.accel_mps2 = ch.accel_mps2.abs();
                    // A behaviour may break the vehicle's declared limits
                    // (an adversarial actor): the audit must catch it.
                    let l = &mut a.spec.limits;
                    l.accel_max_mps2 = l.accel_max_mps2.max(a.accel_mps2);
                    l.accel_min_mps2 = l.accel_min_mps2.min(-a.accel_mps2);
                    l.jerk_max_mps3 = l.jerk_max_mps3.max(10.0 * a.accel_mps2);
                    l.jerk_min_mps3 = l.jerk_min_mps3.min(-10.0 * a.accel_mps2);
                }
                !fire
            });
            let accel = (0.8 * (a.target_mps - st.speed_mps)).clamp(-a.accel_mps2, a.accel_mps2);
            let cmd = a.driver.command_with_accel(&road, &a.spec, &st, accel, dt);
            plant.set_command(a.vehicle, cmd);
        }

        // LTP instance: perception within sensor range, then plan.
        if k % ltp_every == 0 {
            let mut known = Vec::new();
            for a in &actors {
                let (fp, _) = plant.footprint(a.vehicle);
                let c = fp.translation.vector;
                let Ok(f) = road.to_frenet_near(c.x, c.y, a.s_guess) else {
                    continue;
                };
                if (f.s - ego_s).abs() > sc.sensor_range_m {
                    continue;
                }
                let st = plant.state(a.vehicle);
                let mut actor = Actor::new(&a.id, f.s, f.d, st.speed_mps.max(0.0), a.direction);
                actor.length_m = a.spec.footprint.size_m[0];
                actor.width_m = a.spec.footprint.size_m[1];
                if a.broadcasts {
                    // Its current speed plan: ramp to the target, then hold.
                    let v = actor.speed_mps;
                    let ramp = (a.target_mps - v).abs() / a.accel_mps2.max(1e-6);
                    actor.intent = Some(planner::reachable::V2xIntent {
                        age_s: sc.v2x_latency_s,
                        speed_profile: vec![[0.0, v], [ramp.max(1e-3), a.target_mps]],
                    });
                }
                known.push(actor);
            }
            let omega = track
                .active(t)
                .map_or(0.0, |p| frenet_at(p, t, sc.planner.stop_decel_mps2).1[1]);
            let input = EgoInput {
                state: ego_frenet,
                last_input: [u_prev[0], omega],
                shape,
                limits: ego_spec.limits,
            };
            let plan = ltp
                .plan(&road, &input, &known, t)
                .map_err(|e| format!("t = {t:.2} s: {e}"))?;
            let problem = ltp
                .problem(&road, &input, &known)
                .map_err(|e| format!("t = {t:.2} s: {e}"))?;
            auditor.on_instance(
                t,
                sc.planner.dt_s,
                rates.ltp_period_s,
                &problem.tvapf,
                &plan,
            );
            let lane_change_in_s = lane_change_in(&road, &plan);
            observer.on_instance(&InstanceFrame {
                t_s: t,
                plan: &plan,
                problem: &problem,
                known: &known,
                ego: ego_frenet,
                lane_change_in_s,
            });
            ltp_records.push(LtpRecord {
                t_s: t,
                maneuver: plan.maneuver,
                status: plan.status,
                winner: plan.winner,
                solve_time_s: plan.time_s,
                known: known.iter().map(|a| a.id.clone()).collect(),
                ego: ego_frenet,
                lane_change_in_s,
            });
            track.push(plan);
            track.prune(t);
        }

        // NMPC.
        if k % nmpc_every == 0 {
            let n = nmpc_config.steps;
            if let Some(refs) =
                track.horizon(&road, ego_spec.wheelbase_m, t, nmpc_config.dt_s, n + 1)
            {
                let out = nmpc.step(es.chi(), &refs, u_prev);
                auditor.on_nmpc(&out, rates.nmpc_period_s);
                jerk_cmd = (out.input[0] - u_prev[0]) / rates.nmpc_period_s;
                lateral_error = out.lateral_error_m;
                nmpc_prediction.clone_from(&out.predicted);
                u_prev = out.input;
                plant.set_command(
                    ego,
                    Command {
                        accel_mps2: out.input[0],
                        steer_rad: out.steer_command_rad,
                    },
                );
            }
        }

        plant.step();

        // Collision check on the footprints.
        let (ego_pose, _) = plant.footprint(ego);
        for a in &actors {
            let (pose, _) = plant.footprint(a.vehicle);
            let other = cuboid(&plant, a.vehicle);
            let dist = query::distance(
                &convert::pose(&ego_pose),
                &ego_box,
                &convert::pose(&pose),
                &other,
            )
            .map(|d| f64::from(d.distance))
            .unwrap_or(f64::INFINITY);
            auditor.on_clearance(t + dt, &a.id, dist);
        }
        // Predictions due now, against where everyone really is.
        let es = plant.state(ego);
        let ef = road
            .to_frenet_near(es.x, es.y, ego_s)
            .map_err(|e| format!("t = {:.2} s: ego off the road: {e}", t + dt))?;
        // Each actor's footprint centre in Frenet coordinates, for the
        // checks and the recorded frame.
        let centres: Vec<Option<roads::FrenetPoint>> = actors
            .iter()
            .map(|a| {
                let c = plant.footprint(a.vehicle).0.translation.vector;
                road.to_frenet_near(c.x, c.y, a.s_guess).ok()
            })
            .collect();
        let actor_s: Vec<(&str, f64)> = actors
            .iter()
            .zip(&centres)
            .filter_map(|(a, f)| Some((a.id.as_str(), f.as_ref()?.s)))
            .collect();
        auditor.check_predictions(t + dt, 0.5 * dt, &actor_s, (ef.s, ef.d));
        for a in &mut actors {
            let ahead = a.s_guess > ef.s;
            if a.was_ahead.is_some_and(|w| w != ahead) {
                met.push((a.id.clone(), t + dt));
            }
            a.was_ahead = Some(ahead);
        }
        // Road: the footprint's sides against the carriageway's edges.
        let cs = road.cross_section(ef.s);
        let half_w = 0.5 * ego_spec.footprint.size_m[1];
        let margin = cs.edges_near(ef.d).map_or(f64::NEG_INFINITY, |e| {
            (e.d_left - ef.d - half_w).min(ef.d - half_w - e.d_right)
        });
        let home = cs.rightmost_lane(Direction::Same, |_| true).copied();
        let in_home = home.is_some_and(|l| l.contains(ef.d));
        if left_lane_s.is_none() && !in_home {
            left_lane_s = Some(t + dt);
        }
        if left_lane_s.is_some() && returned_s.is_none() && in_home {
            returned_s = Some(t + dt);
        }
        auditor.on_step(
            t + dt,
            dt,
            &es,
            margin,
            cs.lane_at(ef.d).map(|l| l.id),
            k > 100,
        );
        for e in auditor.drain_events() {
            observer.on_event(&e);
        }
        if (k + 1) % record_every == 0 || k + 1 == steps {
            let limit = home
                .or(cs.lane_at(ef.d).copied())
                .map_or(ego_spec.limits.speed_max_mps, |l| l.speed_limit_mps);
            let ego_frame = vehicle_frame(&road, &plant, ego, "ego", (ef.s, ef.d), Direction::Same);
            let actor_frames = actors
                .iter()
                .zip(&centres)
                .map(|(a, f)| {
                    let sd = f.map_or((a.s_guess, f64::NAN), |f| (f.s, f.d));
                    vehicle_frame(&road, &plant, a.vehicle, &a.id, sd, a.direction)
                })
                .collect();
            observer.on_frame(&Frame {
                t_s: t + dt,
                ego: ego_frame,
                actors: actor_frames,
                accel_cmd_mps2: u_prev[0],
                jerk_cmd_mps3: jerk_cmd,
                ref_speed_mps: planner::ltp::problem::reference_speed_at(
                    &road,
                    &sc.planner,
                    &ego_spec.limits,
                    ef.s,
                    limit,
                ),
                speed_limit_mps: limit,
                lateral_error_m: lateral_error,
                nmpc_prediction: &nmpc_prediction,
            });
        }
        if progress && k > 0 && k % (10.0 / dt).round() as usize == 0 {
            eprintln!("  {:>5.1} s of {:.0} s", t, sc.duration_s);
        }
    }
    let es = plant.state(ego);
    let ef = road
        .to_frenet_near(es.x, es.y, ego_s)
        .map_err(|e| e.to_string())?;
    let passed = actors
        .iter()
        .filter(|a| a.direction == Direction::Same && a.s_guess < ef.s)
        .map(|a| a.id.clone())
        .collect();
    let audit = auditor.finish(steps as f64 * dt, wall.elapsed().as_secs_f64());
    Ok(RunSummary {
        scenario: sc.name.clone(),
        ltp: ltp_records,
        met,
        left_lane_s,
        returned_s,
        passed,
        final_ego: [
            ef.s,
            ef.d,
            roads::wrap_angle(es.yaw_rad - road.path.heading(ef.s)),
            es.speed_mps,
        ],
        audit,
    })
}

/// When `plan` first leaves the ego's own lane (the rightmost lane of its
/// direction at the plan's start), from its start [s]; `None` when it
/// stays in it.
fn lane_change_in(road: &Road, plan: &planner::ltp::Plan) -> Option<f64> {
    let xi = &plan.trajectory.xi;
    let x0 = xi.first()?;
    let home = road
        .cross_section(x0[0])
        .rightmost_lane(Direction::Same, |_| true)
        .copied()?;
    xi.iter()
        .position(|x| !home.contains(x[1]))
        .map(|j| j as f64 * plan.dt_s)
}

fn vehicle_frame(
    road: &Road,
    plant: &Plant,
    id: VehicleId,
    name: &str,
    (s_m, d_m): (f64, f64),
    direction: Direction,
) -> VehicleFrame {
    let (footprint, half) = plant.footprint(id);
    let state = plant.state(id);
    VehicleFrame {
        id: name.to_string(),
        footprint,
        half_extents_m: half,
        psi_rad: roads::wrap_angle(
            state.yaw_rad - road.path.heading(s_m.clamp(0.0, road.length())),
        ),
        state,
        s_m,
        d_m,
        direction,
    }
}

fn cuboid(plant: &Plant, id: VehicleId) -> Cuboid {
    let (_, half) = plant.footprint(id);
    Cuboid::new(convert::vec3(half))
}
