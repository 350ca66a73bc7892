//! Replays fusion_ops inputs with a trace of every operation: `replay FILE…`.
fn main() {
    strut_fuzz::fusion::TRACE.store(true, std::sync::atomic::Ordering::Relaxed);
    for f in std::env::args().skip(1) {
        let data = std::fs::read(&f).expect("input");
        strut_fuzz::fusion::run_ops(&data);
    }
}
