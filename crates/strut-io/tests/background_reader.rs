//! `events` with `ReadOptions::background` (decoding on a second thread) yields exactly the
//! events, metadata, errors and truncation of the direct reader: on whole files, cut files,
//! a file with a bad message, foreign files and missing struts.

mod common;

use std::collections::BTreeMap;
use std::io::BufWriter;

use common::make_run;
use strut_io::{
    AccelLayout, Compression, Event, IoError, ReadOptions, WriterOptions, events, write_run,
};

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("strut-io-bgread-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Everything a reader says about a file: events, metadata, then the error or truncation that
/// ended it.
type Said = (
    Vec<Event>,
    Vec<(String, String)>,
    Option<String>,
    Option<String>,
);

fn read_all(path: &std::path::Path, strut: &str, opts: &ReadOptions) -> Said {
    let mut ev = match events(path, strut, opts) {
        Ok(ev) => ev,
        Err(e) => return (Vec::new(), Vec::new(), Some(e.to_string()), None),
    };
    let mut got = Vec::new();
    let mut err = None;
    for e in ev.by_ref() {
        match e {
            Ok(e) => got.push(e),
            Err(e) => {
                err = Some(e.to_string());
                break;
            }
        }
    }
    let trunc = ev.truncated().map(ToString::to_string);
    (got, ev.metadata(), err, trunc)
}

fn same(path: &std::path::Path, strut: &str, opts: &ReadOptions) {
    let direct = read_all(path, strut, opts);
    let thread = read_all(path, strut, &opts.clone().background(true));
    assert_eq!(direct, thread, "{}", path.display());
}

#[test]
fn whole_and_cut_files_read_the_same_on_a_thread() {
    let run = make_run("strut", 30_000, 10_000, 4);
    for (compression, layout) in [
        (Compression::Zstd, AccelLayout::Samples),
        (
            Compression::Lz4,
            AccelLayout::Blocks {
                block_len: 100,
                plot_decimation: 10,
            },
        ),
    ] {
        let path = tmp(&format!("full-{compression:?}.mcap"));
        let mut opts = WriterOptions::with_compression(compression).accel_layout(layout);
        opts.chunk_size = 64 * 1024;
        write_run(&path, &run, &opts).unwrap();
        for o in [ReadOptions::default(), ReadOptions::allow_truncated()] {
            same(&path, "strut", &o);
            same(&path, "leg9", &o);
        }
        let bytes = std::fs::read(&path).unwrap();
        let cut = tmp(&format!("cut-{compression:?}.mcap"));
        for at in [9, 200, bytes.len() / 3, bytes.len() / 2, bytes.len() - 9] {
            std::fs::write(&cut, &bytes[..at]).unwrap();
            same(&cut, "strut", &ReadOptions::default());
            same(&cut, "strut", &ReadOptions::allow_truncated());
        }
    }
}

#[test]
fn a_bad_message_and_a_foreign_file_read_the_same_on_a_thread() {
    let path = tmp("bad.mcap");
    let f = std::fs::File::create(&path).unwrap();
    let mut w = mcap::WriteOptions::new().create(BufWriter::new(f)).unwrap();
    let sid = w
        .add_schema("strut_kf.EncoderSample", "jsonschema", b"{}")
        .unwrap();
    let ch = w
        .add_channel(sid, "/strut/encoder", "json", &BTreeMap::new())
        .unwrap();
    for i in 0..5000u64 {
        let t = i * 1000;
        let json = if i == 4000 {
            r#"{"timestamp":{"sec":0,"nsec":4000000},"position_m":"x","valid":true}"#.to_owned()
        } else {
            format!(r#"{{"timestamp":{{"sec":0,"nsec":{t}}},"position_m":1e-3,"valid":true}}"#)
        };
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: i as u32,
            log_time: t,
            publish_time: t,
        };
        w.write_to_known_channel(&header, json.as_bytes()).unwrap();
    }
    w.finish().unwrap();
    let (got, _, err, _) = read_all(&path, "strut", &ReadOptions::default().background(true));
    assert_eq!(got.len(), 4000);
    assert!(err.is_some_and(|e| e.contains("/strut/encoder")));
    same(&path, "strut", &ReadOptions::default());
    same(&path, "other", &ReadOptions::default());
    // No strut topics at all.
    let foreign = tmp("foreign.mcap");
    let f = std::fs::File::create(&foreign).unwrap();
    let mut w = mcap::WriteOptions::new().create(BufWriter::new(f)).unwrap();
    w.add_channel(0, "/camera", "raw", &BTreeMap::new())
        .unwrap();
    w.finish().unwrap();
    same(&foreign, "strut", &ReadOptions::default());
    let e = events(&foreign, "strut", &ReadOptions::default().background(true))
        .unwrap()
        .next()
        .unwrap()
        .unwrap_err();
    assert!(matches!(e, IoError::NoStrut { .. }), "{e}");
}
