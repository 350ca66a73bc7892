//! Generic Kalman filtering: the const-generic filter of eq. (6)–(9) and its fast paths, the
//! kinematic models (`F`, `Q`), the steady-state filter, RTS smoothing, batch drivers and the
//! bank of filters stepped together. Nothing here knows a strut.

pub mod bank;
pub mod batch;
pub mod kalman;
pub mod models;
pub mod smoother;
pub mod steady_state;
