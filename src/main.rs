//! `draisine`: plan, dry-run, execute and review missions of an unmanned bicycle robot
//! with a balancer. This binary only parses arguments and wires the crates together.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;

/// Plan, dry-run, execute and review missions of an unmanned bicycle robot with a balancer.
#[derive(Debug, Parser)]
#[command(name = "draisine", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Model tools: linearisation, eigenvalues, zero-input responses.
    #[command(subcommand)]
    Model(cmd::model::ModelCommand),
    /// Load and check a mission without running it.
    Validate(cmd::validate::Args),
    /// Print a mission's compiled automaton (text, or DOT for Graphviz).
    Graph(cmd::graph::Args),
    /// Dry-run a mission on the built-in simulator.
    Sim(cmd::sim::Args),
    /// Monte Carlo dry runs: the robot's parameters drawn over their ranges, the scenario by seed.
    Sweep(cmd::sweep::Args),
    /// Run a mission on the robot (over SocketCAN) or on the emulated robot.
    Run(cmd::run::Args),
    /// Draw a mission's planned path in the plane (PNG, optionally SVG), before any run.
    Plot(cmd::plot::Args),
    /// Review a mission log: summary, plots, CSV export.
    Review(cmd::review::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Model(c) => cmd::model::run(c),
        Command::Validate(a) => cmd::validate::run(a),
        Command::Graph(a) => cmd::graph::run(a),
        Command::Sim(a) => cmd::sim::run(a),
        Command::Sweep(a) => cmd::sweep::run(a),
        Command::Run(a) => cmd::run::run(a),
        Command::Plot(a) => cmd::plot::run(a),
        Command::Review(a) => cmd::review::run(a),
    };
    match result {
        Ok(code) => code,
        Err(report) => {
            eprintln!("{report:?}");
            ExitCode::FAILURE
        }
    }
}
