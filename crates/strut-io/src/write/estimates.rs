//! Fusion estimates (one message a sample, or blocks), and whole runs with their estimates.

use super::EstimateLayout;
use super::Stamp;
use super::json::encode_estimate;
use super::json::encode_estimate_block;
use super::writer::RunWriter;
use super::writer::sanitize;
use super::writer::sanitize_opt;
use crate::error::IoError;
use crate::schema;
use crate::schema::AccelSample;
use crate::schema::EncoderSample;
use crate::schema::EstimateOut;
use crate::schema::EstimateSample;
use crate::schema::ReferenceSample;
use crate::schema::Timestamp;
use crate::schema::TopicKind;
use crate::schema::TruthSample;
use strut_kf::strut::run::Run;

impl RunWriter {
    /// Writes one fusion estimate. Non-finite numbers are written as 0.0 and the flag
    /// [`schema::flags::NON_FINITE`] is added.
    pub fn write_estimate(
        &mut self,
        strut: &str,
        t: impl Into<Stamp>,
        est: &EstimateSample,
    ) -> Result<(), IoError> {
        let stamp = t.into();
        let si = self.strut_index(strut)?;
        if let EstimateLayout::Blocks { block_len, .. } = self.estimate_layout {
            self.check_open("write_estimate")?;
            return self.push_estimate(si, stamp, est, block_len);
        }
        self.write_estimate_msg(si, stamp, est)
    }

    pub(super) fn write_estimate_msg(
        &mut self,
        si: usize,
        stamp: Stamp,
        est: &EstimateSample,
    ) -> Result<(), IoError> {
        let mut ok = true;
        let position_m = sanitize(est.position_m, &mut ok);
        let velocity_mps = sanitize(est.velocity_mps, &mut ok);
        let accel_bias_mps2 = sanitize(est.accel_bias_mps2, &mut ok);
        let sigma_position_m = sanitize(est.sigma_position_m, &mut ok);
        let sigma_velocity_mps = sanitize(est.sigma_velocity_mps, &mut ok);
        let innovation_m = sanitize_opt(est.innovation_m, &mut ok);
        let nis = sanitize_opt(est.nis, &mut ok);
        let mut flags = std::borrow::Cow::Borrowed(est.flags.as_slice());
        if !ok && !est.flags.iter().any(|f| f == schema::flags::NON_FINITE) {
            flags.to_mut().push(schema::flags::NON_FINITE.to_owned());
        }
        let msg = EstimateOut {
            timestamp: Timestamp::from_ns(stamp.log_ns),
            position_m,
            velocity_mps,
            accel_bias_mps2,
            sigma_position_m,
            sigma_velocity_mps,
            innovation_m,
            nis,
            flags: &flags,
        };
        encode_estimate(&mut self.buf, &msg);
        self.emit(si, TopicKind::Estimate, stamp, [false; 4])
    }

    /// Adds an estimate to the strut's estimate block (a new block when the spacing changes).
    pub(super) fn push_estimate(
        &mut self,
        si: usize,
        stamp: Stamp,
        est: &EstimateSample,
        block_len: usize,
    ) -> Result<(), IoError> {
        let t = stamp.log_ns;
        let st = &self.struts[si];
        if let Some(last) = st.last_est_ns
            && t < last
        {
            return Err(self.invalid(format!(
                "topic /{}/estimate_block: time went backwards from {last} ns to {t} ns",
                st.name
            )));
        }
        let p = &st.est;
        let fits = match p.len {
            0 => false,
            1 => t > p.t0_ns,
            n => {
                p.period_ns
                    .checked_mul(n as u64)
                    .and_then(|d| d.checked_add(p.t0_ns))
                    == Some(t)
            }
        };
        if !fits {
            self.flush_estimates(si)?;
        }
        let st = &mut self.struts[si];
        st.last_est_ns = Some(t);
        let p = &mut st.est;
        if p.len == 0 {
            p.t0_ns = t;
            p.period_ns = 0;
            p.publish_ns = stamp.publish_ns;
        } else if p.len == 1 {
            p.period_ns = t - p.t0_ns;
        }
        if p.samples.len() == p.len {
            p.samples.push(EstimateSample::default());
        }
        let slot = &mut p.samples[p.len];
        let mut ok = true;
        slot.position_m = sanitize(est.position_m, &mut ok);
        slot.velocity_mps = sanitize(est.velocity_mps, &mut ok);
        slot.accel_bias_mps2 = sanitize(est.accel_bias_mps2, &mut ok);
        slot.sigma_position_m = sanitize(est.sigma_position_m, &mut ok);
        slot.sigma_velocity_mps = sanitize(est.sigma_velocity_mps, &mut ok);
        slot.innovation_m = sanitize_opt(est.innovation_m, &mut ok);
        slot.nis = sanitize_opt(est.nis, &mut ok);
        slot.flags.clone_from(&est.flags);
        if !ok && !slot.flags.iter().any(|f| f == schema::flags::NON_FINITE) {
            slot.flags.push(schema::flags::NON_FINITE.to_owned());
        }
        p.len += 1;
        if p.len >= block_len {
            self.flush_estimates(si)?;
        }
        Ok(())
    }

    /// Writes the strut's collected estimate block (and its decimated plotting estimates).
    pub(super) fn flush_estimates(&mut self, si: usize) -> Result<(), IoError> {
        let p = std::mem::take(&mut self.struts[si].est);
        if p.len == 0 {
            self.struts[si].est = p;
            return Ok(());
        }
        encode_estimate_block(&mut self.buf, &p);
        let r = self.emit(
            si,
            TopicKind::EstimateBlock,
            Stamp {
                log_ns: p.t0_ns,
                publish_ns: p.publish_ns,
            },
            [false; 4],
        );
        let decimation = match self.estimate_layout {
            EstimateLayout::Blocks {
                plot_decimation, ..
            } => plot_decimation as u64,
            EstimateLayout::Samples => 0,
        };
        let mut r2 = Ok(());
        if r.is_ok() {
            for i in 0..p.len {
                let k = self.struts[si].est_count;
                self.struts[si].est_count += 1;
                if decimation > 0 && k.is_multiple_of(decimation) {
                    let t = p.t_ns(i);
                    r2 = self.write_estimate_msg(si, t.into(), &p.samples[i]);
                    if r2.is_err() {
                        break;
                    }
                }
            }
        }
        // Keep the slots (their flag vectors) for the next block.
        let mut p = p;
        p.len = 0;
        self.struts[si].est = p;
        r.and(r2)
    }

    /// Writes a series of estimates of one strut.
    pub fn write_estimates<'a>(
        &mut self,
        strut: &str,
        estimates: impl IntoIterator<Item = &'a (u64, EstimateSample)>,
    ) -> Result<(), IoError> {
        for (t, e) in estimates {
            self.write_estimate(strut, *t, e)?;
        }
        Ok(())
    }

    /// Writes every stream of `run` (strut `run.strut`, which must have been added) interleaved
    /// in time order, so that a reader merging the streams needs little memory. Equal times go
    /// accel, encoder, reference, truth.
    pub fn write_run(&mut self, run: &Run) -> Result<(), IoError> {
        self.write_run_with_estimates(run, &[])
    }

    /// Like [`write_run`](Self::write_run), with the run's estimates interleaved too.
    pub fn write_run_with_estimates(
        &mut self,
        run: &Run,
        estimates: &[(u64, EstimateSample)],
    ) -> Result<(), IoError> {
        run.validate().map_err(|e| {
            self.invalid(format!("strut {}: run does not validate: {e}", run.strut))
        })?;
        let s = run.strut.as_str();
        self.strut_index(s)?;
        let a = &run.accel;
        let e = &run.encoder;
        let empty = strut_kf::strut::run::PositionStream::default();
        let r = run.reference.as_ref().unwrap_or(&empty);
        let empty_truth = strut_kf::strut::run::Truth::default();
        let tr = run.truth.as_ref().unwrap_or(&empty_truth);
        let mut idx = [0usize; 5];
        let lens = [a.len(), e.len(), r.len(), tr.t_ns.len(), estimates.len()];
        loop {
            let times = [
                a.t_ns.get(idx[0]),
                e.t_ns.get(idx[1]),
                r.t_ns.get(idx[2]),
                tr.t_ns.get(idx[3]),
                estimates.get(idx[4]).map(|(t, _)| t),
            ];
            let mut best: Option<(usize, u64)> = None;
            for (k, t) in times.iter().enumerate() {
                if let Some(t) = t.copied()
                    && best.is_none_or(|(_, bt)| t < bt)
                {
                    best = Some((k, t));
                }
            }
            let Some((k, t)) = best else { break };
            let i = idx[k];
            idx[k] += 1;
            match k {
                0 => {
                    let sample = AccelSample {
                        accel_mps2: a.accel_mps2[i],
                        cross_y_mps2: a.cross_y_mps2.as_ref().map(|c| c[i]),
                        cross_z_mps2: a.cross_z_mps2.as_ref().map(|c| c[i]),
                        temperature_c: a.temperature_c.as_ref().map(|c| c[i]),
                        valid: a.valid[i],
                    };
                    self.write_accel(s, t, &sample)?;
                }
                1 => {
                    let sample = EncoderSample {
                        position_m: e.position_m[i],
                        count: e.count.as_ref().map(|c| c[i]),
                        valid: e.valid[i],
                    };
                    self.write_encoder(s, t, &sample)?;
                }
                2 => {
                    let sample = ReferenceSample {
                        position_m: r.position_m[i],
                        valid: r.valid[i],
                    };
                    self.write_reference(s, t, &sample)?;
                }
                3 => {
                    let sample = TruthSample {
                        position_m: tr.position_m[i],
                        velocity_mps: tr.velocity_mps[i],
                        accel_mps2: tr.accel_mps2[i],
                    };
                    self.write_truth(s, t, &sample)?;
                }
                _ => self.write_estimate(s, t, &estimates[i].1)?,
            }
        }
        debug_assert_eq!(idx, lens);
        // A reference channel with no samples still marks that the run had a reference.
        if run.reference.is_some() && r.is_empty() {
            let si = self.strut_index(s)?;
            self.start()?;
            self.channel(si, TopicKind::Reference)?;
        }
        if run.truth.is_some() && tr.t_ns.is_empty() {
            let si = self.strut_index(s)?;
            self.start()?;
            self.channel(si, TopicKind::Truth)?;
        }
        Ok(())
    }
}
