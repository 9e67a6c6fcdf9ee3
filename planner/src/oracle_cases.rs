//! Generated planning instances on the paper's road for the oracle test
//! (`tests/oracle_agreement.rs`) and the cold-instance benchmark: seeded,
//! so a miss can be named by its seed and index and replayed with
//! `tvapf plan` (see [`OracleCase::to_instance`]).
//!
//! Four families, in turn: a slow lead ahead with oncoming traffic at
//! various distances; the same with nothing oncoming; the ego already in
//! the oncoming lane, beside or past the lead (mid-manoeuvre); and a free
//! road with oncoming cars only.

use roads::Direction;
use serde::Serialize;

use crate::instance::{EgoSpec, Instance, RoadRef};
use crate::ltp::EgoInput;
use crate::phantoms::{self, PhantomConfig, SightLimit, VisibleLane};
use crate::tvapf::Actor;

/// One generated instance.
#[derive(Debug, Clone, Serialize)]
pub struct OracleCase {
    /// "family/index".
    pub name: String,
    /// ξ_0 = [s, d, ψ, ν].
    pub ego: [f64; 4],
    pub actors: Vec<Actor>,
}

impl OracleCase {
    pub fn ego_input(&self) -> EgoInput {
        EgoInput::new(self.ego)
    }

    /// As an instance file on the built-in paper road.
    pub fn to_instance(&self) -> Instance {
        let [s, d, psi, v] = self.ego;
        Instance {
            road: RoadRef::Builtin("paper".into()),
            time_s: 0.0,
            ego: EgoSpec {
                s,
                d,
                psi,
                v,
                last_input: [0.0, 0.0],
                urdf: None,
            },
            actors: self.actors.clone(),
            config: Default::default(),
        }
    }
}

/// SplitMix64: a small, well-mixed, dependency-free generator.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [lo, hi).
    fn in_range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Centres of the paper road's lanes [m]: the ego's own and the oncoming.
const HOME_D_M: f64 = -2.0;
const ONCOMING_D_M: f64 = 2.0;

/// `count` instances from `seed`.
pub fn generate(seed: u64, count: usize) -> Vec<OracleCase> {
    let mut rng = Rng(seed);
    (0..count)
        .map(|k| {
            let (family, ego, actors) = match k % 4 {
                0 => lead_with_oncoming(&mut rng, true),
                1 => lead_with_oncoming(&mut rng, false),
                2 => mid_manoeuvre(&mut rng),
                _ => free_road(&mut rng),
            };
            OracleCase {
                name: format!("{family}/{k}"),
                ego,
                actors,
            }
        })
        .collect()
}

fn oncoming(rng: &mut Rng, ego_s: f64, count: usize) -> Vec<Actor> {
    let mut s = ego_s;
    (0..count)
        .map(|i| {
            s += rng.in_range(120.0, 500.0);
            let v = rng.in_range(8.0, 14.0);
            Actor::new(&format!("O{i}"), s, ONCOMING_D_M, v, Direction::Opposite)
        })
        .collect()
}

/// The ego behind a lead at 2–9 m/s; with `oncoming`, one or two cars in
/// the other lane.
fn lead_with_oncoming(rng: &mut Rng, with_oncoming: bool) -> (&'static str, [f64; 4], Vec<Actor>) {
    let s = rng.in_range(50.0, 300.0);
    let v = rng.in_range(5.0, 12.5);
    let gap = rng.in_range(15.0, 150.0);
    let lead_v = rng.in_range(2.0, 9.0);
    let mut actors = vec![Actor::new("L", s + gap, HOME_D_M, lead_v, Direction::Same)];
    let family = if with_oncoming {
        let n = 1 + (rng.next() % 2) as usize;
        actors.extend(oncoming(rng, s + gap, n));
        "lead_oncoming"
    } else {
        "lead_only"
    };
    (family, [s, HOME_D_M, 0.0, v], actors)
}

/// The ego part-way out or fully in the oncoming lane, heading out or
/// back, with the lead beside it or just passed, and maybe a car coming.
fn mid_manoeuvre(rng: &mut Rng) -> (&'static str, [f64; 4], Vec<Actor>) {
    let s = rng.in_range(100.0, 350.0);
    let psi = rng.in_range(-0.06, 0.08);
    let lead_v = rng.in_range(2.0, 7.0);
    let v = rng.in_range(lead_v + 2.0, 12.5);
    // The lead's centre from 8 m ahead to 20 m behind the ego's rear axle;
    // beside it, the ego is clear of it laterally.
    let rel = rng.in_range(-20.0, 8.0);
    let d_min = if rel > -12.0 { 0.3 } else { -1.0 };
    let d = rng.in_range(d_min, ONCOMING_D_M);
    let mut actors = vec![Actor::new("L", s + rel, HOME_D_M, lead_v, Direction::Same)];
    if rng.next().is_multiple_of(2) {
        actors.extend(oncoming(rng, s + 150.0, 1));
    }
    ("mid_manoeuvre", [s, d, psi, v], actors)
}

/// No lead: the ego in its lane with zero to two oncoming cars.
fn free_road(rng: &mut Rng) -> (&'static str, [f64; 4], Vec<Actor>) {
    let s = rng.in_range(50.0, 400.0);
    let v = rng.in_range(4.0, 12.5);
    let n = (rng.next() % 3) as usize;
    let actors = oncoming(rng, s, n);
    ("free_road", [s, HOME_D_M, 0.0, v], actors)
}

/// The case's lead (if it has one) with, instead of its oncoming cars,
/// the oncoming phantom of a view `range_m` long (`phantoms.rs`): the
/// adversarial sweep's situation behind a slow lead, where a car may come
/// from where the view ends at the speed limit.
pub fn with_phantom(case: &OracleCase, range_m: f64) -> Option<OracleCase> {
    let lead = case.actors.iter().find(|a| a.id == "L")?;
    let lane = VisibleLane {
        lane_id: 1,
        direction: Direction::Opposite,
        d_m: ONCOMING_D_M,
        width_m: 4.0,
        speed_limit_mps: 12.5,
        s_from_m: 0.0,
        s_to_m: case.ego[0] + range_m,
        limit_ahead: SightLimit::Range,
        limit_behind: SightLimit::Range,
    };
    let reach = phantoms::EgoReach::new(case.ego[0], 35.0, 12.5);
    let mut actors = vec![lead.clone()];
    actors.extend(phantoms::phantoms(
        &[lane],
        reach,
        &PhantomConfig::default(),
    ));
    Some(OracleCase {
        name: format!("{}+phantom{range_m:.0}", case.name),
        ego: case.ego,
        actors,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_seed_gives_the_same_cases_and_every_case_is_a_valid_instance() {
        let a = generate(7, 40);
        let b = generate(7, 40);
        assert_eq!(
            serde_json::to_string(&a).unwrap(),
            serde_json::to_string(&b).unwrap()
        );
        assert_ne!(
            serde_json::to_string(&a).unwrap(),
            serde_json::to_string(&generate(8, 40)).unwrap()
        );
        for case in &a {
            case.to_instance()
                .resolve(std::path::Path::new("."))
                .unwrap_or_else(|e| panic!("{}: {e}", case.name));
        }
    }
}
