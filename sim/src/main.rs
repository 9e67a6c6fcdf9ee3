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
        /// A built-in road instead of a file: paper, paper_curved, highway.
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
    print!("{}", summary.one_screen());
    println!("audit         {}", target.display());
    if summary.audit.pass {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}
