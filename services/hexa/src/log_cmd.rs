//! `hexa log`: look into a log and repair a damaged one.

use clap::{Args, Subcommand};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The `hexa log` subcommands.
#[derive(Debug, Subcommand)]
pub enum LogCommand {
    /// Say whether a log is complete and what it holds (messages per channel, unreadable
    /// messages, metadata records). Exit 0 when complete, 3 when truncated or damaged.
    Info(InfoArgs),
    /// Rewrite a damaged log (a killed logger's, or a cut file) as a complete MCAP file:
    /// every whole message up to the damage, with its channels, schemas and metadata, and a
    /// summary with indexes.
    Recover(RecoverArgs),
}

/// `hexa log info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// The MCAP log.
    pub log: PathBuf,
}

/// `hexa log recover`.
#[derive(Debug, Args)]
pub struct RecoverArgs {
    /// The damaged MCAP log.
    pub log: PathBuf,
    /// Where to write the complete file (default: `<stem>-recovered.mcap` beside the input).
    #[arg(short, long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

/// Runs a `hexa log` subcommand.
pub fn run(cmd: &LogCommand) -> anyhow::Result<ExitCode> {
    match cmd {
        LogCommand::Info(a) => info(&a.log),
        LogCommand::Recover(a) => {
            let out = a.out.clone().unwrap_or_else(|| recovered_path(&a.log));
            if out == a.log {
                anyhow::bail!("--out: {} is the input itself", out.display());
            }
            let r = hexa_log::recover(&a.log, &out)?;
            let why = if r.was_complete {
                "it was complete already"
            } else if r.stopped_at_damage {
                "read up to the first damaged record"
            } else {
                "it had no summary (its writer was killed after a flush)"
            };
            println!(
                "log recover: {} → {}: {} messages on {} channels, {} metadata records ({why})",
                a.log.display(),
                out.display(),
                r.messages,
                r.channels,
                r.metadata
            );
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn info(path: &Path) -> anyhow::Result<ExitCode> {
    let log = hexa_log::read_log(path)?;
    let total: u64 = log.counts.values().sum();
    let status = if log.complete {
        "complete"
    } else {
        "truncated: no summary (its writer was killed, or the file was cut); `hexa log recover` rewrites it"
    };
    println!("{}: {status}", path.display());
    println!("{total} messages, {} unreadable", log.unreadable);
    for (channel, n) in &log.counts {
        println!("  {n:>8}  {channel}");
    }
    if !log.metadata.is_empty() {
        let names: Vec<&str> = log.metadata.keys().map(String::as_str).collect();
        println!("metadata: {}", names.join(", "));
    }
    Ok(if log.complete && log.unreadable == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    })
}

fn recovered_path(log: &Path) -> PathBuf {
    let stem = log
        .file_stem()
        .map_or_else(|| "log".into(), |s| s.to_string_lossy().into_owned());
    log.with_file_name(format!("{stem}-recovered.mcap"))
}
