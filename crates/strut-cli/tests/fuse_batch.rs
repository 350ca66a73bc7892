//! `strut fuse DIR_OR_GLOB... -o OUTDIR/`: the batch's outputs, table, reports and exit codes,
//! a broken file among good ones, and each input the batch refuses.

use std::path::{Path, PathBuf};

mod common;
use common::{code, dir, fails, s, strut, text};

/// `in/a/run.mcap`, `in/b/run.mcap` and `in/c.mcap`: three runs of the twin.
fn runs(d: &Path) -> PathBuf {
    let input = d.join("in");
    for (seed, rel) in [(1, "a/run.mcap"), (2, "b/run.mcap"), (3, "c.mcap")] {
        let p = input.join(rel);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        let o = strut(&["simulate", "--seed", &seed.to_string(), "-o", s(&p)]);
        assert_eq!(code(&o), 0, "{:?}", text(&o));
    }
    input
}

/// An output directory as a batch names it: with a trailing `/`.
fn slash(p: &Path) -> String {
    format!("{}/", p.display())
}

#[test]
fn a_directory_is_fused_into_its_relative_paths() {
    let d = dir("ok");
    let input = runs(&d);
    let out = d.join("out");
    let o = strut(&[
        "fuse",
        s(&input),
        "-o",
        &slash(&out),
        "--jobs",
        "2",
        "--config",
        "paper",
        "--progress",
    ]);
    let (stdout, stderr) = text(&o);
    assert_eq!(code(&o), 0, "{stdout}\n{stderr}");
    for name in ["a/run", "b/run", "c"] {
        assert!(out.join(format!("{name}.fused.mcap")).exists(), "{name}");
        assert!(out.join(format!("{name}.report.json")).exists(), "{name}");
        assert!(stdout.contains(&format!("| {name} | ok |")), "{stdout}");
        assert!(stderr.contains(&format!("ok {name}")), "{stderr}");
    }
    assert!(stderr.contains("[3/3]"), "{stderr}");
    assert!(stdout.contains("3 of 3 runs fused whole"), "{stdout}");
    // The fused file is the one-run form's, byte for byte.
    let single = d.join("single.mcap");
    let input_c = input.join("c.mcap");
    let o = strut(&["fuse", s(&input_c), "-o", s(&single), "--config", "paper"]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    // The input's name in the metadata is the same path, so the bytes are.
    assert_eq!(
        std::fs::read(&single).unwrap(),
        std::fs::read(out.join("c.fused.mcap")).unwrap()
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("c.report.json")).unwrap()).unwrap();
    let o = strut(&[
        "fuse",
        s(&input_c),
        "-o",
        s(&single),
        "--config",
        "paper",
        "--json",
    ]);
    let one: serde_json::Value = serde_json::from_str(&text(&o).0).unwrap();
    for (k, v) in one.as_object().unwrap() {
        if ![
            "output",
            "elapsed_s",
            "tuning_elapsed_s",
            "accel_samples_per_s",
        ]
        .contains(&k.as_str())
        {
            assert_eq!(&report[k], v, "{k}");
        }
    }
    assert_eq!(report["status"], "ok");
    assert_eq!(report["run"], "c");
    let csv = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "{csv}");
    assert!(csv.starts_with("run,status,error,"), "{csv}");
}

#[test]
fn a_broken_file_is_listed_and_the_others_fused() {
    let d = dir("broken");
    let input = runs(&d);
    let bytes = std::fs::read(input.join("c.mcap")).unwrap();
    std::fs::write(input.join("cut.mcap"), &bytes[..bytes.len() * 3 / 5]).unwrap();
    std::fs::write(input.join("foreign.mcap"), b"no MCAP here").unwrap();
    let out = d.join("out");
    let o = strut(&["fuse", s(&input), "-o", &slash(&out), "--config", "paper"]);
    fails(
        &o,
        4,
        &[
            "foreign.mcap",
            "not an MCAP file",
            "truncated",
            "2 of 5 runs",
        ],
    );
    let stdout = text(&o).0;
    assert!(stdout.contains("| foreign | failed |"), "{stdout}");
    assert!(stdout.contains("| cut | truncated |"), "{stdout}");
    assert!(stdout.contains("3 of 5 runs fused whole"), "{stdout}");
    assert!(out.join("cut.fused.mcap").exists());
    assert!(!out.join("foreign.fused.mcap").exists());
    // A cut file counts as fused with --allow-truncated; the foreign one still fails.
    let out_dir = slash(&out);
    let lenient = [
        "fuse",
        s(&input),
        "-o",
        &out_dir,
        "--config",
        "paper",
        "--allow-truncated",
    ];
    let o = strut(&[&lenient[..], &["--json"]].concat());
    fails(&o, 4, &["1 of 5 runs"]);
    let j: serde_json::Value = serde_json::from_str(&text(&o).0).unwrap();
    assert_eq!(j["failed"], 1);
    assert_eq!(j["reports"].as_array().unwrap().len(), 5);
    std::fs::remove_file(input.join("foreign.mcap")).unwrap();
    let o = strut(&lenient);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
}

#[test]
fn a_quoted_pattern_is_expanded_by_strut() {
    let d = dir("glob");
    let input = runs(&d);
    let out = d.join("out");
    let pat = format!("{}/*/run.mcap", input.display());
    let o = strut(&["fuse", &pat, "-o", s(&out), "--config", "paper"]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    assert!(out.join("a/run.fused.mcap").exists());
    assert!(out.join("b/run.fused.mcap").exists());
    assert!(!out.join("c.fused.mcap").exists());
}

#[test]
fn inputs_a_batch_refuses() {
    let d = dir("bad");
    let input = runs(&d);
    let out = d.join("out");
    let missing = d.join("missing");
    fails(
        &strut(&["fuse", s(&missing), s(&input), "-o", s(&out)]),
        1,
        &["missing", "no such file or directory"],
    );
    let empty = d.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    fails(
        &strut(&["fuse", s(&empty), "-o", &format!("{}/", out.display())]),
        1,
        &["empty", "no .mcap file"],
    );
    let pat = format!("{}/*.bag", input.display());
    fails(
        &strut(&["fuse", &pat, "-o", s(&out)]),
        1,
        &["matches no file"],
    );
    // One directory into a file is the one-run form, whose error names the batch form.
    fails(
        &strut(&["fuse", s(&input), "-o", s(&d.join("o.mcap"))]),
        1,
        &["not a regular file", "-o OUTDIR/"],
    );
    let file = d.join("a-file");
    std::fs::write(&file, "x").unwrap();
    fails(
        &strut(&["fuse", s(&input), s(&input), "-o", s(&file)]),
        1,
        &["a-file", "must be a directory"],
    );
    fails(
        &strut(&[
            "fuse",
            s(&input.join("a/run.mcap")),
            s(&input.join("b/run.mcap")),
            "-o",
            s(&out),
        ]),
        2,
        &["a/run.mcap", "b/run.mcap", "would both write"],
    );
    fails(
        &strut(&["fuse", s(&input), "-o", &slash(&out), "--jobs", "0"]),
        2,
        &["--jobs"],
    );
    fails(
        &strut(&["fuse", s(&input), "-o", &slash(&out), "--latency-s=-1"]),
        2,
        &["latency"],
    );
    fails(
        &strut(&[
            "fuse",
            s(&input),
            "-o",
            &slash(&out),
            "--config",
            "nope.json",
        ]),
        1,
        &["nope.json"],
    );
    assert!(!out.join("c.fused.mcap").exists(), "nothing was fused");
}
