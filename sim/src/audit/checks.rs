//! The verdict as a list of checks: each says what was measured, the
//! threshold it is held to and how, and whether it passed, so a reader of
//! `audit.json` sees why `pass` is what it is.

use schemars::JsonSchema;
use serde::Serialize;

use super::{Audit, CONTACT_TOLERANCE_M, DEPARTURE_TOLERANCE_M};

/// Which half of the verdict a check belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum CheckGroup {
    Safety,
    Comfort,
}

/// How the measured value must relate to the threshold to pass.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Relation {
    /// measured ≤ threshold.
    AtMost,
    /// measured ≥ threshold.
    AtLeast,
    /// measured > threshold.
    Above,
}

/// One check of the verdict.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct Check {
    pub name: String,
    pub group: CheckGroup,
    /// The run's value (`None`: nothing to measure, e.g. the clearance of
    /// a run without actors).
    pub measured: Option<f64>,
    pub threshold: f64,
    pub relation: Relation,
    /// Unit of `measured` and `threshold`.
    pub unit: String,
    pub pass: bool,
    /// Where the threshold comes from and how the value is measured.
    pub basis: String,
    /// The failure as the verdict lists it (empty when it passes).
    pub failure: String,
}

impl Check {
    fn new(
        name: &str,
        group: CheckGroup,
        (measured, relation, threshold, unit): (Option<f64>, Relation, f64, &str),
        basis: String,
        failure: impl FnOnce() -> String,
    ) -> Self {
        let pass = measured.is_none_or(|m| match relation {
            Relation::AtMost => m <= threshold,
            Relation::AtLeast => m >= threshold,
            Relation::Above => m > threshold,
        });
        Self {
            name: name.into(),
            group,
            measured,
            threshold,
            relation,
            unit: unit.into(),
            pass,
            basis,
            failure: if pass { String::new() } else { failure() },
        }
    }
}

/// Every check of the verdict for the audit `a`, with the planner's
/// lateral comfort bound and the margin on Table 1's limits.
pub(super) fn all(a: &Audit, lateral_limit_mps2: f64, margin: f64) -> Vec<Check> {
    let mut checks = safety(a);
    checks.extend(comfort(a, lateral_limit_mps2, margin));
    checks
}

/// No ego contact, no zone entry or soundness violation by an actor within
/// its declared bounds, no road departure.
fn safety(a: &Audit) -> Vec<Check> {
    use CheckGroup::Safety;
    let c = &a.collisions;
    let clearance = c.min_clearance_m.is_finite().then_some(c.min_clearance_m);
    let snd = &a.soundness;
    let zones: Vec<_> = a
        .plan_safety
        .zone_entries
        .iter()
        .filter(|z| z.in_bounds)
        .collect();
    let margin = a.road.min_edge_margin_m;
    vec![
        Check::new(
            "ego clearance",
            Safety,
            (clearance, Relation::Above, CONTACT_TOLERANCE_M, "m"),
            format!(
                "the smallest Parry distance between the ego's footprint and an actor's over every physics step; footprints closer than {CONTACT_TOLERANCE_M} m are in contact (Rapier keeps touching bodies a hair apart)"
            ),
            || {
                format!(
                    "collision with {} at {:.2} s",
                    c.first_contact_actor.clone().unwrap_or_default(),
                    c.first_contact_s.unwrap_or(c.min_clearance_t_s)
                )
            },
        ),
        Check::new(
            "reachable-set soundness",
            Safety,
            (Some(snd.violations_in_bounds as f64), Relation::AtMost, 0.0, "violations"),
            "actors within their declared bounds found outside the reachable set an instance predicted for them (Eqs. 8–10), checked at every step of every horizon".into(),
            || {
                let v = snd.violations.iter().find(|v| v.in_bounds);
                v.map_or(String::new(), |v| format!(
                    "{} reachable-set violations by actors within their declared bounds (first: {} at {:.1} s, s = {:.1} m outside [{:.1}, {:.1}] m predicted at {:.1} s)",
                    snd.violations_in_bounds, v.actor, v.t_s, v.s, v.s_min, v.s_max, v.instance_t_s
                ))
            },
        ),
        Check::new(
            "TVAPF zones",
            Safety,
            (Some(zones.len() as f64), Relation::AtMost, 0.0, "entries"),
            "the executed ego's reference point inside a zone (Eq. 7) of an actor within its bounds, predicted by the instance whose plan was executed".into(),
            || {
                let z = zones[0];
                format!(
                    "{} entries into predicted TVAPF zones of actors within their bounds (first: {} at {:.1} s, predicted at {:.1} s)",
                    zones.len(),
                    z.actor,
                    z.t_s,
                    z.instance_t_s
                )
            },
        ),
        Check::new(
            "road edge margin",
            Safety,
            (margin.is_finite().then_some(margin), Relation::AtLeast, -DEPARTURE_TOLERANCE_M, "m"),
            format!("the smallest distance from a corner of the ego's footprint to the carriageway edge under it, every physics step; a corner more than {} m beyond it departs the road", DEPARTURE_TOLERANCE_M),
            || format!("road departure at {:.2} s", a.road.first_departure_s.unwrap_or(0.0)),
        ),
    ]
}

/// Table 1's limits (with the verdict's margin), the planner's lateral
/// comfort bound, the steering rate, and no emergency braking.
fn comfort(a: &Audit, lateral_limit_mps2: f64, margin: f64) -> Vec<Check> {
    let Some(l) = a.comfort.limits else {
        return Vec::new();
    };
    let c = &a.comfort;
    let filtered = format!(
        "the peak of the measured acceleration after a first-order filter of {} s (the raw peak is in comfort)",
        c.accel_filter_tau_s
    );
    let per_step = "the peak over every physics step after the first second".to_string();
    let limits = [
        (
            "longitudinal acceleration",
            c.max_abs_accel_long_filtered_mps2,
            l.accel_max_mps2.max(-l.accel_min_mps2),
            "m/s²",
            "Table 1's",
            filtered.clone(),
        ),
        (
            "jerk",
            c.max_abs_jerk_mps3,
            l.jerk_max_mps3.max(-l.jerk_min_mps3),
            "m/s³",
            "Table 1's",
            "the peak rate of change of the NMPC's acceleration command".into(),
        ),
        (
            "yaw rate",
            c.max_abs_yaw_rate_rps,
            l.yaw_rate_max_rps,
            "rad/s",
            "Table 1's",
            per_step.clone(),
        ),
        (
            "steering angle",
            c.max_abs_steer_rad,
            l.steer_max_rad,
            "rad",
            "Table 1's",
            per_step.clone(),
        ),
        (
            "speed",
            c.max_speed_mps,
            l.speed_max_mps,
            "m/s",
            "Table 1's",
            per_step.clone(),
        ),
        (
            "lateral acceleration",
            c.max_abs_accel_lat_filtered_mps2,
            lateral_limit_mps2,
            "m/s²",
            "the comfort bound",
            filtered,
        ),
        (
            "steering rate",
            c.max_abs_steer_rate_rps,
            l.steer_rate_max_rps,
            "rad/s",
            "the steering's",
            per_step,
        ),
    ];
    let mut checks: Vec<Check> = limits
        .into_iter()
        .map(|(name, v, lim, unit, source, how)| {
            Check::new(
                name,
                CheckGroup::Comfort,
                (Some(v), Relation::AtMost, lim * margin, unit),
                format!(
                    "{source} {lim:.3} {unit} with the verdict's {:.0} % margin; {how}",
                    100.0 * (margin - 1.0)
                ),
                || format!("{name} {v:.3} beyond {source} {lim:.3}"),
            )
        })
        .collect();
    checks.push(Check::new(
        "emergency braking",
        CheckGroup::Comfort,
        (Some(c.emergency_s), Relation::AtMost, 0.0, "s"),
        format!(
            "time with the filtered deceleration beyond Table 1's {:.3} m/s² with the margin",
            -l.accel_min_mps2
        ),
        // Beyond Table 1 is not yet the emergency deceleration: a fallback
        // at the Safe-Stop set's −4 m/s² counts here too.
        || {
            format!(
                "{:.1} s of braking beyond Table 1 ({} fallbacks at the emergency deceleration)",
                c.emergency_s, c.emergency_fallbacks
            )
        },
    ));
    checks
}

/// The metrics' checks the scenario's `[audit]` asks for (safety checks:
/// no time in violation).
pub(super) fn metrics(m: &super::Metrics, config: super::AuditConfig) -> Vec<Check> {
    let mut checks = Vec::new();
    if config.ttc_in_verdict {
        let t = &m.ttc;
        checks.push(Check::new(
            "time to collision",
            CheckGroup::Safety,
            (Some(t.below_threshold_s), Relation::AtMost, 0.0, "s"),
            format!(
                "time with nuPlan's TTC to an actor ahead in the path below {} s (look-ahead {} s); on by `[audit] ttc_in_verdict`",
                t.threshold_s, t.look_ahead_s
            ),
            || {
                let e = &t.episodes[0];
                format!(
                    "TTC {:.2} s to {} at {:.1} s, below {} s for {:.1} s in all",
                    e.worst, e.actor, e.worst_t_s, t.threshold_s, t.below_threshold_s
                )
            },
        ));
    }
    if config.rss_in_verdict {
        for (name, v) in [
            ("RSS longitudinal", &m.rss.longitudinal),
            ("RSS lateral", &m.rss.lateral),
        ] {
            checks.push(Check::new(
                name,
                CheckGroup::Safety,
                (Some(v.time_s), Relation::AtMost, 0.0, "s"),
                "time closer than the RSS safe distance (parameters in metrics.rss.params); on by `[audit] rss_in_verdict`".into(),
                || {
                    let e = &v.episodes[0];
                    format!(
                        "{name}: {:.1} m to {} at {:.1} s against {:.1} m required ({:.1} s in all)",
                        e.worst, e.actor, e.worst_t_s, e.required, v.time_s
                    )
                },
            ));
        }
    }
    checks
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_clean_run_passes_every_check_and_a_contact_fails_one() {
        let mut a = super::super::Auditor::new("t", vehicles::KinematicLimits::paper());
        a.on_clearance(1.0, "L1", 2.5);
        let audit = a.finish(10.0, 1.0);
        assert!(audit.pass);
        assert!(audit.checks.iter().all(|c| c.pass && c.failure.is_empty()));
        assert_eq!(audit.checks.len(), 12);
        let clearance = &audit.checks[0];
        assert_eq!(clearance.measured, Some(2.5));

        let mut a = super::super::Auditor::new("t", vehicles::KinematicLimits::paper());
        a.on_clearance(1.0, "L1", 0.0);
        let audit = a.finish(10.0, 1.0);
        let failed: Vec<_> = audit.checks.iter().filter(|c| !c.pass).collect();
        assert_eq!(failed.len(), 1);
        assert_eq!(failed[0].name, "ego clearance");
        assert_eq!(audit.safety_failures, ["collision with L1 at 1.00 s"]);
        assert!(!audit.safe);
    }

    #[test]
    fn a_run_without_actors_has_nothing_to_measure_and_passes() {
        let a = super::super::Auditor::new("t", vehicles::KinematicLimits::paper());
        let audit = a.finish(10.0, 1.0);
        assert_eq!(audit.checks[0].measured, None);
        assert!(audit.checks[0].pass);
    }

    #[test]
    fn metrics_count_in_the_verdict_only_when_configured() {
        let closing = |config| {
            let mut a = super::super::Auditor::new("t", vehicles::KinematicLimits::paper());
            a.config = config;
            let body = |id: &'static str, s_m: f64, v_s_mps: f64| super::super::metrics::Body {
                id,
                s_m,
                d_m: 0.0,
                v_s_mps,
                v_d_mps: 0.0,
                length_m: 4.5,
                width_m: 1.8,
            };
            // 10 m/s closing from a 5.5 m gap: TTC 0.55 s.
            a.metrics.on_step(
                1.0,
                0.1,
                &body("ego", 0.0, 12.0),
                &[body("L1", 10.0, 2.0)],
                true,
            );
            a.finish(10.0, 1.0)
        };
        let reported = closing(super::super::AuditConfig::default());
        assert!(reported.pass && reported.metrics.ttc.below_threshold_s > 0.0);
        let judged = closing(super::super::AuditConfig {
            ttc_in_verdict: true,
            rss_in_verdict: true,
        });
        assert!(!judged.safe);
        let failed: Vec<&str> = judged
            .checks
            .iter()
            .filter(|c| !c.pass)
            .map(|c| c.name.as_str())
            .collect();
        assert_eq!(failed, ["time to collision", "RSS longitudinal"]);
        assert!(judged.safety_failures[0].starts_with("TTC 0.55 s to L1 at 1.0 s"));
    }
}
