//! The default (`auto`) configuration against the paper's on machines it has never seen: a few
//! machines of a family that no tuning constant was chosen on (family 3; the development
//! family was 2, the documented table's is 1), short runs, scored against the truth with the
//! reference stripped (not timed).

use strut_eval::family::score;
use strut_kf::strut::calibration::{AutoOptions, auto};
use strut_kf::strut::fusion::FusionConfig;
use strut_kf::strut::offline::{FuseOptions, fuse_run};
use strut_sim::family::Family;

const FAMILY_SEED: u64 = 3;
const MACHINES: usize = 4;
const RUN_S: f64 = 10.0;

#[test]
fn auto_is_never_worse_than_the_paper_configuration_and_its_sigma_covers() {
    let family = Family::new(FAMILY_SEED).with_run_s(RUN_S);
    let (mut covered, mut compared) = (0usize, 0usize);
    let mut worse = Vec::new();
    for i in 0..MACHINES {
        let m = family.machine(i);
        let fr = m.evaluation_run(0).unwrap();
        let mut run = fr.run.clone();
        run.reference = None;
        let outages = &fr.config.encoder_outages;
        let paper = fuse_run(&run, &FusionConfig::paper(), &FuseOptions::default()).unwrap();
        let paper = score(&run, outages, &paper, false).unwrap();
        let cal = auto(&run, &AutoOptions::default()).unwrap();
        let fused = fuse_run(&run, &cal.config, &cal.fuse_options(false)).unwrap();
        let s = score(&run, outages, &fused, false).unwrap();
        eprintln!(
            "machine {i} ({}): paper {:.1} µm, auto {:.1} µm, coverage {:.3}, NIS {:.2}",
            m.params.summary(),
            paper.std_m * 1e6,
            s.std_m * 1e6,
            s.covered as f64 / s.compared as f64,
            s.nis_mean
        );
        if s.std_m > paper.std_m {
            worse.push((i, s.std_m, paper.std_m));
        }
        covered += s.covered;
        compared += s.compared;
    }
    assert!(
        worse.is_empty(),
        "auto worse than the paper configuration (machine, auto, paper m): {worse:?}"
    );
    let coverage = covered as f64 / compared as f64;
    assert!(coverage >= 0.9, "pooled 2σ coverage {coverage:.3}");
}
