//! (module under construction: filled in by its issue)
