//! `strut fuse DIR_OR_GLOB... -o OUTDIR/`: many runs, through [`strut_io::fleet`] (which
//! plans the batch, runs it on `--jobs` threads and writes the reports); this prints the
//! progress, the summary table and the failures.

use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use strut_io::app::FuseRequest;
use strut_io::fleet::{self, Batch, FleetOptions, RunResult, RunStatus};

use crate::common::{CliError, CmdResult, Outcome};
use crate::fuse::FuseArgs;

/// Exit code of a batch in which some run did not fuse whole.
pub const EXIT_SOME_FAILED: u8 = 4;

/// Progress of a batch on stderr: a bar on a terminal; with `--progress` elsewhere, one line a
/// finished run; else nothing.
enum Progress {
    Bar(ProgressBar),
    Lines(usize),
    Hidden,
}

impl Progress {
    fn new(total: usize, forced: bool) -> Self {
        if std::io::stderr().is_terminal() {
            let pb = ProgressBar::with_draw_target(
                Some(total as u64),
                ProgressDrawTarget::stderr_with_hz(4),
            );
            pb.set_style(
                ProgressStyle::with_template(
                    "{bar:30} {pos}/{len} runs ({elapsed}, about {eta} left) {msg}",
                )
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            Progress::Bar(pb)
        } else if forced {
            Progress::Lines(total)
        } else {
            Progress::Hidden
        }
    }

    fn done(&self, done: usize, failed: usize, r: &RunResult) {
        let status = r.status.name();
        match self {
            Progress::Bar(pb) => {
                pb.set_position(done as u64);
                if failed > 0 {
                    pb.set_message(format!("({failed} not fused)"));
                }
            }
            Progress::Lines(total) => eprintln!(
                "strut: [{done}/{total}] {status} {}{}",
                r.run.name.display(),
                wall_s(r).map_or_else(String::new, |s| format!(" ({s:.2} s)"))
            ),
            Progress::Hidden => {}
        }
    }

    fn finish(&self) {
        if let Progress::Bar(pb) = self {
            pb.finish_and_clear();
        }
    }
}

/// Wall seconds of a run: its decision (tuning) and its pass.
fn wall_s(r: &RunResult) -> Option<f64> {
    r.outcome
        .as_ref()
        .map(|o| o.resolved.tuning_s + o.elapsed_s)
}

/// Runs a batch: every input planned ([`fleet::plan`]) and fused with `req`'s choices.
pub fn run(a: &FuseArgs, req: FuseRequest) -> CmdResult {
    let plan = fleet::plan(&a.inputs, &a.output)?;
    let mut opts = FleetOptions::new(req);
    if let Some(j) = a.jobs {
        opts.jobs = usize::try_from(j).unwrap_or(usize::MAX);
    }
    if let Some(m) = a.ros.mapping(a.strut.as_deref())? {
        opts.ros2 = Some((m, a.ros.options()));
    }
    let progress = Progress::new(plan.runs.len(), a.progress);
    let mut failed = 0;
    let batch = fleet::run_batch(&plan, &opts, &mut |done, r| {
        if !r.fused(a.allow_truncated) {
            failed += 1;
        }
        progress.done(done, failed, r);
    });
    progress.finish();
    let batch = batch?;
    for r in &batch.results {
        for n in &r.notes {
            eprintln!("strut: note: {}: {n}", r.run.name.display());
        }
    }
    if a.json {
        print_json(a, &batch, opts.jobs);
    } else {
        print_table(&batch, opts.jobs);
    }
    let failed = batch.failed(a.allow_truncated);
    for r in batch.results.iter().filter(|r| !r.fused(a.allow_truncated)) {
        let input = r.run.input.display().to_string();
        let msg = r.message.as_deref().unwrap_or("");
        let at = if msg.contains(&input) {
            String::new()
        } else {
            format!("{input}: ")
        };
        eprintln!("strut: error: {at}{msg} ({})", r.status.name());
    }
    if failed == 0 {
        return Ok(Outcome::Ok);
    }
    Err(CliError {
        code: EXIT_SOME_FAILED,
        msg: format!(
            "{failed} of {} runs did not fuse whole (listed above and in {}); exit code {EXIT_SOME_FAILED}",
            batch.results.len(),
            batch.summary_csv.display()
        ),
    })
}

fn print_json(a: &FuseArgs, b: &Batch, jobs: usize) {
    let obj = serde_json::json!({
        "out_dir": a.output.display().to_string(),
        "summary_csv": b.summary_csv.display().to_string(),
        "jobs": jobs,
        "runs": b.results.len(),
        "failed": b.failed(a.allow_truncated),
        "elapsed_s": b.elapsed_s,
        "reports": b.results.iter().map(|r| r.json.clone()).collect::<Vec<_>>(),
    });
    println!("{obj}");
}

fn print_table(b: &Batch, jobs: usize) {
    let mm = |v: Option<f64>| v.map_or_else(|| "–".to_owned(), |v| format!("{v:.4}"));
    println!("| run | status | position STD (mm) | NIS mean | fixes | gated | s | error |");
    println!("|---|---|---:|---:|---:|---:|---:|---|");
    for r in &b.results {
        let o = r.outcome.as_ref();
        let rep = o.map(|o| &o.report);
        println!(
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            r.run.name.display(),
            r.status.name(),
            mm(rep.and_then(|r| r.position.as_ref()).map(|s| s.std * 1e3)),
            mm(rep.map(|r| r.mean_nis).filter(|v| v.is_finite())),
            rep.map_or_else(|| "–".to_owned(), |r| r.counters.fixes.to_string()),
            rep.map_or_else(|| "–".to_owned(), |r| r.counters.gated.to_string()),
            wall_s(r).map_or_else(|| "–".to_owned(), |s| format!("{s:.2}")),
            r.message.as_deref().unwrap_or("").replace('|', "\\|"),
        );
    }
    let ok = b
        .results
        .iter()
        .filter(|r| r.status == RunStatus::Ok)
        .count();
    println!();
    println!(
        "{ok} of {} runs fused whole in {:.1} s ({jobs} at once); reports: {}",
        b.results.len(),
        b.elapsed_s,
        b.summary_csv.display()
    );
}
