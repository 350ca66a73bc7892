//! The figures the fusion issue asks for, on the twin's `gao2007` preset (not timed).

use strut_eval::{ROWS, paper_table, precorrect};
use strut_kf::strut::fusion::FusionConfig;
use strut_kf::strut::tune::{Objective, TuneOptions, TuneParams, grid_search, tune};
use strut_sim::SimConfig;

fn row(t: &strut_eval::PaperTable, name: &str) -> strut_eval::Row {
    t.rows
        .iter()
        .find(|r| r.name == name)
        .cloned()
        .unwrap_or_else(|| panic!("row {name}"))
}

#[test]
fn gao2007_table_reaches_the_paper_and_beats_it() {
    let sim = SimConfig::preset("gao2007").unwrap();
    let seeds: Vec<u64> = (0..10).collect();
    let t = paper_table(&sim, &seeds, 1000).unwrap();
    assert_eq!(t.rows.len(), ROWS.len());
    let std = |name: &str| row(&t, name).pos_std_mm.mean;
    // Raw inertial drifts by tens of millimetres (paper: 40 mm), pre-correction helps (16 mm).
    assert!(std("raw inertial") > 10.0, "{t}");
    assert!(std("pre-corrected inertial") < std("raw inertial"), "{t}");
    // The paper's configuration lands in the paper's range.
    assert!(std("KF paper, raw") <= 0.15, "{t}");
    assert!(std("KF paper, pre-corrected") <= 0.12, "{t}");
    // The project's best forward filter is ≥ 3× better than the paper's configuration and
    // better than the encoder alone on the structural error it cannot see.
    assert!(
        std("best forward (project)") * 3.0 <= std("KF paper, pre-corrected"),
        "{t}"
    );
    assert!(std("best forward (project)") < std("encoder only"), "{t}");
    // RTS smoothing improves the velocity estimate. (It does not improve the position STD on
    // this preset: see BENCHMARKS/README figures and the fusion issue's note.)
    let (fwd, sm) = (
        row(&t, "best forward (project)"),
        row(&t, "best RTS-smoothed (project)"),
    );
    assert!(sm.vel_std_mmps.mean < fwd.vel_std_mmps.mean, "{t}");
    assert!(sm.pos_std_mm.mean < 0.5 * std("encoder only"), "{t}");
}

#[test]
fn auto_tuning_is_within_ten_percent_of_the_best_grid_point() {
    let sim = SimConfig::preset("gao2007").unwrap();
    let run = strut_sim::simulate(&sim, 1000).unwrap();
    let (run, _) = precorrect(&run).unwrap();
    let mut base = FusionConfig::paper();
    base.process_noise = strut_kf::strut::fusion::ProcessNoise::Physical {
        accel_white_psd_m2ps3: 9e-5,
        bias_rw_psd_m2ps5: 3e-9,
    };
    base.r_encoder_m2 = 1e-12;
    base.compliance_s2 = 1e-4;
    base.compliance_tau_s = 0.005;
    let opts = TuneOptions {
        objective: Objective::MinReferenceError { max_gap_s: 0.02 },
        params: TuneParams {
            process_noise: false,
            r: true,
            compliance: true,
        },
        ..TuneOptions::default()
    };
    let r_axis = [1e-12, 1e-11, 1e-10, 1e-9, 1e-8, 1e-7, 1e-6];
    let k_axis = [1e-4, 2e-4, 3e-4, 3.5e-4, 4e-4, 4.5e-4, 5e-4, 6e-4];
    let tau_axis = [0.002, 0.005, 0.01];
    let grid = grid_search(&run, &base, &[&r_axis, &k_axis, &tau_axis], &opts).unwrap();
    let auto = tune(&run, &base, &opts).unwrap();
    assert!(
        auto.objective <= 1.1 * grid.objective,
        "auto {} m vs grid {} m",
        auto.objective,
        grid.objective
    );
}
