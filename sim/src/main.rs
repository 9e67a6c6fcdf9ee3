//! `tvapf`: the command-line front end of the tvapf workspace.
//!
//! Exit codes: 0 success, 2 bad input (unreadable or invalid files,
//! unknown names), 1 reserved for runs whose audit fails.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "tvapf",
    version,
    about = "Time-Varying APF planner: roads, planning, physics-in-the-loop audits"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Describe a road as JSON: lanes, speed limits, curvature, and the
    /// measured Frenet round-trip error.
    Road {
        /// An OpenDRIVE file.
        #[arg(required_unless_present = "builtin", conflicts_with = "builtin")]
        file: Option<PathBuf>,
        /// The `<road id>` to describe (default: the file's first road).
        #[arg(long = "road", value_name = "ID", requires = "file")]
        road_id: Option<String>,
        /// A built-in road instead of a file: paper, paper_curved.
        #[arg(long, value_name = "NAME")]
        builtin: Option<String>,
    },
    /// Solve one planning instance (a JSON file, see the README) and print
    /// the plan as JSON: status, maneuver, winning hypothesis, cost, timing
    /// and the trajectory.
    Plan {
        /// The instance file.
        instance: PathBuf,
    },
    /// Run a scenario in the closed loop on the physics plant and audit it:
    /// writes DIR/audit.json, prints a summary, exits 0 when the audit
    /// passes and 1 when it found a violation.
    Run {
        /// The scenario file (default: the paper's, scenarios/paper_overtake.toml).
        scenario: Option<PathBuf>,
        /// Where to write the outputs (default: out/<scenario name>).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Road {
            file,
            road_id,
            builtin,
        } => {
            let road = match (file, builtin) {
                (Some(f), _) => {
                    roads::load_road(&f, road_id.as_deref(), roads::ImportOptions::default())
                }
                (None, Some(name)) => roads::Road::builtin(&name),
                (None, None) => unreachable!("clap requires a file or --builtin"),
            };
            match road {
                Ok(road) => {
                    let summary = roads::RoadSummary::of(&road);
                    println!(
                        "{}",
                        serde_json::to_string_pretty(&summary).expect("summary serialises")
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("tvapf road: {e}");
                    ExitCode::from(2)
                }
            }
        }
        Command::Run { scenario, out } => run(scenario, out),
        Command::Plan { instance } => {
            let loaded = match planner::instance::Instance::load(&instance) {
                Ok(l) => l,
                Err(e) => {
                    eprintln!("tvapf plan: {e}");
                    return ExitCode::from(2);
                }
            };
            let mut ltp = match planner::ltp::Ltp::new(loaded.config) {
                Ok(l) => l,
                Err(e) => {
                    eprintln!("tvapf plan: {}: {e}", instance.display());
                    return ExitCode::from(2);
                }
            };
            match ltp.plan(&loaded.road, &loaded.ego, &loaded.actors, loaded.time_s) {
                Ok(plan) => {
                    let out = planner::instance::PlanOutput::new(&plan);
                    println!(
                        "{}",
                        serde_json::to_string_pretty(&out).expect("plan serialises")
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("tvapf plan: {}: {e}", instance.display());
                    ExitCode::from(2)
                }
            }
        }
    }
}

fn run(scenario: Option<PathBuf>, out: Option<PathBuf>) -> ExitCode {
    let path = scenario.unwrap_or_else(|| {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper_overtake.toml")
    });
    let sc = match sim::scenario::Scenario::load(&path) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("tvapf run: {e}");
            return ExitCode::from(2);
        }
    };
    let dir = out.unwrap_or_else(|| PathBuf::from("out").join(&sc.name));
    if let Err(e) = std::fs::create_dir_all(&dir) {
        eprintln!("tvapf run: {}: {e}", dir.display());
        return ExitCode::from(2);
    }
    eprintln!(
        "tvapf run: {} ({} s simulated)",
        path.display(),
        sc.duration_s
    );
    let summary = match sim::closed_loop::run(&sc, true) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("tvapf run: {}: {e}", path.display());
            return ExitCode::from(1);
        }
    };
    // Written to a temporary name and renamed: never a half-written file.
    let target = dir.join("audit.json");
    let tmp = dir.join("audit.json.part");
    let text = serde_json::to_string_pretty(&summary).expect("audit serialises");
    if let Err(e) = std::fs::write(&tmp, text).and_then(|_| std::fs::rename(&tmp, &target)) {
        eprintln!("tvapf run: {}: {e}", target.display());
        return ExitCode::from(2);
    }
    let a = &summary.audit;
    println!("scenario      {}", summary.scenario);
    println!("verdict       {}", if a.pass { "PASS" } else { "FAIL" });
    for f in &a.failures {
        println!("  failed:     {f}");
    }
    println!(
        "collisions    {} (min clearance {:.2} m to {} at {:.1} s)",
        a.collisions.contacts,
        a.collisions.min_clearance_m,
        a.collisions.min_clearance_actor,
        a.collisions.min_clearance_t_s
    );
    println!(
        "soundness     {} checks, {} violations; zones: {} checks, {} entries",
        a.soundness.checks,
        a.soundness.violations.len(),
        a.plan_safety.zone_checks,
        a.plan_safety.zone_entries.len()
    );
    println!(
        "road          min edge margin {:.2} m, {} departure steps",
        a.road.min_edge_margin_m, a.road.departure_steps
    );
    println!(
        "limits        |a_long| {:.2} m/s², |a_lat| {:.2} m/s², |jerk| {:.2} m/s³, |yaw rate| {:.2}°/s, |δ| {:.1}°",
        a.comfort.max_abs_accel_long_mps2,
        a.comfort.max_abs_accel_lat_mps2,
        a.comfort.max_abs_jerk_mps3,
        a.comfort.max_abs_yaw_rate_rps.to_degrees(),
        a.comfort.max_abs_steer_rad.to_degrees()
    );
    println!(
        "tracking      lateral error max {:.3} m, rms {:.3} m",
        a.tracking.max_lateral_error_m, a.tracking.rms_lateral_error_m
    );
    println!(
        "solvers       LTP {} instances ({} fallbacks), median {:.1} ms, max {:.1} ms; NMPC {} steps ({} fallbacks), median {:.2} ms, max {:.2} ms",
        a.solvers.ltp_instances,
        a.solvers.ltp_fallbacks,
        a.solvers.ltp_median_s * 1e3,
        a.solvers.ltp_max_s * 1e3,
        a.solvers.nmpc_steps,
        a.solvers.nmpc_fallbacks,
        a.solvers.nmpc_median_s * 1e3,
        a.solvers.nmpc_max_s * 1e3
    );
    let timeline: Vec<String> = summary
        .ltp
        .iter()
        .map(|r| format!("{:.0}s {:?}", r.t_s, r.maneuver))
        .collect();
    println!("timeline      {}", timeline.join(", "));
    println!(
        "overtake      left the lane at {}, back at {}; passed {:?}",
        summary
            .left_lane_s
            .map_or("-".into(), |t| format!("{t:.1} s")),
        summary
            .returned_s
            .map_or("-".into(), |t| format!("{t:.1} s")),
        summary.passed
    );
    println!(
        "time          {:.1} s simulated in {:.2} s wall: {:.0}x real time",
        a.sim_time_s, a.wall_time_s, a.real_time_factor
    );
    println!("audit         {}", target.display());
    if a.pass {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}
