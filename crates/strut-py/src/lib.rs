//! Python bindings of strut-kf. The pyo3 module arrives with the Python issue; until then this
//! crate only links the core so the workspace layout is in place.
pub use strut_kf as core;
