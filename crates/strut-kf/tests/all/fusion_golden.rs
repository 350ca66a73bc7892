//! The fusion filter (`offline::fuse_run` over `fusion::StrutFusion`) against a direct filterpy
//! implementation of the same closed-loop filter on the same inputs
//! (`tools/golden/filterpy_fusion.py` wrote `tests/data/fusion/*.json`).

use serde_json::Value;
use strut_kf::strut::fusion::{FusionConfig, ProcessNoise};
use strut_kf::strut::offline::{FuseOptions, fuse_run};
use strut_kf::strut::run::{AccelStream, PositionStream, Run};

/// Largest relative difference allowed (of the state's largest magnitude, per component).
const TOL: f64 = 1e-9;

fn load(name: &str) -> Value {
    let path = format!(
        "{}/tests/data/fusion/{name}.json",
        env!("CARGO_MANIFEST_DIR")
    );
    serde_json::from_str(&std::fs::read_to_string(path).expect("golden file")).expect("json")
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn check(name: &str) {
    let g = load(name);
    let dt_ns = g["dt_ns"].as_u64().unwrap();
    let accel = floats(&g["accel_mps2"]);
    let n = accel.len();
    let t: Vec<u64> = (0..n as u64).map(|k| k * dt_ns).collect();
    let idx: Vec<u64> = g["encoder_index"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    let enc = floats(&g["encoder_m"]);
    let run = Run {
        strut: "strut".into(),
        accel: AccelStream {
            t_ns: t,
            accel_mps2: accel,
            valid: vec![true; n],
            ..Default::default()
        },
        encoder: PositionStream {
            t_ns: idx.iter().map(|&k| k * dt_ns).collect(),
            valid: vec![true; enc.len()],
            position_m: enc,
            count: None,
        },
        ..Default::default()
    };
    let mut cfg = FusionConfig::paper();
    let m = &g["model"];
    cfg.process_noise = match m["kind"].as_str().unwrap() {
        "paper" => ProcessNoise::Paper {
            q0_m2ps4: m["q0_m2ps4"].as_f64().unwrap(),
        },
        _ => ProcessNoise::Physical {
            accel_white_psd_m2ps3: m["accel_white_psd"].as_f64().unwrap(),
            bias_rw_psd_m2ps5: m["bias_rw_psd"].as_f64().unwrap(),
        },
    };
    cfg.r_encoder_m2 = g["r_m2"].as_f64().unwrap();
    let p0 = floats(&g["p0_diag"]);
    cfg.p0_diag = [p0[0], p0[1], p0[2]];
    let out = fuse_run(&run, &cfg, &FuseOptions::default()).unwrap();
    let want: Vec<Vec<f64>> = g["x"].as_array().unwrap().iter().map(floats).collect();
    assert_eq!(out.estimates.len(), want.len());
    let scale: Vec<f64> = (0..3)
        .map(|i| want.iter().map(|x| x[i].abs()).fold(0.0, f64::max))
        .collect();
    let mut worst = [0.0_f64; 3];
    for (e, w) in out.estimates.iter().zip(&want) {
        let got = [e.position_m, e.velocity_mps, -e.accel_bias_mps2];
        for i in 0..3 {
            worst[i] = worst[i].max((got[i] - w[i]).abs() / scale[i]);
        }
    }
    for (i, w) in worst.iter().enumerate() {
        assert!(*w <= TOL, "{name}: state {i} max rel diff {w:e}");
    }
    println!(
        "{name}: max rel diff p {:.1e}, v {:.1e}, c {:.1e}",
        worst[0], worst[1], worst[2]
    );
}

#[test]
fn paper_filter_fixed_every_sample_equals_filterpy() {
    check("paper_every_sample");
}

#[test]
fn paper_filter_fixed_every_tenth_sample_equals_filterpy() {
    check("paper_every_10");
}

#[test]
fn physical_model_equals_filterpy() {
    check("physical_every_5");
}
