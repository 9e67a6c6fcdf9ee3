//! Soundness of the reachable sets (Eqs. 8–10) as a property: every actor
//! trajectory whose speed stays within the bounds and whose acceleration
//! stays within the class limits lies in [s_min, s_max] at every step, in
//! continuous time (simulated at 5 ms with piecewise-linear speed).

use planner::reachable::{ActorLimits, Direction, ReachableSet, SpeedBounds, V2xIntent};
use proptest::prelude::*;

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
