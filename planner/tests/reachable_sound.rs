//! Soundness of the reachable sets (Eqs. 8–10) as a property: every actor
//! trajectory whose speed stays within the bounds and whose acceleration
//! stays within the class limits lies in [s_min, s_max] at every step, in
//! continuous time (simulated at 5 ms with piecewise-linear speed).

use planner::reachable::{ActorLimits, Direction, ReachableSet, SpeedBounds, V2xIntent};
use planner::tvapf::{Actor, ActorRoad, LANE_HEADING_MAX_RAD};
use proptest::prelude::*;
use roads::Road;

const DT: f64 = 0.5;
const STEPS: usize = 70;
const SUB: usize = 100;

/// Drives `accels` (one per 0.5 s step, each held for a random fraction
/// then switched to `accels2`) within the bounds; returns s at each step,
/// or None when the bounds could not be respected.
fn simulate(
    s0: f64,
    v0: f64,
    direction: Direction,
    bounds: &SpeedBounds,
    limits: &ActorLimits,
    accels: &[(f64, f64, f64)],
) -> Option<Vec<f64>> {
    let h = DT / SUB as f64;
    let sign = if direction == Direction::Opposite {
        -1.0
    } else {
        1.0
    };
    let (mut s, mut v) = (s0, v0);
    let mut out = vec![s0];
    for (j, &(a1, a2, split)) in accels.iter().enumerate().take(STEPS) {
        for k in 0..SUB {
            let a = if (k as f64) < split * SUB as f64 {
                a1
            } else {
                a2
            };
            // Time-interpolated speed bounds within the step.
            let f = (k + 1) as f64 / SUB as f64;
            let lo = bounds.lo[j] + f * (bounds.lo[j + 1] - bounds.lo[j]);
            let hi = bounds.hi[j] + f * (bounds.hi[j + 1] - bounds.hi[j]);
            let next = (v + a * h).clamp(lo.min(hi), hi.max(lo));
            let accel = (next - v) / h;
            if accel > limits.accel_max_mps2 + 1e-9 || accel < limits.accel_min_mps2 - 1e-9 {
                return None;
            }
            s += sign * 0.5 * (v + next) * h;
            v = next;
        }
        out.push(s);
    }
    Some(out)
}

fn check(r: &ReachableSet, traj: &[f64]) -> Result<(), TestCaseError> {
    for (j, s) in traj.iter().enumerate() {
        prop_assert!(
            r.contains(j, *s, 1e-9),
            "step {j}: s = {s} outside [{}, {}]",
            r.s_min[j],
            r.s_max[j]
        );
    }
    Ok(())
}

fn accel_sequence() -> impl Strategy<Value = Vec<(f64, f64, f64)>> {
    prop::collection::vec((-0.9f64..=0.9, -0.9f64..=0.9, 0.0f64..=1.0), STEPS)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn envelope_contains_every_admissible_trajectory(
        v0 in 0.0f64..12.5,
        dev in 0.0f64..4.0,
        opposite in any::<bool>(),
        accels in accel_sequence(),
    ) {
        let limits = ActorLimits::default();
        let direction = if opposite { Direction::Opposite } else { Direction::Same };
        let bounds = SpeedBounds::envelope(v0, dev, &limits, STEPS);
        let r = ReachableSet::propagate(200.0, v0, direction, &bounds, &limits, DT);
        // Constant bounds: every acceleration sequence is admissible.
        let traj = simulate(200.0, v0, direction, &bounds, &limits, &accels).expect("admissible");
        check(&r, &traj)?;
    }

    #[test]
    fn v2x_set_contains_every_trajectory_within_the_intent(
        v0 in 2.0f64..10.0,
        v1 in 0.0f64..12.5,
        t1 in 1.0f64..30.0,
        age in 0.0f64..1.0,
        accels in accel_sequence(),
    ) {
        let limits = ActorLimits::default();
        let intent = V2xIntent { age_s: age, speed_profile: vec![[0.0, v0], [t1, v1]] };
        let Some(bounds) = SpeedBounds::from_intent(&intent, v0, 0.5, 0.05, &limits, DT, STEPS) else {
            return Ok(());
        };
        let r = ReachableSet::propagate(0.0, v0, Direction::Same, &bounds, &limits, DT);
        let traj = simulate(0.0, v0, Direction::Same, &bounds, &limits, &accels);
        // Intents that change speed faster than the actor can follow admit
        // no trajectory; those cases say nothing.
        prop_assume!(traj.is_some());
        check(&r, &traj.unwrap())?;
    }
}

/// On a curved road an actor in a lane at offset d, heading ψ to its lane,
/// moves along Π at ds/dt = v cos ψ / (1 − κ(s) d); with the admissible
/// speed profile driven as in `simulate`, returns s at each step.
#[allow(clippy::too_many_arguments)]
fn simulate_on_road(
    road: &Road,
    s0: f64,
    v0: f64,
    d: f64,
    psi: f64,
    direction: Direction,
    bounds: &SpeedBounds,
    accels: &[(f64, f64, f64)],
) -> Vec<f64> {
    let h = DT / SUB as f64;
    let sign = if direction == Direction::Opposite {
        -1.0
    } else {
        1.0
    };
    let (mut s, mut v) = (s0, v0);
    let mut out = vec![s0];
    for (j, &(a1, a2, split)) in accels.iter().enumerate().take(STEPS) {
        for k in 0..SUB {
            let a = if (k as f64) < split * SUB as f64 {
                a1
            } else {
                a2
            };
            let next = (v + a * h).clamp(bounds.lo[j], bounds.hi[j]);
            let kappa = road.path.curvature(s.clamp(0.0, road.length()));
            s += sign * 0.5 * (v + next) * h * psi.cos() / (1.0 - kappa * d);
            v = next;
        }
        out.push(s);
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// The sets hold on `paper_curved` (R 200 m and R 150 m arcs) in both
    /// lanes, at any offset within the lane and any heading lane keeping
    /// allows, the actor accelerating at its limit or not.
    #[test]
    fn sets_on_a_curved_road_contain_every_admissible_trajectory(
        s0 in 150.0f64..1000.0,
        v0 in 0.0f64..12.5,
        oncoming in any::<bool>(),
        offset in -1.0f64..=1.0,
        psi in -LANE_HEADING_MAX_RAD..=LANE_HEADING_MAX_RAD,
        accels in accel_sequence(),
    ) {
        let road = Road::paper_curved();
        let limits = ActorLimits::default();
        let (direction, lane_d) = if oncoming { (Direction::Opposite, 2.0) } else { (Direction::Same, -2.0) };
        // Anywhere in the lane, the footprint's centre within ±2 m of it.
        let d = lane_d + 1.9 * offset;
        let actor = Actor::new("A", s0, lane_d, v0, direction);
        let bounds = SpeedBounds::envelope(v0, 4.0, &limits, STEPS);
        let r = ReachableSet::propagate_along(s0, v0, direction, &bounds, &limits, DT, &*road.stretch(&actor));
        let traj = simulate_on_road(&road, s0, v0, d, psi, direction, &bounds, &accels);
        for (j, s) in traj.iter().enumerate() {
            prop_assert!(
                r.contains(j, *s, 1e-6),
                "step {j}: s = {s} outside [{}, {}]", r.s_min[j], r.s_max[j]
            );
        }
    }
}

/// Without the lane's stretch the same actor leaves its set on the curve:
/// the property above tests something.
#[test]
fn a_set_that_ignores_the_curve_is_not_sound() {
    let road = Road::paper_curved();
    let limits = ActorLimits::default();
    let bounds = SpeedBounds::envelope(8.0, 4.0, &limits, STEPS);
    // Find where the fast profile on the inside of a curve gets ahead of
    // the straight-road set.
    let worst = (150..1000)
        .step_by(25)
        .map(|s0| {
            let s0 = s0 as f64;
            let flat = ReachableSet::propagate(s0, 8.0, Direction::Same, &bounds, &limits, DT);
            let fast = simulate_on_road(
                &road,
                s0,
                8.0,
                0.0,
                0.0,
                Direction::Same,
                &bounds,
                &vec![(0.9, 0.9, 1.0); STEPS],
            );
            let fast_inner = simulate_on_road(
                &road,
                s0,
                8.0,
                2.0 - 1.9 * 2.0,
                0.0,
                Direction::Same,
                &bounds,
                &vec![(0.9, 0.9, 1.0); STEPS],
            );
            (fast[STEPS].max(fast_inner[STEPS]) - flat.s_max[STEPS]).max(0.0)
        })
        .fold(0.0, f64::max);
    assert!(worst > 0.1, "the curve never stretched the set: {worst} m");
}

/// Measured above its class's maximum speed, an actor keeps its speed as
/// its upper bound: the set never inverts.
#[test]
fn an_actor_above_its_class_speed_never_inverts_its_set() {
    let limits = ActorLimits::default();
    for v in [12.5, 13.0, 15.0, 20.0] {
        let bounds = SpeedBounds::envelope(v, 4.0, &limits, STEPS);
        let r = ReachableSet::propagate(0.0, v, Direction::Opposite, &bounds, &limits, DT);
        for j in 0..=STEPS {
            assert!(r.s_min[j] <= r.s_max[j] + 1e-12, "v = {v}, step {j}");
        }
        let fast = simulate(
            0.0,
            v,
            Direction::Opposite,
            &bounds,
            &limits,
            &vec![(0.0, 0.0, 1.0); STEPS],
        )
        .unwrap();
        assert!(
            r.contains(STEPS, fast[STEPS], 1e-6),
            "v = {v}: holding its speed leaves the set"
        );
    }
}

/// The extreme trajectories themselves are admissible and reach the
/// bounds: the sets are tight, not just sound.
#[test]
fn sets_are_tight() {
    let limits = ActorLimits::default();
    let bounds = SpeedBounds::envelope(6.0, 3.0, &limits, STEPS);
    let r = ReachableSet::propagate(0.0, 6.0, Direction::Same, &bounds, &limits, DT);
    let fast = simulate(
        0.0,
        6.0,
        Direction::Same,
        &bounds,
        &limits,
        &vec![(0.9, 0.9, 1.0); STEPS],
    )
    .unwrap();
    let slow = simulate(
        0.0,
        6.0,
        Direction::Same,
        &bounds,
        &limits,
        &vec![(-0.9, -0.9, 1.0); STEPS],
    )
    .unwrap();
    assert!(
        (fast[STEPS] - r.s_max[STEPS]).abs() < 1e-3,
        "{} vs {}",
        fast[STEPS],
        r.s_max[STEPS]
    );
    assert!(
        (slow[STEPS] - r.s_min[STEPS]).abs() < 1e-3,
        "{} vs {}",
        slow[STEPS],
        r.s_min[STEPS]
    );
}
