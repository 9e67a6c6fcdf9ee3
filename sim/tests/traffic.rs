//! Default traffic on the physics plant, without the ego's planner: IDM
//! actors never rear-end a slower actor or a stopped ego, and an actor
//! that reaches the end of the road leaves the world cleanly.

use std::path::PathBuf;

use plant::Command;
use roads::{Direction, Road};
use sim::behaviour::idm::{Idm, IdmParams};
use sim::behaviour::{ActorBehaviour, Driving, Traffic};
use sim::world::{Placement, World};

fn sedan() -> vehicles::VehicleSpec {
    vehicles::load_urdf(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../vehicles/urdf/sedan.urdf"),
    )
    .unwrap()
}

fn placement(id: &str, s: f64, d: f64, direction: Direction, v: f64) -> Placement<'_> {
    Placement {
        id,
        spec: sedan(),
        s_m: s,
        d_m: d,
        direction,
        speed_mps: v,
    }
}

struct Outcome {
    min_ego_clearance_m: f64,
    min_actor_clearance_m: f64,
    left: Vec<(usize, f64)>,
    speeds: Vec<f64>,
}

/// Runs the world for `seconds` with the ego braking to a standstill and
/// every actor an IDM driver at its initial speed.
fn drive(road: &Road, ego: Placement<'_>, actors: Vec<Placement<'_>>, seconds: f64) -> Outcome {
    let spec = sedan();
    let mut behaviours: Vec<Box<dyn ActorBehaviour>> = actors
        .iter()
        .map(|a| {
            Box::new(Idm::new(Driving::new(
                &IdmParams::default(),
                spec.limits,
                spec.emergency_decel_mps2,
                a.d_m,
                a.speed_mps,
            ))) as Box<dyn ActorBehaviour>
        })
        .collect();
    let mut world = World::new(road, 0.01, ego, actors).unwrap();
    let mut view = world.view().unwrap();
    let mut out = Outcome {
        min_ego_clearance_m: f64::INFINITY,
        min_actor_clearance_m: f64::INFINITY,
        left: Vec::new(),
        speeds: Vec::new(),
    };
    for _ in 0..(seconds / 0.01) as usize {
        let traffic = Traffic {
            road,
            view: &view,
            t_s: view.t_s,
            ltp_instant: false,
            bands_mps: &[],
        };
        for (i, me) in view.present() {
            let cmd = behaviours[i].command(me, &traffic, 0.01);
            world.command_actor(i, cmd, me.rear);
        }
        world.command_ego(Command {
            accel_mps2: -2.0,
            steer_rad: 0.0,
        });
        world.step();
        view = world.view().unwrap();
        for (_, d) in world.ego_clearances(f64::INFINITY) {
            out.min_ego_clearance_m = out.min_ego_clearance_m.min(d);
        }
        for (_, _, d) in world.actor_clearances(1.0) {
            out.min_actor_clearance_m = out.min_actor_clearance_m.min(d);
        }
        for (_, a) in view.present() {
            assert!(
                a.state.x.is_finite() && a.state.z > -1.0,
                "{} fell off: {:?}",
                a.id,
                a.state
            );
        }
        for i in world.remove_departed(&view) {
            out.left.push((i, view.t_s));
        }
    }
    out.speeds = view.present().map(|(_, a)| a.state.speed_mps).collect();
    out
}

#[test]
fn idm_actors_stop_behind_a_stopped_ego_and_a_slow_actor() {
    let road = Road::paper();
    // The ego stops at s ≈ 100 m; behind it an actor at 12 m/s, and behind
    // that one another at 12.5 m/s; ahead a slow actor at 3 m/s with a
    // fast one catching up on it.
    let out = drive(
        &road,
        placement("ego", 100.0, -2.0, Direction::Same, 2.0),
        vec![
            placement("F1", 40.0, -2.0, Direction::Same, 12.0),
            placement("F2", 15.0, -2.0, Direction::Same, 12.5),
            placement("S", 250.0, -2.0, Direction::Same, 3.0),
            placement("C", 180.0, -2.0, Direction::Same, 12.0),
        ],
        40.0,
    );
    assert!(
        out.min_ego_clearance_m > 1.0,
        "an actor came within {:.2} m of the stopped ego",
        out.min_ego_clearance_m
    );
    assert!(
        out.min_actor_clearance_m > 1.0,
        "two actors came within {:.2} m",
        out.min_actor_clearance_m
    );
    // F1 and F2 stopped behind the ego; C follows S.
    assert!(
        out.speeds[0] < 0.3 && out.speeds[1] < 0.3,
        "{:?}",
        out.speeds
    );
    assert!(
        (out.speeds[3] - out.speeds[2]).abs() < 0.5,
        "{:?}",
        out.speeds
    );
}

#[test]
fn an_oncoming_actor_brakes_for_a_stopped_ego_in_its_lane() {
    let road = Road::paper();
    let out = drive(
        &road,
        placement("ego", 300.0, 2.0, Direction::Same, 0.0),
        vec![placement("O", 420.0, 2.0, Direction::Opposite, 12.0)],
        30.0,
    );
    assert!(
        out.min_ego_clearance_m > 1.0,
        "{:.2} m",
        out.min_ego_clearance_m
    );
}

#[test]
fn an_actor_at_the_end_of_the_road_leaves_the_world() {
    let road = Road::paper();
    // An oncoming car 40 m from the start of the road at 10 m/s.
    let out = drive(
        &road,
        placement("ego", 700.0, -2.0, Direction::Same, 0.0),
        vec![placement("O", 40.0, 2.0, Direction::Opposite, 10.0)],
        8.0,
    );
    assert_eq!(out.left.len(), 1);
    let (i, t) = out.left[0];
    assert_eq!(i, 0);
    assert!((3.0..5.0).contains(&t), "left at {t} s");
    assert!(out.speeds.is_empty());
}
