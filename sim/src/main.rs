//! `tvapf`: the command-line front end of the tvapf workspace.
//!
//! Exit codes: 0 success, 2 bad input (unreadable or invalid files,
//! unknown names, an output folder another run holds), 1 for runs that are
//! not safe (with --strict: not safe and comfortable) or that stop on an
//! error, 130 for a run interrupted by SIGINT (Ctrl-C) and 143 by SIGTERM
//! (its recording is closed either way).

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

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
        /// Solve it with the exhaustive reference mode (the oracle: the
        /// same problem from a grid of many more guesses, slow) and list
        /// every candidate.
        #[arg(long)]
        exhaustive: bool,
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
        /// Also serve the run's topics on a Foxglove WebSocket server while
        /// it runs, paced at real time (see --live-speed).
        #[arg(long)]
        live: bool,
        /// Address for --live (loopback by default).
        #[arg(
            long,
            value_name = "HOST",
            default_value = "127.0.0.1",
            requires = "live"
        )]
        live_host: String,
        /// Port for --live (0 picks a free one).
        #[arg(long, value_name = "PORT", default_value_t = 8765, requires = "live")]
        live_port: u16,
        /// Simulated seconds per wall second for --live.
        #[arg(long, value_name = "FACTOR", default_value_t = 1.0, requires = "live")]
        live_speed: f64,
        /// With --live: after the run (and its outputs), keep serving its
        /// final state until Ctrl-C, for a viewer that connects late.
        #[arg(long, requires = "live")]
        live_hold: bool,
        /// Exit 1 when the run is not comfortable too (by default only an
        /// unsafe run exits 1).
        #[arg(long)]
        strict: bool,
        /// Also write every LTP instance of the run into DIR/instances/ as
        /// a `tvapf plan` file (replayed cold: without the previous plan).
        #[arg(long)]
        instances: bool,
    },
    /// Rebuild DIR/report.html from the recording DIR/run.mcap (exits 2 for
    /// a file that is not a tvapf recording or has no outcome).
    Report {
        /// A run's output directory.
        dir: PathBuf,
    },
    /// Run the cases of a sweep spec (see the README) on every core and
    /// write DIR/sweep.json and DIR/sweep.html; `sweep merge` joins shards.
    Sweep(SweepArgs),
}

#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
struct SweepArgs {
    #[command(subcommand)]
    merge: Option<SweepCommand>,
    /// The sweep spec (TOML).
    spec: Option<PathBuf>,
    /// The sweep's folder (with --case: that case's run folder).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Re-run one case with its full recording and report.
    #[arg(long, value_name = "ID")]
    case: Option<String>,
    /// Run only the cases whose index % N == I.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Cases run at once (default: the number of cores).
    #[arg(long, value_name = "J")]
    jobs: Option<usize>,
    /// Skip the cases already in DIR.
    #[arg(long)]
    resume: bool,
    /// Keep the recording and report of failing cases, or of all.
    #[arg(long, value_name = "WHICH", value_parser = ["failing", "all"])]
    keep_recordings: Option<String>,
    /// Internal: run one case in this process and write its result.
    #[arg(long, hide = true, requires = "case")]
    worker: bool,
    /// Internal, with --worker: with its recording.
    #[arg(long, hide = true, requires = "worker")]
    record: bool,
}

#[derive(Subcommand)]
enum SweepCommand {
    /// Join the folders of a sweep's shards into one.
    Merge {
        /// The shards' folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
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
        Command::Run {
            scenario,
            out,
            live,
            live_host,
            live_port,
            live_speed,
            live_hold,
            strict,
            instances,
        } => {
            if live && !(live_speed.is_finite() && live_speed > 0.0) {
                eprintln!("tvapf run: --live-speed: must be positive");
                return ExitCode::from(2);
            }
            let live = live.then_some(sim::outputs::LiveOptions {
                host: live_host,
                port: live_port,
                speed: live_speed,
                hold: live_hold,
            });
            let options = sim::outputs::RunOptions { live, instances };
            run(scenario, out, options, strict)
        }
        Command::Report { dir } => report(&dir),
        Command::Sweep(args) => match sweep(args) {
            Ok(code) => ExitCode::from(code),
            Err(e) => {
                eprintln!("tvapf sweep: {e}");
                ExitCode::from(e.exit_code())
            }
        },
        Command::Plan {
            instance,
            exhaustive,
        } => {
            let loaded = match planner::instance::Instance::load(&instance) {
                Ok(l) => l,
                Err(e) => {
                    eprintln!("tvapf plan: {e}");
                    return ExitCode::from(2);
                }
            };
            let mut ltp = match planner::ltp::Ltp::new(loaded.config.clone()) {
                Ok(l) => l,
                Err(e) => {
                    eprintln!("tvapf plan: {}: {e}", instance.display());
                    return ExitCode::from(2);
                }
            };
            let (l, t) = (&loaded, loaded.time_s);
            let json = if exhaustive {
                let options = planner::ltp::exhaustive::ExhaustiveOptions::default();
                ltp.plan_exhaustive(&l.road, &l.ego, &l.actors, t, &options)
                    .map(|o| planner::instance::PlanOutput::exhaustive(&o).to_json())
            } else {
                ltp.plan(&l.road, &l.ego, &l.actors, t)
                    .map(|plan| planner::instance::PlanOutput::new(&plan).to_json())
            };
            match json {
                Ok(json) => {
                    println!("{json}");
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

#[cfg(feature = "media")]
fn report(dir: &std::path::Path) -> ExitCode {
    match sim::report::write(dir) {
        Ok(path) => {
            println!("report        {}", path.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("tvapf report: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

#[cfg(not(feature = "media"))]
fn report(_dir: &std::path::Path) -> ExitCode {
    eprintln!("tvapf report: this tvapf was built without the `media` feature");
    ExitCode::from(2)
}

fn run(
    scenario: Option<PathBuf>,
    out: Option<PathBuf>,
    options: sim::outputs::RunOptions,
    strict: bool,
) -> ExitCode {
    match run_scenario(scenario, out, options) {
        Ok(audit) => ExitCode::from(verdict_code(&audit, strict)),
        Err(e) => {
            eprintln!("tvapf run: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

/// 1 for an unsafe run (or, `strict`, one that is not comfortable too).
fn verdict_code(a: &sim::audit::Audit, strict: bool) -> u8 {
    u8::from(!a.safe || (strict && !a.pass))
}

/// `tvapf run`: the audit, or why the run could not be done.
fn run_scenario(
    scenario: Option<PathBuf>,
    out: Option<PathBuf>,
    options: sim::outputs::RunOptions,
) -> Result<sim::audit::Audit, sim::Error> {
    let path = scenario.unwrap_or_else(|| {
        let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper_overtake.toml");
        p.canonicalize().unwrap_or(p)
    });
    let sc = sim::scenario::Scenario::load(&path)?;
    let dir = out.unwrap_or_else(|| default_dir(&sc.name));
    let dir = sim::run_dir::RunDir::lock(&dir)?;
    let stop = stop_on_signals();
    eprintln!(
        "tvapf run: {} ({} s simulated)",
        path.display(),
        sc.duration_s
    );
    let out = sim::outputs::run(&sc, &path, &dir, options, stop)?;
    print!("{}", out.summary.one_screen());
    println!("audit         {}", out.audit.display());
    if let Some(m) = &out.recording {
        println!("recording     {}", m.display());
    }
    if let Some(r) = &out.report {
        println!("report        {}", r.display());
    }
    if let Some(i) = &out.instances {
        println!("instances     {}", i.display());
    }
    Ok(out.summary.audit)
}

/// `out/<name>`, with the name made one plain folder name (said when that
/// changed it): a scenario's name never writes outside `out/`.
fn default_dir(name: &str) -> PathBuf {
    let dir = sim::run_dir::default_dir(name);
    if sim::run_dir::folder_name(name) != name {
        eprintln!(
            "tvapf run: the scenario name {name:?} is not a plain folder name; writing to {}",
            dir.display()
        );
    }
    dir
}

/// The flag SIGINT and SIGTERM set: the run stops at its next step and
/// closes its recording.
fn stop_on_signals() -> Arc<AtomicBool> {
    let stop = Arc::new(AtomicBool::new(false));
    if let Err(e) = sim::signals::install(&stop) {
        eprintln!("tvapf: no SIGINT/SIGTERM handler ({e}); a signal leaves partial outputs");
    }
    stop
}

/// `tvapf sweep`: the exit code, or why it could not run.
fn sweep(a: SweepArgs) -> Result<u8, sim::Error> {
    use sim::sweep::{runner, spec::Spec, summary};
    let bad = |field: &str, message: &str| sim::Error::Scenario {
        path: a.spec.clone().unwrap_or_default(),
        line: None,
        field: field.into(),
        message: message.into(),
    };
    if let Some(SweepCommand::Merge { dirs, out }) = &a.merge {
        let merged = summary::merge(dirs, out)?;
        print!("{}", merged.one_screen());
        println!("results       {}", out.join(summary::SWEEP_FILE).display());
        return Ok(0);
    }
    let spec_path = a
        .spec
        .clone()
        .ok_or_else(|| bad("SPEC", "give a sweep spec"))?;
    let out = a
        .out
        .clone()
        .ok_or_else(|| bad("--out", "give the sweep's folder"))?;
    let spec = Spec::load(&spec_path)?;
    if let Some(id) = &a.case {
        if a.worker {
            sim::sweep::worker(&spec, id, &out, a.record)?;
            return Ok(0);
        }
        let o = sim::sweep::rerun(&spec, id, &out, stop_on_signals())?;
        print!("{}", o.summary.one_screen());
        println!("audit         {}", o.audit.display());
        for p in o.recording.iter().chain(&o.report) {
            println!("output        {}", p.display());
        }
        return Ok(verdict_code(&o.summary.audit, false));
    }
    let shard = match &a.shard {
        None => None,
        Some(s) => Some(parse_shard(s).ok_or_else(|| bad("--shard", "I/N with 0 ≤ I < N"))?),
    };
    let keep = match a.keep_recordings.as_deref() {
        Some("failing") => runner::Keep::Failing,
        Some("all") => runner::Keep::All,
        _ => runner::Keep::None,
    };
    let exe = std::env::current_exe().map_err(|e| sim::Error::Io {
        path: "tvapf".into(),
        source: e,
    })?;
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let started = std::time::Instant::now();
    let options = runner::Options {
        jobs,
        shard,
        resume: a.resume,
        keep,
        progress: true,
        exe,
        stop: stop_on_signals(),
    };
    let result = runner::run(&spec, &out, &options)?;
    let wall = started.elapsed().as_secs_f64();
    print!("{}", result.one_screen());
    println!(
        "time          {:.1} s wall, {:.2} cases/s on {jobs} workers",
        wall,
        result.totals.cases as f64 / wall.max(1e-9)
    );
    println!("results       {}", out.join(summary::SWEEP_FILE).display());
    println!(
        "page          {}",
        out.join(sim::sweep::html::HTML_FILE).display()
    );
    Ok(0)
}

fn parse_shard(s: &str) -> Option<(usize, usize)> {
    let (i, n) = s.split_once('/')?;
    let (i, n): (usize, usize) = (i.trim().parse().ok()?, n.trim().parse().ok()?);
    (n > 0 && i < n).then_some((i, n))
}
