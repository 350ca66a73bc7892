//! Shared fixtures of the strut-kf benchmarks (the paper's 3-state model and inputs).
