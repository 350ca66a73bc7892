//! Overlapping ADEV against allantools 2024.06 `oadev(data, rate, data_type="freq", taus)`
//! (golden data from tools/golden/allan_oadev.py): synthetic white, random-walk and flicker
//! series and a real Xsens accelerometer log (see tests/data/allan/README.md).

use serde_json::Value;
use strut_kf::sensor::allan::{AdevPoint, Taus, oadev, oadev_freq_into, octave_taus};

/// Maximum relative difference allowed against allantools.
const REL_TOL: f64 = 1e-9;

fn golden() -> Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/allan/oadev_golden.json"
    );
    serde_json::from_str(&std::fs::read_to_string(path).expect("golden file")).expect("json")
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn rel(a: f64, b: f64) -> f64 {
    if a.to_bits() == b.to_bits() {
        0.0
    } else {
        (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
    }
}

#[test]
fn oadev_matches_allantools() {
    let g = golden();
    let mut worst = 0.0_f64;
    let mut checked = 0;
    for case in g["cases"].as_array().unwrap() {
        let name = case["name"].as_str().unwrap();
        let data = floats(&case["data"]);
        let rate = case["rate_hz"].as_f64().unwrap();
        for r in case["results"].as_array().unwrap() {
            let got: Vec<AdevPoint> = match r["taus_arg"].as_str().unwrap() {
                "octave" => oadev(&data, rate, Taus::Octave).unwrap(),
                _ => oadev(&data, rate, Taus::Given(&floats(&r["taus_in"]))).unwrap(),
            };
            let taus = floats(&r["taus"]);
            let adev = floats(&r["adev"]);
            let err = floats(&r["adev_err"]);
            let n: Vec<usize> = r["n"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_u64().unwrap() as usize)
                .collect();
            assert_eq!(got.len(), taus.len(), "{name}: number of taus");
            for (i, p) in got.iter().enumerate() {
                assert!(rel(p.tau_s, taus[i]) < 1e-15, "{name} tau {i}");
                assert_eq!(p.n, n[i], "{name} n {i}");
                let e = rel(p.adev, adev[i]).max(rel(p.adev_err, err[i]));
                worst = worst.max(e);
                assert!(e <= REL_TOL, "{name} tau={} rel={e:e}", p.tau_s);
                checked += 1;
            }
        }
    }
    assert!(checked > 60);
    println!("max relative difference vs allantools over {checked} points: {worst:e}");
}

#[test]
fn octave_taus_match_allantools_count() {
    let g = golden();
    for case in g["cases"].as_array().unwrap() {
        let n = case["data"].as_array().unwrap().len();
        let rate = case["rate_hz"].as_f64().unwrap();
        let mut t = [0.0; 64];
        let k = octave_taus(n, rate, &mut t).unwrap();
        let want = case["results"][0]["taus"].as_array().unwrap().len();
        assert_eq!(k, want);
    }
}

#[test]
fn caller_buffers_no_alloc_path() {
    let g = golden();
    let case = &g["cases"][0];
    let data = floats(&case["data"]);
    let rate = case["rate_hz"].as_f64().unwrap();
    let mut phase = vec![0.0; data.len() + 1];
    let blank = AdevPoint {
        tau_s: 0.0,
        m: 0,
        adev: 0.0,
        adev_err: 0.0,
        n: 0,
    };
    let mut out = [blank; 3];
    let k = oadev_freq_into(&data, rate, &[0.04, 0.01, 0.02, 0.02], &mut phase, &mut out).unwrap();
    assert_eq!(k, 3);
    assert_eq!([out[0].m, out[1].m, out[2].m], [1, 2, 4]);
    // too small an output buffer is reported, not truncated silently
    let mut small = [blank; 1];
    assert!(oadev_freq_into(&data, rate, &[0.01, 0.02], &mut phase, &mut small).is_err());
}
