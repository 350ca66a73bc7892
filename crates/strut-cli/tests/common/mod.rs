//! What the CLI's test binaries share: running `strut`, reading its output, a fresh folder,
//! and the check of a failure's exit code and message.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn strut(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_strut"))
        .args(args)
        .env_remove("RUST_BACKTRACE")
        .output()
        .expect("run strut")
}

pub fn code(o: &Output) -> i32 {
    o.status.code().unwrap_or(-1)
}

pub fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// A fresh folder for one test.
pub fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("strut-cli-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Asserts the exit code and that stderr contains every needle; no Rust panic or backtrace.
pub fn fails(o: &Output, exit: i32, needles: &[&str]) {
    let (out, err) = text(o);
    assert_eq!(code(o), exit, "stdout:\n{out}\nstderr:\n{err}");
    for n in needles {
        assert!(err.contains(n), "stderr lacks {n:?}:\n{err}");
    }
    assert!(
        !err.contains("panicked") && !err.contains("stack backtrace"),
        "{err}"
    );
}
