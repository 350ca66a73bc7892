//! The hexapod end to end through `strut`: simulate, calibrate the legs, fuse, read the files
//! back with the strut and hexapod readers, and the bad input the commands refuse.

mod common;

use common::{code, dir, fails, s, strut, text};
use strut_io::hexapod::{TOPIC_POSE, is_hexapod_file, read_hexapod};

#[test]
fn simulate_calibrate_fuse_round_trip() {
    let d = dir("hexapod_round_trip");
    let cal = d.join("cal.mcap");
    let run = d.join("run.mcap");
    let out = d.join("run.fused.mcap");
    let legs = d.join("legs");
    for (preset, seed, path) in [("hexapod-gough", "1", &cal), ("hexapod-gough-b", "2", &run)] {
        let o = strut(&[
            "simulate",
            "--preset",
            preset,
            "--seed",
            seed,
            "-o",
            s(path),
        ]);
        assert_eq!(code(&o), 0, "{:?}", text(&o));
    }
    assert!(is_hexapod_file(&run).unwrap());
    // The strut reader sees six legs; the hexapod reader the geometry, tracker and truth.
    let leg3 = strut_io::read_run(&run, "leg3").unwrap();
    assert!(leg3.reference.is_some() && leg3.truth.is_some());
    let h = read_hexapod(&run).unwrap();
    let sim = strut_sim::hexapod::simulate_hexapod(
        &strut_sim::hexapod::preset("hexapod-gough-b").unwrap(),
        2,
    )
    .unwrap();
    assert_eq!(h.geometry, sim.geometry);
    let (a, b) = (&h.legs[3].encoder, &sim.legs[3].encoder);
    assert!(
        a.t_ns == b.t_ns && a.valid == b.valid,
        "leg4 encoder stamps and flags"
    );
    let same = a
        .position_m
        .iter()
        .zip(&b.position_m)
        .zip(&b.valid)
        .all(|((x, y), v)| !*v || x.to_bits() == y.to_bits());
    assert!(same, "leg4 encoder positions bit for bit");
    let (tr, ts) = (h.tracker.as_ref().unwrap(), sim.tracker.as_ref().unwrap());
    let valid = ts.valid.iter().filter(|v| **v).count();
    assert_eq!(tr.len(), valid);
    assert!(
        h.truth.as_ref().unwrap().position_m == sim.truth.as_ref().unwrap().position_m,
        "true pose positions round trip"
    );

    let o = strut(&[
        "hexapod-calibrate",
        s(&cal),
        "-o",
        s(&legs),
        "--max-evaluations",
        "40",
    ]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    for i in 1..=6 {
        assert!(legs.join(format!("leg{i}.json")).is_file());
    }
    let o = strut(&[
        "fuse",
        s(&run),
        "--config",
        s(&legs),
        "-o",
        s(&out),
        "--json",
    ]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    let report: serde_json::Value = serde_json::from_str(&text(&o).0).unwrap();
    let enc = report["encoder_only"]["position_rms_m"].as_f64().unwrap();
    let fused = report["fused"]["position_rms_m"].as_f64().unwrap();
    assert!(fused < enc / 3.0, "fused {fused} vs encoder-only {enc}");
    let share = report["fused"]["within_chi2_95"].as_f64().unwrap();
    assert!(share > 0.5 && share <= 1.0, "{share}");
    // The fused file: legs with their estimates, the pose topic, readable again.
    let f = read_hexapod(&out).unwrap();
    assert_eq!(f.geometry, h.geometry);
    let est = strut_io::read_estimates(&out, "leg1").unwrap();
    assert_eq!(est.len(), f.legs[0].accel.len());
    let o = strut(&["info", s(&out)]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    assert!(text(&o).0.contains(TOPIC_POSE), "{}", text(&o).0);
}

#[test]
fn bad_hexapod_input_is_refused_clearly() {
    let d = dir("hexapod_bad");
    let strut_run = d.join("strut.mcap");
    let o = strut(&["simulate", "--preset", "ideal", "-o", s(&strut_run)]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    assert!(!is_hexapod_file(&strut_run).unwrap());
    assert!(is_hexapod_file(d.join("missing.mcap")).is_err());
    // A strut file has no geometry: the hexapod reader names the missing key.
    let o = strut(&["hexapod-calibrate", s(&strut_run), "-o", s(&d.join("legs"))]);
    fails(&o, 1, &["hexapod.", "not found"]);
    let hex = d.join("hex.mcap");
    let o = strut(&["simulate", "--preset", "hexapod-gough", "-o", s(&hex)]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    assert!(is_hexapod_file(&hex).unwrap());
    // A hexapod file needs a folder of leg configurations.
    let o = strut(&["fuse", s(&hex), "-o", s(&d.join("out.mcap"))]);
    fails(&o, 2, &["hexapod file", "leg1.json"]);
    let empty = d.join("empty_legs");
    std::fs::create_dir_all(&empty).unwrap();
    let o = strut(&[
        "fuse",
        s(&hex),
        "--config",
        s(&empty),
        "-o",
        s(&d.join("out.mcap")),
    ]);
    fails(&o, 1, &["leg1.json", "cannot open"]);
    let o = strut(&[
        "simulate",
        "--preset",
        "hexapod-gough",
        "--static-s",
        "2",
        "-o",
        s(&hex),
    ]);
    fails(&o, 2, &["--static-s"]);
}
