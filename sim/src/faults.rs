//! Injected faults (a scenario's `[faults]`): LTP instances that fail or
//! deliver their plan late, lost or late V2X messages, sensor dropouts and
//! actuator saturation. Every random draw comes from the run's seed, so a
//! faulty run is as reproducible as a clean one.
//!
//! What each fault does to the loop:
//! - a failed LTP instance yields no plan: the ego keeps tracking the plan
//!   in force, whose end continues with the Safe-Stop braking manoeuvre;
//! - a late instance delivers its plan `ltp_late_by_s` after its time
//!   stamp (sync by absolute time takes it over from then on);
//! - a lost V2X message leaves the planner the actor's no-V2X envelope; a
//!   late one is older by `v2x_extra_latency_s`;
//! - during a sensor dropout there are no new detections: the planner gets
//!   the actors of the last percept before it, as they were then;
//! - actuator saturation clamps the ego's acceleration, braking and
//!   steering commands.

use serde::{Deserialize, Serialize};

use crate::rng::Rng;

/// A time window [from_s, to_s) [s].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Window {
    pub from_s: f64,
    pub to_s: f64,
}

impl Window {
    pub fn contains(&self, t_s: f64) -> bool {
        t_s >= self.from_s && t_s < self.to_s
    }
}

/// The ego's actuators limited for a window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Saturation {
    pub from_s: f64,
    pub to_s: f64,
    /// Largest acceleration command passed on [m/s²].
    #[serde(default = "unlimited")]
    pub accel_max_mps2: f64,
    /// Largest braking (magnitude) passed on [m/s²].
    #[serde(default = "unlimited")]
    pub brake_max_mps2: f64,
    /// Largest |steering angle| passed on [rad].
    #[serde(default = "unlimited")]
    pub steer_max_rad: f64,
}

fn unlimited() -> f64 {
    f64::INFINITY
}

/// A scenario's `[faults]`; every field defaults to "no fault".
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FaultConfig {
    /// Probability that an LTP instance yields no plan.
    pub ltp_fail_rate: f64,
    /// Instances (their times [s]) that yield no plan.
    pub ltp_fail_at_s: Vec<f64>,
    /// Probability that an instance's plan arrives late.
    pub ltp_late_rate: f64,
    /// How late [s].
    pub ltp_late_by_s: f64,
    /// Probability that a V2X message is lost.
    pub v2x_loss_rate: f64,
    /// Extra age of every V2X message [s].
    pub v2x_extra_latency_s: f64,
    /// Windows with no new detections.
    pub sensor_dropouts: Vec<Window>,
    /// Windows with the ego's actuators saturated.
    pub actuator_saturation: Vec<Saturation>,
}

impl FaultConfig {
    /// Checks ranges; the error names the field.
    pub fn validate(&self) -> Result<(), String> {
        for (name, p) in [
            ("ltp_fail_rate", self.ltp_fail_rate),
            ("ltp_late_rate", self.ltp_late_rate),
            ("v2x_loss_rate", self.v2x_loss_rate),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(format!("{name}: a probability in [0, 1], got {p}"));
            }
        }
        for (name, v) in [
            ("ltp_late_by_s", self.ltp_late_by_s),
            ("v2x_extra_latency_s", self.v2x_extra_latency_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{name}: must be ≥ 0, got {v}"));
            }
        }
        if let Some(t) = self.ltp_fail_at_s.iter().find(|t| !t.is_finite()) {
            return Err(format!("ltp_fail_at_s: not a time: {t}"));
        }
        let windows = self
            .sensor_dropouts
            .iter()
            .map(|w| ("sensor_dropouts", w.from_s, w.to_s))
            .chain(
                self.actuator_saturation
                    .iter()
                    .map(|w| ("actuator_saturation", w.from_s, w.to_s)),
            );
        for (name, from, to) in windows {
            if !(from.is_finite() && to.is_finite() && from <= to) {
                return Err(format!("{name}: need from_s ≤ to_s, got [{from}, {to}]"));
            }
        }
        for s in &self.actuator_saturation {
            if [s.accel_max_mps2, s.brake_max_mps2, s.steer_max_rad]
                .iter()
                .any(|v| v.is_nan() || *v < 0.0)
            {
                return Err("actuator_saturation: limits must be ≥ 0".into());
            }
        }
        Ok(())
    }

    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }
}

/// How many faults were injected, by kind (in the audit).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, schemars::JsonSchema)]
pub struct FaultCounts {
    pub ltp_failed: usize,
    pub ltp_late: usize,
    pub v2x_lost: usize,
    pub sensor_dropout_instances: usize,
    pub actuator_saturated_steps: usize,
}

impl FaultCounts {
    pub fn total(&self) -> usize {
        self.ltp_failed
            + self.ltp_late
            + self.v2x_lost
            + self.sensor_dropout_instances
            + self.actuator_saturated_steps
    }
}

/// What happens to one LTP instance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InstanceFault {
    None,
    Failed,
    /// Its plan arrives this much later [s].
    Late(f64),
}

/// The faults of a running loop: the config and its random stream.
#[derive(Debug, Clone)]
pub struct Faults {
    pub config: FaultConfig,
    rng: Rng,
    pub counts: FaultCounts,
}

impl Faults {
    pub fn new(config: FaultConfig, seed: u64) -> Self {
        Self {
            config,
            rng: Rng::stream(seed, "faults"),
            counts: FaultCounts::default(),
        }
    }

    /// The fate of the instance at `t_s` (one draw per instance).
    pub fn instance(&mut self, t_s: f64, period_s: f64) -> InstanceFault {
        let c = &self.config;
        let listed = c
            .ltp_fail_at_s
            .iter()
            .any(|&at| (at - t_s).abs() < 0.5 * period_s.min(1.0));
        let (fail, late) = (
            self.rng.chance(c.ltp_fail_rate),
            self.rng.chance(c.ltp_late_rate),
        );
        if listed || fail {
            self.counts.ltp_failed += 1;
            InstanceFault::Failed
        } else if late && c.ltp_late_by_s > 0.0 {
            self.counts.ltp_late += 1;
            InstanceFault::Late(c.ltp_late_by_s)
        } else {
            InstanceFault::None
        }
    }

    /// Whether a V2X message sent now is lost.
    pub fn v2x_lost(&mut self) -> bool {
        let lost = self.rng.chance(self.config.v2x_loss_rate);
        self.counts.v2x_lost += usize::from(lost);
        lost
    }

    /// Whether the sensor sees nothing new at `t_s`.
    pub fn sensor_dropout(&mut self, t_s: f64) -> bool {
        let out = self.config.sensor_dropouts.iter().any(|w| w.contains(t_s));
        self.counts.sensor_dropout_instances += usize::from(out);
        out
    }

    /// The ego's command after the actuators' saturation at `t_s`.
    pub fn saturate(&mut self, t_s: f64, mut command: plant::Command) -> plant::Command {
        let Some(s) = self
            .config
            .actuator_saturation
            .iter()
            .find(|w| t_s >= w.from_s && t_s < w.to_s)
        else {
            return command;
        };
        self.counts.actuator_saturated_steps += 1;
        command.accel_mps2 = command
            .accel_mps2
            .clamp(-s.brake_max_mps2, s.accel_max_mps2);
        command.steer_rad = command.steer_rad.clamp(-s.steer_max_rad, s.steer_max_rad);
        command
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn listed_and_random_faults_are_reproducible() {
        let config = FaultConfig {
            ltp_fail_rate: 0.3,
            ltp_fail_at_s: vec![10.0],
            v2x_loss_rate: 0.5,
            ..FaultConfig::default()
        };
        config.validate().unwrap();
        let run = |seed| {
            let mut f = Faults::new(config.clone(), seed);
            let fates: Vec<_> = (0..40).map(|k| f.instance(k as f64 * 5.0, 5.0)).collect();
            (fates, f.counts)
        };
        let (a, counts) = run(1);
        assert_eq!(a, run(1).0, "same seed, same faults");
        assert_eq!(a[2], InstanceFault::Failed, "the listed instance at 10 s");
        assert!((5..=25).contains(&counts.ltp_failed), "{counts:?}");
        let bad = FaultConfig {
            ltp_fail_rate: 1.5,
            ..FaultConfig::default()
        };
        assert!(bad.validate().unwrap_err().contains("ltp_fail_rate"));
    }

    #[test]
    fn saturation_clamps_inside_its_window() {
        let mut f = Faults::new(
            FaultConfig {
                actuator_saturation: vec![Saturation {
                    from_s: 1.0,
                    to_s: 2.0,
                    accel_max_mps2: 0.5,
                    brake_max_mps2: 1.0,
                    steer_max_rad: 0.1,
                }],
                ..FaultConfig::default()
            },
            0,
        );
        let cmd = plant::Command {
            accel_mps2: -3.0,
            steer_rad: 0.3,
        };
        assert_eq!(f.saturate(0.5, cmd), cmd);
        let c = f.saturate(1.5, cmd);
        assert_eq!((c.accel_mps2, c.steer_rad), (-1.0, 0.1));
        assert_eq!(f.counts.actuator_saturated_steps, 1);
    }
}
