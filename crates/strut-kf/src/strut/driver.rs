//! The event driver: a recorded or live pair of streams (accelerometer samples and encoder
//! fixes, each with its own timestamps and `valid` flags) through [`StrutFusion`], one
//! [`Output`] per accelerometer sample. O(1) per event, allocation-free: the MCAP pipeline
//! (`strut fuse`) streams a file of any length through it, and [`crate::strut::offline::fuse_run`]
//! runs an in-memory [`Run`](crate::strut::run::Run) through it.
//!
//! # Event order
//!
//! Feed events in time order; at equal times either order. An accelerometer sample's
//! [`Output`] is complete only once every fix stamped at the same instant has been applied,
//! so the driver hands it out when the next event with a later time arrives (or at
//! [`RunDriver::finish`]). A fix stamped between two samples stops the filter at the fix's
//! time; its innovation and flags are reported with the next sample's output. A known encoder
//! latency is removed from the fix timestamps by the caller (or by
//! [`RunDriver::with_latency_ns`]).
//!
//! Invalid samples (a `valid == false` flag, NaN or infinity) never stop the driver: they are
//! counted and flagged ([`flags`]). Time going backwards on either stream is flagged
//! [`flags::OUT_OF_ORDER`] and the event is dropped.

use nalgebra::RealField;

use crate::error::{Error, Result};
use crate::strut::fusion::{
    Estimate, FixOutcome, FusionConfig, FusionCounters, StrutFusion, flags,
};

/// What the driver produces for one accelerometer sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Output<T> {
    /// The estimate at the sample's time, after any fix at that time; its flags include those
    /// of every fix and invalid event since the previous sample.
    pub estimate: Estimate<T>,
    /// The last accepted fix since the previous sample.
    pub fix: Option<FixOutcome<T>>,
}

/// Hooks to watch the filter between its steps (the RTS recorder uses them).
pub trait Observer<T: RealField + Copy> {
    /// The filter has stopped at a new time (after a predict).
    fn stopped(&mut self, _filter: &StrutFusion<T>) {}
    /// The filter has applied a fix at its current time.
    fn updated(&mut self, _filter: &StrutFusion<T>) {}
}

/// The observer that watches nothing.
impl<T: RealField + Copy> Observer<T> for () {}

/// Streams events through a [`StrutFusion`] (see the module docs).
#[derive(Debug, Clone)]
pub struct RunDriver<T: RealField + Copy> {
    filter: StrutFusion<T>,
    latency_ns: u64,
    pending: Option<Output<T>>,
    /// Event flags (not the filter's own) of the pending output.
    pending_event_flags: u16,
    flags_since: u16,
    fix_since: Option<FixOutcome<T>>,
    last_accel_ns: Option<u64>,
    last_encoder_ns: Option<u64>,
    /// Events dropped here because their time went backwards on their stream.
    dropped_out_of_order: u64,
    log_likelihood: f64,
    nis_sum: f64,
    innovations: u64,
}

impl<T: RealField + Copy> RunDriver<T> {
    /// A driver over a new filter with `cfg`.
    pub fn new(cfg: FusionConfig<T>) -> Result<Self> {
        Ok(Self {
            filter: StrutFusion::new(cfg)?,
            latency_ns: 0,
            pending: None,
            pending_event_flags: 0,
            flags_since: 0,
            fix_since: None,
            last_accel_ns: None,
            last_encoder_ns: None,
            dropped_out_of_order: 0,
            log_likelihood: 0.0,
            nis_sum: 0.0,
            innovations: 0,
        })
    }

    /// Subtracts `latency_ns` from every encoder timestamp (a fix stamped `t` measured the
    /// strut at `t − latency`).
    #[must_use]
    pub fn with_latency_ns(mut self, latency_ns: u64) -> Self {
        self.latency_ns = latency_ns;
        self
    }

    /// The filter.
    pub fn filter(&self) -> &StrutFusion<T> {
        &self.filter
    }

    /// The filter's counters, with the events this driver dropped because their time went
    /// backwards on their stream counted in [`FusionCounters::out_of_order`] (the filter never
    /// saw them): what a run's report counts. [`Self::filter`]`.counters()` alone missed them,
    /// so a run with backwards samples reported none while flagging them.
    pub fn counters(&self) -> FusionCounters {
        let mut c = *self.filter.counters();
        c.out_of_order += self.dropped_out_of_order;
        c
    }

    /// Sum of the log-likelihoods of the accepted fixes' innovations.
    pub fn log_likelihood(&self) -> f64 {
        self.log_likelihood
    }

    /// Mean NIS of the accepted fixes (NaN before the first innovation).
    pub fn mean_nis(&self) -> f64 {
        if self.innovations == 0 {
            f64::NAN
        } else {
            self.nis_sum / self.innovations as f64
        }
    }

    /// Hands out the pending output when `t_ns` is later than its time.
    fn flush_before(&mut self, t_ns: u64) -> Option<Output<T>> {
        match self.pending {
            Some(p) if t_ns > p.estimate.t_ns => self.pending.take(),
            _ => None,
        }
    }

    /// An accelerometer sample: `accel_mps2` at `t_ns`, `valid` as recorded. Returns the
    /// previous sample's completed output, if this sample completes it.
    pub fn accel(
        &mut self,
        t_ns: u64,
        accel_mps2: T,
        valid: bool,
        obs: &mut impl Observer<T>,
    ) -> Option<Output<T>> {
        if self.last_accel_ns.is_some_and(|t| t_ns < t) {
            self.flags_since |= flags::OUT_OF_ORDER;
            self.dropped_out_of_order += 1;
            return None;
        }
        self.last_accel_ns = Some(t_ns);
        let done = self.flush_before(t_ns);
        let a = if valid {
            accel_mps2
        } else {
            T::from_f64(f64::NAN).unwrap_or_else(T::zero)
        };
        let before = self.filter.time_ns();
        match self.filter.step_accel(t_ns, a) {
            Ok(_) => {
                if self.filter.is_initialised() && before != self.filter.time_ns() {
                    obs.stopped(&self.filter);
                }
            }
            // Only a fix newer than the sample can have moved the filter past it.
            Err(_) => self.flags_since |= flags::OUT_OF_ORDER,
        }
        let mut estimate = self.filter.estimate();
        estimate.t_ns = t_ns;
        estimate.flags |= self.flags_since;
        self.pending_event_flags = self.flags_since;
        self.flags_since = 0;
        self.pending = Some(Output {
            estimate,
            fix: self.fix_since.take(),
        });
        done
    }

    /// An encoder fix: `position_m` at `t_ns` (before the latency is removed), `valid` as
    /// recorded. Returns the previous sample's completed output, if this fix completes it.
    pub fn encoder(
        &mut self,
        t_ns: u64,
        position_m: T,
        valid: bool,
        obs: &mut impl Observer<T>,
    ) -> Option<Output<T>> {
        let t_ns = t_ns.saturating_sub(self.latency_ns);
        if self.last_encoder_ns.is_some_and(|t| t_ns < t) {
            self.mark(flags::OUT_OF_ORDER);
            self.dropped_out_of_order += 1;
            return None;
        }
        self.last_encoder_ns = Some(t_ns);
        let done = self.flush_before(t_ns);
        if !valid || !position_m.is_finite() {
            // Counted by the filter, flagged here.
            let _ = self
                .filter
                .fix_encoder(t_ns, T::from_f64(f64::NAN).unwrap_or_else(T::zero));
            self.mark(flags::ENCODER_INVALID);
            return done;
        }
        if self.filter.is_initialised()
            && self.filter.time_ns().is_some_and(|now| t_ns > now)
            && self.filter.advance_to(t_ns).is_ok()
        {
            obs.stopped(&self.filter);
        }
        let was_initialised = self.filter.is_initialised();
        match self.filter.fix_encoder(t_ns, position_m) {
            Ok(o) => {
                // The first fix initialises the filter and has no innovation.
                if was_initialised {
                    self.innovations += 1;
                    self.log_likelihood += to_f64(o.log_likelihood());
                    self.nis_sum += to_f64(o.nis);
                }
                obs.updated(&self.filter);
                self.mark(flags::FIX | (self.filter.estimate().flags & flags::REINITIALISED));
                self.set_fix(o);
            }
            Err(Error::Gated { .. }) => self.mark(flags::GATED),
            Err(_) => self.mark(flags::ENCODER_INVALID),
        }
        done
    }

    /// Flags the pending output if the event belongs to its instant, else the next one.
    fn mark(&mut self, bits: u16) {
        match (&mut self.pending, self.filter.time_ns()) {
            (Some(p), Some(now)) if p.estimate.t_ns == now => {
                self.pending_event_flags |= bits;
                // The filter's state at the sample's time changed: refresh the estimate.
                let mut e = self.filter.estimate();
                e.t_ns = p.estimate.t_ns;
                e.flags |= self.pending_event_flags;
                p.estimate = e;
            }
            _ => self.flags_since |= bits,
        }
    }

    fn set_fix(&mut self, o: FixOutcome<T>) {
        match (&mut self.pending, self.filter.time_ns()) {
            (Some(p), Some(now)) if p.estimate.t_ns == now => p.fix = Some(o),
            _ => self.fix_since = Some(o),
        }
    }

    /// The last sample's output, once the streams have ended.
    pub fn finish(&mut self) -> Option<Output<T>> {
        self.pending.take()
    }
}

fn to_f64<T: RealField + Copy>(v: T) -> f64 {
    // Both f32 and f64 convert exactly to f64; other RealField types go through their
    // nearest representation.
    nalgebra::try_convert::<T, f64>(v).unwrap_or(f64::NAN)
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn one_output_per_sample_with_fix_flags_and_order_checks() {
        let mut d = RunDriver::<f64>::new(FusionConfig::paper()).unwrap();
        let mut outs = [None; 16];
        let mut n = 0;
        let mut push = |o: Option<Output<f64>>| {
            if let Some(o) = o {
                outs[n] = Some(o);
                n += 1;
            }
        };
        for k in 0..10u64 {
            push(d.accel(k * MS, 0.0, true, &mut ()));
            if k % 2 == 0 {
                push(d.encoder(k * MS, 0.1, true, &mut ()));
            }
            if k == 5 {
                push(d.encoder(k * MS + MS / 2, 0.1, false, &mut ())); // invalid, between
                push(d.accel(2 * MS, 0.0, true, &mut ())); // backwards: dropped
            }
        }
        push(d.finish());
        assert_eq!(n, 10);
        let o: [Output<f64>; 10] = core::array::from_fn(|i| outs[i].unwrap());
        for (k, out) in o.iter().enumerate() {
            assert_eq!(out.estimate.t_ns, k as u64 * MS);
            assert_eq!(out.estimate.flags & flags::FIX != 0, k % 2 == 0, "k={k}");
        }
        // The invalid fix between samples 5 and 6 and the backwards sample flag sample 6.
        assert!(o[6].estimate.flags & flags::ENCODER_INVALID != 0);
        assert!(o[6].estimate.flags & flags::OUT_OF_ORDER != 0);
        // ... and the backwards sample is counted, though the filter never saw it.
        assert_eq!(d.filter().counters().out_of_order, 0);
        assert_eq!(d.counters().out_of_order, 1);
        assert!(o[0].estimate.flags & flags::UNINITIALISED == 0);
        assert!((o[9].estimate.position_m - 0.1).abs() < 1e-9);
    }
}
