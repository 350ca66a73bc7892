//! `strut info`: a summary of any MCAP file.

use std::path::PathBuf;

use clap::Args;

use crate::common::{CmdResult, Outcome, truncation};

/// Arguments of `strut info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// The MCAP file (a strut run or any other MCAP).
    pub file: PathBuf,
    /// A truncated or corrupt file still exits 0 (its intact part is summarised either way).
    #[arg(long)]
    pub allow_truncated: bool,
}

/// Runs `info`.
pub fn run(a: &InfoArgs) -> CmdResult {
    let ins = strut_io::inspect(&a.file)?;
    print!("{ins}");
    if ins.struts.is_empty() {
        println!("note: no strut topics (/S/accel, /S/encoder, …): not a strut-kf run");
    }
    Ok(match &ins.problem {
        Some(p) => truncation(Some(p.to_string()), a.allow_truncated),
        None => Outcome::Ok,
    })
}
