//! The family harness end to end on a small set: 3 machines, runs shortened to 8 s, a small
//! oracle budget (not timed).

use strut_eval::family::{
    FamilyOptions, FamilyReport, WORKFLOWS, Workflow, evaluate_family, truth_as_reference,
};
use strut_sim::SimError;
use strut_sim::family::{Family, RunRole, RunSeed, check_disjoint};

const MACHINES: usize = 3;
const RUN_S: f64 = 8.0;

fn report() -> FamilyReport {
    evaluate_family(
        &FamilyOptions {
            family_seed: 1,
            machines: MACHINES,
            jobs: 2,
            run_s: RUN_S,
            oracle_evaluations: 60,
        },
        &|_| {},
    )
    .unwrap()
}

#[test]
fn harness_runs_end_to_end_with_finite_ratios_and_sane_oracles() {
    let r = report();
    assert_eq!(r.machines.len(), MACHINES);
    assert_eq!(r.rows.len(), WORKFLOWS.len());
    for (i, m) in r.machines.iter().enumerate() {
        assert_eq!(m.index, i);
        assert_eq!(m.calibration_seed.role(), RunRole::Calibration);
        assert!(
            m.evaluation_seeds
                .iter()
                .all(|s| s.role() == RunRole::Evaluation && *s != m.calibration_seed)
        );
        for run in &m.scores {
            let k = |w: Workflow| WORKFLOWS.iter().position(|&x| x == w).unwrap();
            for (w, s) in WORKFLOWS.iter().zip(run) {
                if let Some(e) = &s.failure {
                    // Only the smoother is known to fail (a prior covariance that loses
                    // definiteness); it is counted and reported, never averaged.
                    assert_eq!(*w, Workflow::CalibratedSmooth, "{e}");
                    continue;
                }
                assert!(s.std_m.is_finite() && s.std_m > 0.0 && s.rms_m >= s.std_m);
                assert!(s.compared > 0 && s.covered <= s.compared);
                assert!(s.coasts.iter().all(|c| c.sigma_m > 0.0));
            }
            // Tuned on this run's truth, the oracles beat the paper configuration there.
            let paper = run[k(Workflow::Paper)].rms_m;
            assert!(run[k(Workflow::FamilyOracle)].rms_m < paper, "{m:?}");
            assert!(run[k(Workflow::PaperOracle)].rms_m <= paper * 1.01, "{m:?}");
            // Every run has encoder outages, and each one was scored.
            assert!(run[k(Workflow::Calibrated)].coasts.len() >= 2);
        }
    }
    for row in &r.rows {
        for v in [
            row.std_um.0,
            row.std_um.1,
            row.vs_family.0,
            row.vs_family.1,
            row.vs_paper_oracle.0,
            row.vs_paper_oracle.1,
            row.coverage,
        ] {
            assert!(v.is_finite(), "{row:?}");
        }
    }
    assert_eq!(r.row(Workflow::FamilyOracle).vs_family, (1.0, 1.0));
    assert!(r.smooth_ratio.0.is_finite());
    let table = r.to_string();
    for w in WORKFLOWS {
        assert!(table.contains(w.name()), "{table}");
    }
    assert!(table.contains("Targets:"));
}

#[test]
fn calibration_and_evaluation_seeds_cannot_mix() {
    let m = Family::new(1).machine(0);
    let cal = m.seed(RunRole::Calibration, 0);
    let ev = m.seed(RunRole::Evaluation, 0);
    assert_ne!(cal.value(), ev.value());
    // A calibration seed cannot be made into an evaluation seed, nor the reverse.
    assert!(matches!(
        RunSeed::new(RunRole::Evaluation, cal.value()),
        Err(SimError::SeedRole { .. })
    ));
    assert!(RunSeed::new(RunRole::Calibration, ev.value()).is_err());
    // The harness's check refuses a seed in both lists, or in the wrong one.
    assert!(check_disjoint(&[cal], &[ev]).is_ok());
    assert!(check_disjoint(&[cal], &[ev, cal]).is_err());
    assert!(check_disjoint(&[ev], &[ev]).is_err());
    // The runs made from them carry their role.
    let run = m.calibration_run(0).unwrap();
    assert_eq!(run.seed, cal);
    assert_eq!(run.run.meta("family.run_role"), Some("calibration"));
}

#[test]
fn oracles_score_against_the_truth_not_the_laser() {
    let m = Family::new(1).with_run_s(RUN_S).machine(1);
    let ev = m.evaluation_run(0).unwrap();
    let t = truth_as_reference(&ev.run).unwrap();
    let (r, truth) = (t.reference.unwrap(), ev.run.truth.unwrap());
    assert_eq!(r.position_m, truth.position_m);
    assert!(r.valid.iter().all(|v| *v));
}
