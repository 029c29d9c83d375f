//! `stair`: the one command-line entry point of the STAIR grasping stack.

mod bench;
mod bus;
mod demo_cmd;
mod eval_locate;
mod launch;
mod log_dump;
mod netns;
mod node_cmd;
mod plan_cmd;
mod replay_cmd;
mod sim_cmd;
mod spy;
mod synth_cmd;
mod train_cmd;

use anyhow::Result;
use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "stair",
    version,
    about = "STAIR grasping stack: robotic grasping of novel objects from images"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The simulator standing in for STAIR 1 or STAIR 2 on the bus (or, with
    /// --pick, a scripted pick judged as in Sec. 6).
    Sim(sim_cmd::SimArgs),
    /// Read LCM log files.
    Log {
        #[command(subcommand)]
        command: LogCommand,
    },
    /// Render the synthetic training set (Sec. 3.2): labelled images of the
    /// training classes. Rerunning with the same arguments resumes.
    Synth(synth_cmd::SynthArgs),
    /// Fit the grasp-point model (Eq. 2 and the Appendix's orientation) on a
    /// `stair synth` dataset; prints held-out metrics at the end.
    Train(train_cmd::TrainArgs),
    /// The 3-D grasp point end to end on rendered multi-view scenes of the
    /// training classes (Sec. 3.4-3.5): detector on every view, the counting
    /// algorithm, error of the best point against the labels, per class.
    EvalLocate(eval_locate::EvalLocateArgs),
    /// Patch-level metrics of a model on a dataset (balanced accuracy as in
    /// Sec. 6.1, precision/recall, ROC AUC, orientation within 30 degrees), per class.
    Eval(train_cmd::EvalArgs),
    /// Find grasp points in images: writes each image's probability heat map
    /// with the best candidates marked, and prints the candidates as JSON.
    Detect(train_cmd::DetectArgs),
    /// The main job: the whole stack as separate processes over LCM picking
    /// up objects in the simulator; prints a table like the paper's Table 1
    /// and writes snapshots and a JSON report.
    Demo(demo_cmd::DemoArgs),
    /// Re-run the detector and the locator on a recorded log (`stair demo
    /// --record`) and check that they reproduce the logged candidates and
    /// hypotheses bit for bit; exit status 1 on any difference or damage.
    Replay(replay_cmd::ReplayArgs),
    /// Start the processes of a launch file, prefix their logs, restart
    /// those configured to, stop them all on Ctrl-C.
    Launch(launch::LaunchArgs),
    /// Plan a pick (Sec. 5): hand pose, IK, PRM to the pre-grasp, straight
    /// approach and lift; prints the trajectories and writes a picture.
    Plan(plan_cmd::PlanArgs),
    /// Run one of the stack's processes (nodes) on the LCM bus.
    Node {
        #[command(subcommand)]
        command: node_cmd::NodeCommand,
    },
    /// Start Debian's lcm-spy with the stair message types on its classpath.
    Spy(spy::SpyArgs),
    /// Benchmarks that print figures (medians, ratios against a baseline run
    /// in the same process).
    Bench {
        #[command(subcommand)]
        command: BenchCommand,
    },
    /// Checks of the LCM bus between processes.
    Bus {
        #[command(subcommand)]
        command: BusCommand,
    },
    /// Run a command inside a fresh private network namespace that has only a
    /// loopback interface with multicast routed to it, so LCM udpm traffic
    /// never leaves it (needs root).
    Netns {
        /// The command and its arguments.
        #[arg(required = true, trailing_var_arg = true, allow_hyphen_values = true)]
        command: Vec<String>,
    },
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Codec throughput and udpm round-trip latency, Rust binding vs C.
    Bus(bench::BusArgs),
    /// Simulator speed: physics against real time, the 30 s hold, camera frames.
    Sim(sim_cmd::BenchSimArgs),
}

#[derive(Subcommand)]
enum BusCommand {
    /// Two processes in a private network namespace exchange images over
    /// udpm; reports what arrived (exit status 1 if anything was lost).
    Check(bus::CheckArgs),
    /// Publish messages given as JSON lines ({"channel", "type", "message"}).
    Publish(bus::PublishArgs),
    /// Print the messages on the bus as JSON lines, like `stair log dump`.
    Listen(bus::ListenArgs),
    /// The receiving process of `check` (started by it).
    #[command(hide = true)]
    Receive(bus::CheckArgs),
}

#[derive(Subcommand)]
enum LogCommand {
    /// Print each event as one JSON object per line:
    /// {"channel", "utime", "type", "message"}. Events of unknown types are
    /// listed with their fingerprint and raw bytes. A damaged log is read
    /// around the damage, which is reported on stderr; the exit status is
    /// then 1.
    Dump {
        /// The log file (as written by lcm-logger).
        file: PathBuf,
        /// Only events whose channel matches this regular expression (anchored).
        #[arg(long)]
        channel: Option<String>,
    },
}

fn main() -> std::process::ExitCode {
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        // A reader that stopped reading (`stair log dump ... | head`) is not
        // an error of ours: stop quietly, as Unix filters do.
        Err(e) if is_broken_pipe(&e) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("Error: {e:?}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|cause| {
        let kind = cause
            .downcast_ref::<std::io::Error>()
            .map(std::io::Error::kind)
            .or_else(|| cause.downcast_ref::<serde_json::Error>()?.io_error_kind());
        kind == Some(std::io::ErrorKind::BrokenPipe)
    })
}

fn run() -> Result<()> {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        // Colour codes only for a person at a terminal, not in piped logs.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("STAIR_LOG")
                .unwrap_or_else(|_| "info".into()),
        )
        .init();
    let cli = Cli::parse();
    match cli.command {
        Command::Log {
            command: LogCommand::Dump { file, channel },
        } => {
            let summary = log_dump::dump(&file, channel.as_deref(), &mut std::io::stdout().lock())?;
            if summary.damaged_regions > 0 {
                std::process::exit(1);
            }
            Ok(())
        }
        Command::Bench {
            command: BenchCommand::Bus(args),
        } => bench::bus(&args),
        Command::Bench {
            command: BenchCommand::Sim(args),
        } => sim_cmd::bench(&args),
        Command::Sim(args) => sim_cmd::run(&args),
        Command::Bus {
            command: BusCommand::Check(args),
        } => bus::check(&args),
        Command::Bus {
            command: BusCommand::Receive(args),
        } => bus::receive(&args),
        Command::Bus {
            command: BusCommand::Publish(args),
        } => bus::publish(&args),
        Command::Bus {
            command: BusCommand::Listen(args),
        } => bus::listen(&args),
        Command::Spy(args) => spy::run_spy(&args),
        Command::Node { command } => node_cmd::run(&command),
        Command::Plan(args) => plan_cmd::run(&args),
        Command::Demo(args) => demo_cmd::run_demo(&args),
        Command::Launch(args) => launch::run(&args),
        Command::Replay(args) => replay_cmd::run(&args),
        Command::Synth(args) => synth_cmd::run(&args),
        Command::Train(args) => train_cmd::train(&args),
        Command::Eval(args) => train_cmd::eval(&args),
        Command::EvalLocate(args) => eval_locate::run(&args),
        Command::Detect(args) => train_cmd::detect(&args),
        Command::Netns { command } => netns::exec_isolated(&command),
    }
}
