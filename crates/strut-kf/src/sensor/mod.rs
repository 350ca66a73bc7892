//! The sensors and their errors: the accelerometer's error model (eq. 1–3), the quantisers of
//! the DAQ card and the encoder, double integration (eq. 4–5), the Allan deviation and the
//! pre-correction of the predictable errors at rest (Fig. 5).

pub mod accel;
pub mod allan;
pub mod calibrate;
pub mod integrate;
pub mod quantisers;
