//! `strut_io::fleet`: planning a batch (directories, patterns, names, collisions), running it
//! on several threads with the same results as one, and a batch with broken files in it.

use std::path::{Path, PathBuf};

use serde_json::Value;
use strut_io::app::{ConfigChoice, FuseRequest};
use strut_io::fleet::{
    FleetError, FleetOptions, Plan, RunStatus, plan, run_batch, summary_columns,
};
use strut_io::synthetic::{SyntheticRun, write_synthetic};

/// A fresh folder for one test.
fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("strut-io-fleet-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A short synthetic run (2 s at 2 kHz, with a reference) at `path`.
fn run_file(path: &Path, seed: u64) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    let a = SyntheticRun {
        duration_s: 2.0,
        rate_hz: 2000.0,
        encoder_hz: 500.0,
        seed,
        ..SyntheticRun::default()
    };
    write_synthetic(path, &a, &mut |_| {}).unwrap();
}

/// `in/a/run.mcap`, `in/b/run.mcap` (same file name), `in/c.mcap` and a file that is no run.
fn tree(d: &Path) -> PathBuf {
    let input = d.join("in");
    run_file(&input.join("a").join("run.mcap"), 1);
    run_file(&input.join("b").join("run.mcap"), 2);
    run_file(&input.join("c.mcap"), 3);
    std::fs::write(input.join("notes.txt"), "not a run").unwrap();
    input
}

fn names(p: &Plan) -> Vec<String> {
    p.runs
        .iter()
        .map(|r| r.name.display().to_string())
        .collect()
}

fn paper() -> FleetOptions {
    let mut req = FuseRequest::new("", "");
    req.config = ConfigChoice::Paper;
    FleetOptions::new(req)
}

/// A report less what says where and how long.
fn computed(mut v: Value) -> Value {
    if let Some(o) = v.as_object_mut() {
        for k in [
            "output",
            "report",
            "elapsed_s",
            "tuning_elapsed_s",
            "accel_samples_per_s",
        ] {
            o.remove(k);
        }
    }
    v
}

#[test]
fn a_directory_is_walked_and_same_named_files_keep_apart() {
    let d = dir("walk");
    let input = tree(&d);
    let out = d.join("out");
    let p = plan(std::slice::from_ref(&input), &out).unwrap();
    assert_eq!(names(&p), ["a/run", "b/run", "c"]);
    assert_eq!(p.runs[0].output, out.join("a/run.fused.mcap"));
    assert_eq!(p.runs[0].report, out.join("a/run.report.json"));
    // The same file reached twice is fused once.
    let twice = plan(&[input.clone(), input.join("c.mcap")], &out).unwrap();
    assert_eq!(twice.runs.len(), 3);
    // An output directory inside the input is not walked.
    let inside = input.join("fused");
    run_file(&inside.join("old.mcap"), 9);
    let p = plan(std::slice::from_ref(&input), &inside).unwrap();
    assert_eq!(names(&p), ["a/run", "b/run", "c"]);
}

#[test]
fn a_pattern_is_expanded_from_its_literal_base() {
    let d = dir("glob");
    let input = tree(&d);
    let out = d.join("out");
    let pat = |s: &str| PathBuf::from(format!("{}/{s}", input.display()));
    let p = plan(&[pat("*/run.mcap")], &out).unwrap();
    assert_eq!(names(&p), ["a/run", "b/run"]);
    let p = plan(&[pat("*.mcap")], &out).unwrap();
    assert_eq!(names(&p), ["c"]);
    // A directory the pattern matches is walked; `**` goes down any depth.
    let p = plan(&[pat("[ab]")], &out).unwrap();
    assert_eq!(names(&p), ["a/run", "b/run"]);
    let p = plan(&[pat("**/*.mcap")], &out).unwrap();
    assert_eq!(names(&p), ["a/run", "b/run", "c"]);
    match plan(&[pat("*.bag")], &out) {
        Err(e @ FleetError::NoMatch(_)) => assert!(e.to_string().contains("matches no file")),
        other => panic!("{other:?}"),
    }
    // A pattern that matches only other files holds no run.
    assert!(matches!(
        plan(&[pat("*.txt")], &out),
        Ok(p) if p.runs.len() == 1
    ));
}

#[test]
fn inputs_that_cannot_be_planned_are_refused_by_name() {
    let d = dir("bad");
    let input = tree(&d);
    let out = d.join("out");
    let missing = d.join("missing.mcap");
    let e = plan(std::slice::from_ref(&missing), &out).unwrap_err();
    assert!(matches!(e, FleetError::NotFound(_)));
    assert!(e.to_string().contains("missing.mcap"), "{e}");
    let empty = d.join("empty");
    std::fs::create_dir_all(empty.join("sub")).unwrap();
    std::fs::write(empty.join("sub/x.txt"), "").unwrap();
    let e = plan(std::slice::from_ref(&empty), &out).unwrap_err();
    assert!(matches!(e, FleetError::NoRuns(_)), "{e}");
    assert!(e.to_string().contains("no .mcap"), "{e}");
    let file = d.join("a-file");
    std::fs::write(&file, "x").unwrap();
    let e = plan(std::slice::from_ref(&input), &file).unwrap_err();
    assert!(matches!(e, FleetError::OutDirNotDir(_)), "{e}");
    // Two files of the same name, given one by one, would write one output.
    let e = plan(&[input.join("a/run.mcap"), input.join("b/run.mcap")], &out).unwrap_err();
    assert!(e.is_usage());
    let m = e.to_string();
    assert!(
        m.contains("a/run.mcap") && m.contains("b/run.mcap") && m.contains("run.fused.mcap"),
        "{m}"
    );
    assert!(matches!(plan(&[], &out), Err(FleetError::NoInputs)));
    // An output that is an input.
    let p = plan(std::slice::from_ref(&input), &input.join("a")).unwrap();
    assert_eq!(
        names(&p),
        ["b/run", "c"],
        "the output directory is not walked"
    );
    std::fs::copy(input.join("c.mcap"), input.join("x.fused.mcap")).unwrap();
    std::fs::copy(input.join("c.mcap"), input.join("x.mcap")).unwrap();
    let e = plan(std::slice::from_ref(&input), &input).unwrap_err();
    assert!(matches!(e, FleetError::OverwritesInput(_)), "{e}");
    // No threads.
    let p = plan(std::slice::from_ref(&input), &out).unwrap();
    let mut o = paper();
    o.jobs = 0;
    let e = run_batch(&p, &o, &mut |_, _| {}).unwrap_err();
    assert!(matches!(e, FleetError::NoJobs) && e.is_usage());
    // A request every run would fail the same stops the batch with its own error.
    let mut o = paper();
    o.request.encoder_latency_s = Some(-1.0);
    let e = run_batch(&p, &o, &mut |_, _| {}).unwrap_err();
    assert!(matches!(e, FleetError::Request(_)), "{e}");
    assert!(e.to_string().contains("latency"), "{e}");
    let mut o = paper();
    o.request.config = ConfigChoice::File(d.join("no-such-config.json"));
    let e = run_batch(&p, &o, &mut |_, _| {}).unwrap_err();
    assert!(
        matches!(e, FleetError::Request(_)) && e.to_string().contains("no-such-config.json"),
        "{e}"
    );
}

#[test]
fn several_threads_give_what_one_gives() {
    let d = dir("parallel");
    let input = tree(&d);
    let mut reports = Vec::new();
    let mut outputs = Vec::new();
    for jobs in [1, 3] {
        let out = d.join(format!("out{jobs}"));
        let p = plan(std::slice::from_ref(&input), &out).unwrap();
        let mut o = paper();
        o.jobs = jobs;
        let mut seen = Vec::new();
        let b = run_batch(&p, &o, &mut |done, r| seen.push((done, r.run.name.clone()))).unwrap();
        assert_eq!(seen.iter().map(|s| s.0).collect::<Vec<_>>(), [1, 2, 3]);
        assert_eq!(b.failed(false), 0);
        assert!(b.results.iter().all(|r| r.status == RunStatus::Ok));
        reports.push(
            b.results
                .iter()
                .map(|r| computed(r.json.clone()))
                .collect::<Vec<_>>(),
        );
        outputs.push(
            p.runs
                .iter()
                .map(|r| std::fs::read(&r.output).unwrap())
                .collect::<Vec<_>>(),
        );
        // Every report on disk is the result's.
        for r in &b.results {
            let on_disk: Value =
                serde_json::from_str(&std::fs::read_to_string(&r.run.report).unwrap()).unwrap();
            assert_eq!(on_disk, r.json);
            assert!(r.json["accuracy"]["position_mm"]["std"].is_number());
            assert!(r.json["nis_mean"].is_number());
        }
        let csv = std::fs::read_to_string(&b.summary_csv).unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], summary_columns().join(","));
        assert_eq!(lines.len(), 4);
        assert!(lines[1].starts_with("a/run,ok,,"), "{}", lines[1]);
    }
    assert_eq!(reports[0], reports[1]);
    assert!(outputs[0] == outputs[1], "the fused files differ");
}

#[test]
fn broken_files_are_listed_and_the_others_fused() {
    let d = dir("broken");
    let input = tree(&d);
    let bytes = std::fs::read(input.join("c.mcap")).unwrap();
    std::fs::write(input.join("cut.mcap"), &bytes[..bytes.len() * 3 / 5]).unwrap();
    std::fs::write(input.join("foreign.mcap"), b"this is not an MCAP file").unwrap();
    std::fs::write(input.join("empty.mcap"), b"").unwrap();
    let out = d.join("out");
    let p = plan(std::slice::from_ref(&input), &out).unwrap();
    let mut o = paper();
    o.jobs = 2;
    let b = run_batch(&p, &o, &mut |_, _| {}).unwrap();
    let by_name = |n: &str| {
        b.results
            .iter()
            .find(|r| r.run.name == Path::new(n))
            .unwrap()
    };
    for n in ["a/run", "b/run", "c"] {
        assert_eq!(by_name(n).status, RunStatus::Ok, "{n}");
    }
    let cut = by_name("cut");
    assert_eq!(cut.status, RunStatus::Truncated);
    assert!(cut.message.as_deref().unwrap().contains("truncated"));
    assert!(cut.run.output.exists(), "the intact part is written");
    for n in ["foreign", "empty"] {
        let r = by_name(n);
        assert_eq!(r.status, RunStatus::Failed, "{n}");
        assert!(r.message.as_deref().unwrap().contains(n), "{:?}", r.message);
        assert_eq!(r.json["status"], "failed");
        assert!(r.json["error"].is_string());
        assert!(r.run.report.exists());
    }
    assert_eq!(b.failed(false), 3);
    assert_eq!(b.failed(true), 2);
    let csv = std::fs::read_to_string(&b.summary_csv).unwrap();
    assert_eq!(csv.lines().count(), 1 + 6);
    assert!(
        csv.lines()
            .any(|l| l.starts_with("foreign,failed,") && l.contains("foreign.mcap")),
        "{csv}"
    );
}
