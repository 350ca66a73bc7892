//! The sample streams: accelerometer samples and blocks, encoder, reference and truth.

use super::AccelLayout;
use super::Stamp;
use super::writer::Pending;
use super::writer::RunWriter;
use super::writer::push_sample;
use super::writer::sanitize;
use super::writer::sanitize_opt;
use crate::error::IoError;
use crate::schema::AccelBlock;
use crate::schema::AccelBlockOut;
use crate::schema::AccelMsg;
use crate::schema::AccelSample;
use crate::schema::EncoderMsg;
use crate::schema::EncoderSample;
use crate::schema::ReferenceMsg;
use crate::schema::ReferenceSample;
use crate::schema::Timestamp;
use crate::schema::TopicKind;
use crate::schema::TruthMsg;
use crate::schema::TruthSample;

impl RunWriter {
    /// Writes one accelerometer sample. A NaN or infinite number is written as 0.0 and the sample
    /// as `valid: false`. With the block layout the sample is buffered into the current block.
    pub fn write_accel(
        &mut self,
        strut: &str,
        t: impl Into<Stamp>,
        sample: &AccelSample,
    ) -> Result<(), IoError> {
        let stamp = t.into();
        let si = self.strut_index(strut)?;
        self.check_open("write_accel")?;
        let mut s = *sample;
        s.accel_mps2 = sanitize(s.accel_mps2, &mut s.valid);
        s.cross_y_mps2 = sanitize_opt(s.cross_y_mps2, &mut s.valid);
        s.cross_z_mps2 = sanitize_opt(s.cross_z_mps2, &mut s.valid);
        s.temperature_c = sanitize_opt(s.temperature_c, &mut s.valid);
        let cols = [
            s.cross_y_mps2.is_some(),
            s.cross_z_mps2.is_some(),
            s.temperature_c.is_some(),
        ];
        {
            let st = &self.struts[si];
            if let Some(last) = st.last_accel_ns
                && stamp.log_ns < last
            {
                return Err(self.invalid(format!(
                    "topic /{strut}/accel: time went backwards from {last} ns to {} ns",
                    stamp.log_ns
                )));
            }
            if st.accel_columns.is_some_and(|c| c != cols) {
                return Err(self.invalid(format!(
                    "topic /{strut}/accel: optional fields must be present in every sample or in none (sample at {} ns differs)",
                    stamp.log_ns
                )));
            }
        }
        self.struts[si].last_accel_ns = Some(stamp.log_ns);
        self.struts[si].accel_columns = Some(cols);
        match self.struts[si].layout {
            AccelLayout::Samples => self.write_accel_msg(si, TopicKind::Accel, stamp, &s),
            AccelLayout::Blocks { block_len, .. } => self.push_block(si, stamp, &s, block_len),
        }
    }

    pub(super) fn write_accel_msg(
        &mut self,
        si: usize,
        kind: TopicKind,
        stamp: Stamp,
        s: &AccelSample,
    ) -> Result<(), IoError> {
        let msg = AccelMsg {
            timestamp: Timestamp::from_ns(stamp.log_ns),
            accel_mps2: s.accel_mps2,
            cross_y_mps2: s.cross_y_mps2,
            cross_z_mps2: s.cross_z_mps2,
            temperature_c: s.temperature_c,
            valid: s.valid,
        };
        self.encode(&msg)?;
        let cols = [
            s.cross_y_mps2.is_some(),
            s.cross_z_mps2.is_some(),
            s.temperature_c.is_some(),
            false,
        ];
        self.emit(si, kind, stamp, cols)
    }

    pub(super) fn push_block(
        &mut self,
        si: usize,
        stamp: Stamp,
        s: &AccelSample,
        block_len: usize,
    ) -> Result<(), IoError> {
        let t = stamp.log_ns;
        let fits = match &self.struts[si].pending {
            None => None,
            Some(p) => {
                let b = &p.block;
                let n = b.len() as u64;
                if n == 1 {
                    (t > b.t0_ns).then(|| t - b.t0_ns)
                } else {
                    let next = b
                        .period_ns
                        .checked_mul(n)
                        .and_then(|d| d.checked_add(b.t0_ns));
                    (next == Some(t)).then_some(b.period_ns)
                }
            }
        };
        if let Some(period) = fits {
            if let Some(p) = self.struts[si].pending.as_mut() {
                p.block.period_ns = period;
                push_sample(&mut p.block, s);
            }
        } else {
            self.flush_block(si)?;
            let mut block = AccelBlock {
                t0_ns: t,
                period_ns: 0,
                cross_y_mps2: s.cross_y_mps2.map(|_| Vec::new()),
                cross_z_mps2: s.cross_z_mps2.map(|_| Vec::new()),
                temperature_c: s.temperature_c.map(|_| Vec::new()),
                ..AccelBlock::default()
            };
            push_sample(&mut block, s);
            self.struts[si].pending = Some(Pending {
                block,
                publish_ns: stamp.publish_ns,
            });
        }
        if self.struts[si]
            .pending
            .as_ref()
            .is_some_and(|p| p.block.len() >= block_len)
        {
            self.flush_block(si)?;
        }
        Ok(())
    }

    /// Writes the strut's buffered block (and its decimated plotting samples).
    pub(super) fn flush_block(&mut self, si: usize) -> Result<(), IoError> {
        let Some(p) = self.struts[si].pending.take() else {
            return Ok(());
        };
        self.write_block_msg(si, &p.block, p.publish_ns)
    }

    pub(super) fn write_block_msg(
        &mut self,
        si: usize,
        b: &AccelBlock,
        publish_ns: u64,
    ) -> Result<(), IoError> {
        let out = AccelBlockOut {
            timestamp: Timestamp::from_ns(b.t0_ns),
            period_ns: b.period_ns,
            accel_mps2: &b.accel_mps2,
            cross_y_mps2: b.cross_y_mps2.as_deref(),
            cross_z_mps2: b.cross_z_mps2.as_deref(),
            temperature_c: b.temperature_c.as_deref(),
            valid: &b.valid,
        };
        self.encode(&out)?;
        let cols = [
            b.cross_y_mps2.is_some(),
            b.cross_z_mps2.is_some(),
            b.temperature_c.is_some(),
            false,
        ];
        self.emit(
            si,
            TopicKind::AccelBlock,
            Stamp {
                log_ns: b.t0_ns,
                publish_ns,
            },
            cols,
        )?;
        let decimation = match self.struts[si].layout {
            AccelLayout::Blocks {
                plot_decimation, ..
            } => plot_decimation as u64,
            AccelLayout::Samples => 0,
        };
        for i in 0..b.len() {
            let k = self.struts[si].accel_samples;
            self.struts[si].accel_samples += 1;
            if decimation > 0
                && k.is_multiple_of(decimation)
                && let Some(s) = b.sample(i)
            {
                let t = b.t_ns(i);
                self.write_accel_msg(si, TopicKind::Accel, t.into(), &s)?;
            }
        }
        Ok(())
    }

    /// Writes a whole block on `/S/accel_block` (the strut must have the block layout; the
    /// current partial block is written first). Non-finite numbers become 0.0 and their sample
    /// `valid: false`.
    pub fn write_accel_block(&mut self, strut: &str, block: &AccelBlock) -> Result<(), IoError> {
        let si = self.strut_index(strut)?;
        self.check_open("write_accel_block")?;
        if self.struts[si].layout == AccelLayout::Samples {
            return Err(self.invalid(format!(
                "strut {strut}: write_accel_block needs AccelLayout::Blocks"
            )));
        }
        let n = block.len();
        let bad_len = block.valid.len() != n
            || [
                &block.cross_y_mps2,
                &block.cross_z_mps2,
                &block.temperature_c,
            ]
            .into_iter()
            .flatten()
            .any(|c| c.len() != n);
        if n == 0 || bad_len {
            return Err(self.invalid(format!(
                "strut {strut}: accel block at {} ns must have one or more samples and equal column lengths",
                block.t0_ns
            )));
        }
        if n > 1 && block.period_ns == 0 {
            return Err(self.invalid(format!(
                "strut {strut}: accel block at {} ns has {n} samples and period_ns 0",
                block.t0_ns
            )));
        }
        if block
            .period_ns
            .checked_mul(n as u64 - 1)
            .and_then(|d| d.checked_add(block.t0_ns))
            .is_none()
        {
            return Err(self.invalid(format!(
                "strut {strut}: accel block at {} ns overflows the u64 ns clock",
                block.t0_ns
            )));
        }
        self.flush_block(si)?;
        let cols = [
            block.cross_y_mps2.is_some(),
            block.cross_z_mps2.is_some(),
            block.temperature_c.is_some(),
        ];
        if let Some(last) = self.struts[si].last_accel_ns
            && block.t0_ns < last
        {
            return Err(self.invalid(format!(
                "topic /{strut}/accel_block: time went backwards from {last} ns to {} ns",
                block.t0_ns
            )));
        }
        if self.struts[si].accel_columns.is_some_and(|c| c != cols) {
            return Err(self.invalid(format!(
                "topic /{strut}/accel_block: optional fields must be present in every block or in none (block at {} ns differs)",
                block.t0_ns
            )));
        }
        let mut b = block.clone();
        for i in 0..n {
            let mut v = b.valid[i];
            b.accel_mps2[i] = sanitize(b.accel_mps2[i], &mut v);
            for c in [
                &mut b.cross_y_mps2,
                &mut b.cross_z_mps2,
                &mut b.temperature_c,
            ]
            .into_iter()
            .flatten()
            {
                c[i] = sanitize(c[i], &mut v);
            }
            b.valid[i] = v;
        }
        self.struts[si].last_accel_ns = Some(b.t_ns(n - 1));
        self.struts[si].accel_columns = Some(cols);
        self.write_block_msg(si, &b, b.t0_ns)
    }

    /// Writes one encoder fix. A non-finite position is written as 0.0 with `valid: false`.
    pub fn write_encoder(
        &mut self,
        strut: &str,
        t: impl Into<Stamp>,
        sample: &EncoderSample,
    ) -> Result<(), IoError> {
        let stamp = t.into();
        let si = self.strut_index(strut)?;
        let mut valid = sample.valid;
        let msg = EncoderMsg {
            timestamp: Timestamp::from_ns(stamp.log_ns),
            position_m: sanitize(sample.position_m, &mut valid),
            count: sample.count,
            valid,
        };
        self.encode(&msg)?;
        self.emit(
            si,
            TopicKind::Encoder,
            stamp,
            [sample.count.is_some(), false, false, false],
        )
    }

    /// Writes one laser-reference reading. A non-finite position is written as 0.0 with
    /// `valid: false`.
    pub fn write_reference(
        &mut self,
        strut: &str,
        t: impl Into<Stamp>,
        sample: &ReferenceSample,
    ) -> Result<(), IoError> {
        let stamp = t.into();
        let si = self.strut_index(strut)?;
        let mut valid = sample.valid;
        let msg = ReferenceMsg {
            timestamp: Timestamp::from_ns(stamp.log_ns),
            position_m: sanitize(sample.position_m, &mut valid),
            valid,
        };
        self.encode(&msg)?;
        self.emit(si, TopicKind::Reference, stamp, [false; 4])
    }

    /// Writes one ground-truth sample. Truth has no `valid` flag, so a non-finite number is an
    /// error ([`IoError::InvalidInput`]).
    pub fn write_truth(
        &mut self,
        strut: &str,
        t: impl Into<Stamp>,
        sample: &TruthSample,
    ) -> Result<(), IoError> {
        let stamp = t.into();
        let si = self.strut_index(strut)?;
        if ![sample.position_m, sample.velocity_mps, sample.accel_mps2]
            .iter()
            .all(|x| x.is_finite())
        {
            return Err(self.invalid(format!(
                "topic /{strut}/truth: non-finite truth at {} ns (truth has no valid flag)",
                stamp.log_ns
            )));
        }
        let msg = TruthMsg {
            timestamp: Timestamp::from_ns(stamp.log_ns),
            position_m: sample.position_m,
            velocity_mps: sample.velocity_mps,
            accel_mps2: sample.accel_mps2,
        };
        self.encode(&msg)?;
        self.emit(si, TopicKind::Truth, stamp, [false; 4])
    }
}
