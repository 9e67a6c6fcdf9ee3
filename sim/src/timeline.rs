//! The maneuver timeline of a run: each LTP instance's decision, when the
//! ego left its own lane and came back, when it met each actor along s,
//! and when actors left the world.

use planner::ltp::Plan;
use planner::tvapf::Actor;
use roads::{Direction, Road};

use crate::perception::VisibleLane;
use crate::summary::{LtpRecord, PhantomRecord};
use crate::world::WorldView;

#[derive(Debug, Clone, Default)]
pub struct Timeline {
    pub ltp: Vec<LtpRecord>,
    /// When each actor and the ego passed each other along s [s].
    pub met: Vec<crate::summary::ActorTime>,
    /// When the ego's reference point first left its own lane [s].
    pub left_lane_s: Option<f64>,
    /// When it was back in its own lane after that [s].
    pub returned_s: Option<f64>,
    /// Actors that left the world at an end of the road, and when [s].
    pub left_world: Vec<crate::summary::ActorTime>,
    was_ahead: Vec<Option<bool>>,
}

impl Timeline {
    pub fn new(actors: usize) -> Self {
        Self {
            was_ahead: vec![None; actors],
            ..Self::default()
        }
    }

    /// Records an instance; returns its record.
    pub fn on_instance(
        &mut self,
        road: &Road,
        t_s: f64,
        ego: [f64; 4],
        plan: &Plan,
        (known, visible): (&[Actor], &[VisibleLane]),
        trigger: crate::ego::Trigger,
    ) -> &LtpRecord {
        self.ltp.push(LtpRecord {
            t_s,
            trigger,
            maneuver: plan.maneuver,
            status: plan.status,
            winner: plan.winner,
            solve_time_s: plan.time_s,
            known: known.iter().map(|a| a.id.clone()).collect(),
            ego: ego.into(),
            lane_change_in_s: lane_change_in(road, plan),
            visible: visible.to_vec(),
            phantoms: plan
                .actors
                .iter()
                .filter(|a| a.phantom)
                .map(|a| PhantomRecord {
                    id: a.id.clone(),
                    s_m: a.s,
                    d_m: a.d,
                    speed_max_mps: a.limits.speed_max_mps,
                })
                .collect(),
        });
        self.ltp.last().expect("just pushed")
    }

    /// After a physics step: meetings along s and the ego's lane.
    pub fn after_step(&mut self, road: &Road, view: &WorldView) {
        let t = view.t_s;
        let Some(ego) = view.ego.rear else { return };
        for (i, a) in view.present() {
            let Some(r) = a.rear else { continue };
            let ahead = r.s > ego.s;
            if self.was_ahead[i].is_some_and(|w| w != ahead) {
                self.met.push(crate::summary::ActorTime {
                    actor: a.id.clone(),
                    t_s: t,
                });
            }
            self.was_ahead[i] = Some(ahead);
        }
        let home = road
            .cross_section(ego.s)
            .rightmost_lane(Direction::Same, |_| true)
            .copied();
        let in_home = home.is_some_and(|l| l.contains(ego.d));
        if self.left_lane_s.is_none() && !in_home {
            self.left_lane_s = Some(t);
        }
        if self.left_lane_s.is_some() && self.returned_s.is_none() && in_home {
            self.returned_s = Some(t);
        }
    }

    pub fn on_left_world(&mut self, id: &str, t_s: f64) {
        self.left_world.push(crate::summary::ActorTime {
            actor: id.to_string(),
            t_s,
        });
    }
}

/// When `plan` first leaves the ego's own lane (the rightmost lane of its
/// direction at the plan's start), from its start [s]; `None` when it
/// stays in it.
pub fn lane_change_in(road: &Road, plan: &Plan) -> Option<f64> {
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
