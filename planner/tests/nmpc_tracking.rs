//! The NMPC on the kinematic single-track model, tracking LTP plans.

use nalgebra::{Vector2, Vector5};
use planner::ltp::{EgoInput, Ltp, Maneuver};
use planner::nmpc::{Nmpc, NmpcConfig, NmpcStatus};
use planner::reachable::Direction;
use planner::resample::ReferenceTrack;
use planner::tvapf::Actor;
use planner::PlannerConfig;
use roads::Road;
use vehicles::models::{ContinuousModel, KinematicSingleTrack};
use vehicles::KinematicLimits;

const L: f64 = 2.7;

struct Run {
    max_lateral: f64,
    max_heading_deg: f64,
    max_speed_err: f64,
    inputs_ok: bool,
    fallbacks: usize,
    final_lateral: f64,
}

/// Closes the loop NMPC ↔ kinematic model for `seconds` on `track`.
fn run(road: &Road, track: &ReferenceTrack, t0: f64, chi0: [f64; 5], seconds: f64) -> Run {
    let limits = KinematicLimits::paper();
    let config = NmpcConfig::default();
    let (dt, n) = (config.dt_s, config.steps);
    let mut nmpc = Nmpc::new(config.clone(), L, limits);
    let model = KinematicSingleTrack { wheelbase_m: L };
    let mut chi = chi0;
    let mut u_prev = [0.0, 0.0];
    let mut r = Run {
        max_lateral: 0.0,
        max_heading_deg: 0.0,
        max_speed_err: 0.0,
        inputs_ok: true,
        fallbacks: 0,
        final_lateral: 0.0,
    };
    let f = config.bound_fraction;
    for k in 0..(seconds / dt).round() as usize {
        let t = t0 + k as f64 * dt;
        let refs = track.horizon(road, L, t, dt, n + 1).unwrap();
        let out = nmpc.step(chi, &refs, u_prev);
        if out.status == NmpcStatus::Fallback {
            r.fallbacks += 1;
        }
        let u = out.input;
        r.inputs_ok &= u[0] <= f * limits.accel_max_mps2 + 1e-9
            && u[0] >= f * limits.accel_min_mps2 - 1e-9
            && u[1].abs() <= f * limits.steer_rate_max_rps + 1e-9
            && (u[0] - u_prev[0]).abs() <= f * limits.jerk_max_mps3 * dt + 1e-9;
        r.max_lateral = r.max_lateral.max(out.lateral_error_m.abs());
        r.final_lateral = out.lateral_error_m.abs();
        assert!(
            chi[3] <= limits.speed_max_mps + 1e-6,
            "speed {} beyond the limit",
            chi[3]
        );
        r.max_heading_deg = r.max_heading_deg.max(out.error[2].abs().to_degrees());
        r.max_speed_err = r.max_speed_err.max(out.error[3].abs());
        let nx = model.step(&Vector5::from(chi), &Vector2::from(u), dt);
        chi = [nx[0], nx[1], nx[2], nx[3], nx[4]];
        assert!(
            chi[4].abs() <= f * limits.steer_max_rad + 1e-6,
            "steering beyond its bound"
        );
        u_prev = u;
    }
    r
}

#[test]
fn tracks_an_ltp_lane_change_at_12_mps() {
    let road = Road::paper();
    let lead = Actor::new("L1", 160.0, -2.0, 3.0, Direction::Same);
    let mut ltp = Ltp::new(PlannerConfig::default()).unwrap();
    let ego = EgoInput::new([100.0, -2.0, 0.0, 12.0]);
    let plan = ltp.plan(&road, &ego, &[lead], 0.0).unwrap();
    assert_eq!(plan.maneuver, Maneuver::Overtake);
    let mut track = ReferenceTrack::new(-4.0);
    track.push(plan);
    let start = track.sample(&road, L, 0.0).unwrap().chi;
    let r = run(&road, &track, 0.0, start, 30.0);
    eprintln!(
        "lane change: lateral {:.3} m, heading {:.2}°, speed {:.3} m/s, fallbacks {}",
        r.max_lateral, r.max_heading_deg, r.max_speed_err, r.fallbacks
    );
    assert!(r.max_lateral <= 0.15, "lateral error {}", r.max_lateral);
    assert!(
        r.max_heading_deg <= 2.0,
        "heading error {}°",
        r.max_heading_deg
    );
    assert!(r.inputs_ok, "an input left its bounds");
    assert_eq!(r.fallbacks, 0);
}

#[test]
fn stays_within_bounds_on_a_reference_beyond_the_limits() {
    // A plan that jumps 3 m sideways and runs at 15 m/s, above the car's
    // 12.5 m/s: not trackable.
    let road = Road::paper();
    let plan = {
        let mut ltp = Ltp::new(PlannerConfig::default()).unwrap();
        let ego = EgoInput::new([100.0, -2.0, 0.0, 12.0]);
        let mut p = ltp.plan(&road, &ego, &[], 0.0).unwrap();
        for (j, x) in p.trajectory.xi.iter_mut().enumerate() {
            x[1] = 1.0;
            x[3] = 15.0;
            x[0] = 100.0 + 15.0 * 0.5 * j as f64;
        }
        p
    };
    let mut track = ReferenceTrack::new(-4.0);
    track.push(plan);
    let r = run(&road, &track, 0.0, [100.0, -2.0, 0.0, 12.0, 0.0], 20.0);
    eprintln!(
        "infeasible reference: lateral {:.3} m, heading {:.2}°, speed {:.3} m/s",
        r.max_lateral, r.max_heading_deg, r.max_speed_err
    );
    assert!(r.inputs_ok, "an input left its bounds");
    // The lateral jump is absorbed; the speed error is the 2.5 m/s the car
    // cannot make up.
    assert!(
        r.max_lateral <= 3.0 + 1e-9 && r.max_heading_deg < 15.0,
        "error diverged"
    );
    assert!(
        r.final_lateral < 0.2,
        "lateral error left at {}",
        r.final_lateral
    );
    assert!(r.max_speed_err < 3.0 + 1e-6);
}
