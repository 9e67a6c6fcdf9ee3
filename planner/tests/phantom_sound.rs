//! Soundness of the phantoms (`planner::phantoms`) as a property: every
//! car hidden beyond the edge of the ego's view (centre beyond the edge,
//! speed within the phantom's range, acceleration within the class
//! limits, any number of them) lies inside the phantom's zone (Eq. 7) at
//! every step, wherever the ego could be by then; in continuous time
//! (simulated at 5 ms).

use planner::phantoms::{phantoms, EgoReach, PhantomConfig, SightLimit, VisibleLane};
use planner::reachable::{ActorLimits, Direction};
use planner::tvapf::{EgoShape, StraightLanes, Tvapf};
use planner::PlannerConfig;
use proptest::prelude::*;

const DT: f64 = 0.5;
const STEPS: usize = 70;
const SUB: usize = 100;
/// The ego's top speed for its reach [m/s].
const EGO_TOP: f64 = 12.5;

fn oncoming_lane(edge: f64) -> VisibleLane {
    VisibleLane {
        lane_id: 1,
        direction: Direction::Opposite,
        d_m: 2.0,
        width_m: 4.0,
        speed_limit_mps: 13.9,
        s_from_m: 0.0,
        s_to_m: edge,
        limit_ahead: SightLimit::Vehicle,
        limit_behind: SightLimit::Range,
    }
}

/// The hidden car's centre at each step, toward −s, accelerating within
/// `limits` with its speed kept in [0, v_max].
fn drive(s0: f64, v0: f64, v_max: f64, limits: &ActorLimits, accels: &[(f64, f64)]) -> Vec<f64> {
    let h = DT / SUB as f64;
    let (mut s, mut v) = (s0, v0);
    let mut out = vec![s];
    for &(a1, split) in accels.iter().take(STEPS) {
        for k in 0..SUB {
            let a = if (k as f64) < split * SUB as f64 {
                a1
            } else {
                -a1
            };
            let a = a.clamp(limits.accel_min_mps2, limits.accel_max_mps2);
            let next = (v + a * h).clamp(0.0, v_max);
            s -= 0.5 * (v + next) * h;
            v = next;
        }
        out.push(s);
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn every_hidden_car_lies_in_the_phantom_zone(
        ego_s in 0.0f64..500.0,
        view in 10.0f64..400.0,
        beyond in 0.0f64..1.0,
        v0_frac in 0.0f64..=1.0,
        accels in prop::collection::vec((-0.9f64..=0.9, 0.0f64..=1.0), STEPS),
    ) {
        let config = PlannerConfig::default();
        let edge = ego_s + view;
        let reach = EgoReach::new(ego_s, config.horizon_s(), EGO_TOP);
        let lane = oncoming_lane(edge);
        let ph = phantoms(&[lane], reach, &PhantomConfig::default());
        prop_assert_eq!(ph.len(), 1);
        let ego = EgoShape::default();
        let field = Tvapf::new(&ph, &ego, &config, &StraightLanes(4.0));
        let zones = &field.actors[0].zones;
        // A sedan-sized car anywhere beyond the edge, within the ego's reach.
        let car_len = 4.5;
        let s0 = edge + beyond * (ego_s + reach.reach_m - edge).max(0.0);
        let v_max = ph[0].limits.speed_max_mps;
        let car = ActorLimits::default();
        let traj = drive(s0, v0_frac * v_max, v_max, &car, &accels);
        let half_ego = 0.5 * (ego.front_m + ego.rear_m);
        for (j, s) in traj.iter().enumerate() {
            let t = j as f64 * DT;
            // Where the ego could be by then: nothing farther matters.
            if s - 0.5 * car_len > ego_s + EGO_TOP * t + ego.front_m {
                continue;
            }
            let z = &zones[j];
            // The hidden car's own zone at its true position: its body
            // grown by the ego's, as the TVAPF grows every actor's.
            let lo = s - 0.5 * (car_len + ego.front_m + ego.rear_m) + 0.5 * (ego.rear_m - ego.front_m);
            let hi = lo + car_len + 2.0 * half_ego;
            prop_assert!(
                z.s_c - z.half_s <= lo + 1e-6 && hi <= z.s_c + z.half_s + 1e-6,
                "step {j}: car at s = {s:.2} ([{lo:.2}, {hi:.2}]) outside the zone [{:.2}, {:.2}]",
                z.s_c - z.half_s,
                z.s_c + z.half_s
            );
            prop_assert!((z.d_o - 2.0).abs() < 1e-12 && z.half_d >= 2.0);
        }
    }
}
