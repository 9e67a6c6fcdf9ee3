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
    }
}
