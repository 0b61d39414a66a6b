//! `draisine review LOG.mcap`: the summary of a run from its log, its figures, its channels
//! as CSV, and a clean copy of a log that was cut short.

use std::path::PathBuf;
use std::process::ExitCode;

use draisine_log::{LogReader, repair};
use draisine_review::Review;
use draisine_review::figures;
use draisine_review::review;
use miette::{IntoDiagnostic, WrapErr};

/// Arguments of `draisine review`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The log: an MCAP file written by `draisine sim --log` or `draisine run --log`.
    pub log: PathBuf,
    /// Print the summary as JSON (the keys of the sim summary, and more).
    #[arg(long)]
    pub json: bool,
    /// Write the figures (PNG and SVG) into this directory.
    #[arg(long, value_name = "DIR")]
    pub plots: Option<PathBuf>,
    /// Write one CSV file per channel into this directory.
    #[arg(long, value_name = "DIR")]
    pub csv: Option<PathBuf>,
    /// Write a clean, finished copy of what the log holds (for a log cut short).
    #[arg(long, value_name = "OUT")]
    pub repair: Option<PathBuf>,
}

/// Run the command.
pub fn run(args: Args) -> miette::Result<ExitCode> {
    let log = LogReader::open(&args.log).into_diagnostic()?;
    if !log.recovery.complete {
        eprintln!(
            "warning: {}: {}",
            args.log.display(),
            log.recovery.describe()
        );
    }
    if let Some(out) = &args.repair {
        let (stats, _) = repair(&args.log, out)
            .into_diagnostic()
            .wrap_err("while repairing the log")?;
        eprintln!(
            "wrote {}: {} messages on {} channels, {} attachments, {} metadata records",
            out.display(),
            stats.messages,
            stats.channels,
            stats.attachments,
            stats.metadata
        );
    }
    let summary = Review::of(&log);
    if args.json {
        let text = serde_json::to_string_pretty(&summary).into_diagnostic()?;
        println!("{text}");
    } else {
        print!("{}", summary.to_text());
    }
    if let Some(dir) = &args.plots {
        let files = figures::write_figures(&log, dir)
            .into_diagnostic()
            .wrap_err("while drawing the figures")?;
        eprintln!("wrote {} figure files into {}", files.len(), dir.display());
    }
    if let Some(dir) = &args.csv {
        let files = review::write_csv(&log, dir)
            .into_diagnostic()
            .wrap_err("while writing CSV")?;
        eprintln!("wrote {} CSV files into {}", files.len(), dir.display());
    }
    Ok(ExitCode::SUCCESS)
}
