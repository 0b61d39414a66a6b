//! The command line the table examples share: each example holds a few named tables
//! and prints the one named as its argument, or all of them with no argument.

use std::process::ExitCode;

/// A table: its name on the command line, what it prints, and the function printing it.
pub type Table = (&'static str, &'static str, fn());

/// Print the table named by the first argument, or every table with none; an unknown
/// name lists the tables and fails.
pub fn run(tables: &[Table]) -> ExitCode {
    let which = std::env::args().nth(1);
    let chosen: Vec<&Table> = tables
        .iter()
        .filter(|(name, _, _)| which.as_deref().is_none_or(|w| w == *name))
        .collect();
    if chosen.is_empty() {
        eprintln!(
            "no table named {:?}; the tables:",
            which.unwrap_or_default()
        );
        for (name, what, _) in tables {
            eprintln!("  {name:<16} {what}");
        }
        return ExitCode::from(2);
    }
    for (name, what, print) in chosen {
        println!("== {name}: {what}");
        print();
    }
    ExitCode::SUCCESS
}
