//! Writes the seed corpora of the fuzz targets into `seeds/<target>/` (run from `fuzz/`:
//! `cargo run --release --bin gen_seeds`). Every seed is ≤ 50 kB: the first 20 ms of a
//! simulated `gao2007` run (and of an `inclined_compliant` one for the two-strut file), written
//! by `strut_io` with each compression and accelerometer layout, one with estimates, one cut
//! short (a truncated recording).

use std::path::Path;

use strut_io::{
    AccelLayout, Compression, EstimateSample, TopicKind, WriterOptions, write_run,
    write_run_with_estimates, write_runs,
};
use strut_kf::strut::run::{AccelStream, PositionStream, Run, Truth};

const CUT_NS: u64 = 20_000_000;

fn keep<T: Clone>(t: &[u64], v: &[T]) -> Vec<T> {
    v.iter()
        .zip(t)
        .filter(|(_, t)| **t < CUT_NS)
        .map(|(x, _)| x.clone())
        .collect()
}

fn cut_pos(p: &PositionStream) -> PositionStream {
    PositionStream {
        t_ns: keep(&p.t_ns, &p.t_ns),
        position_m: keep(&p.t_ns, &p.position_m),
        count: p.count.as_ref().map(|c| keep(&p.t_ns, c)),
        valid: keep(&p.t_ns, &p.valid),
    }
}

fn short_run(preset: &str, strut: &str, seed: u64) -> Run {
    let cfg = strut_sim::SimConfig::preset(preset).expect("preset");
    let r = strut_sim::simulate(&cfg, seed).expect("simulate");
    let a = &r.accel;
    let t = &a.t_ns;
    let accel = AccelStream {
        t_ns: keep(t, t),
        accel_mps2: keep(t, &a.accel_mps2),
        cross_y_mps2: a.cross_y_mps2.as_ref().map(|c| keep(t, c)),
        cross_z_mps2: a.cross_z_mps2.as_ref().map(|c| keep(t, c)),
        temperature_c: a.temperature_c.as_ref().map(|c| keep(t, c)),
        valid: keep(t, &a.valid),
    };
    let truth = r.truth.as_ref().map(|tr| Truth {
        t_ns: keep(&tr.t_ns, &tr.t_ns),
        position_m: keep(&tr.t_ns, &tr.position_m),
        velocity_mps: keep(&tr.t_ns, &tr.velocity_mps),
        accel_mps2: keep(&tr.t_ns, &tr.accel_mps2),
    });
    Run {
        strut: strut.to_owned(),
        accel,
        encoder: cut_pos(&r.encoder),
        reference: r.reference.as_ref().map(cut_pos),
        truth,
        metadata: vec![
            ("sim.preset".into(), preset.into()),
            ("note".into(), "seed".into()),
        ],
    }
}

fn size_ok(p: &Path) {
    let n = std::fs::metadata(p).expect("seed").len();
    assert!(n <= 50_000, "{} is {n} B", p.display());
    println!("{:>7} B  {}", n, p.display());
}

fn main() {
    let root = Path::new("seeds");
    for d in ["read_mutated", "read_bytes", "json_messages", "fusion_ops"] {
        std::fs::create_dir_all(root.join(d)).expect("seed dir");
    }
    let run = short_run("gao2007", "strut", 7);
    let mcap_dir = root.join("read_mutated");
    let blocks = AccelLayout::Blocks {
        block_len: 64,
        plot_decimation: 10,
    };
    let files = [
        ("zstd_samples.mcap", Compression::Zstd, AccelLayout::Samples),
        ("lz4_blocks.mcap", Compression::Lz4, blocks),
        ("none_samples.mcap", Compression::None, AccelLayout::Samples),
        ("none_blocks.mcap", Compression::None, blocks),
    ];
    for (name, comp, layout) in files {
        let p = mcap_dir.join(name);
        let opts = WriterOptions::with_compression(comp).accel_layout(layout);
        write_run(&p, &run, &opts).expect("write");
        size_ok(&p);
    }
    // With estimates.
    let est: Vec<(u64, EstimateSample)> = run
        .encoder
        .t_ns
        .iter()
        .zip(&run.encoder.position_m)
        .map(|(&t, &p)| {
            (
                t,
                EstimateSample {
                    position_m: p,
                    sigma_position_m: 1e-6,
                    innovation_m: Some(1e-7),
                    nis: Some(0.5),
                    flags: vec!["gated".into()],
                    ..EstimateSample::default()
                },
            )
        })
        .collect();
    let p = mcap_dir.join("estimates.mcap");
    write_run_with_estimates(
        &p,
        &run,
        &est,
        &WriterOptions::with_compression(Compression::None),
    )
    .expect("write");
    size_ok(&p);
    // Two struts.
    let leg = short_run("inclined_compliant", "leg1", 8);
    let p = mcap_dir.join("two_struts.mcap");
    write_runs(
        &p,
        &[run.clone(), leg],
        &WriterOptions::with_compression(Compression::Zstd),
    )
    .expect("write");
    size_ok(&p);
    // Truncated: the uncompressed file cut at 60 %.
    let full = std::fs::read(mcap_dir.join("none_samples.mcap")).expect("read");
    let p = mcap_dir.join("truncated.mcap");
    std::fs::write(&p, &full[..full.len() * 3 / 5]).expect("write");
    size_ok(&p);
    // read_bytes: the MCAP magic and a tiny valid file, so that it starts past the magic.
    std::fs::write(root.join("read_bytes/magic"), b"\x89MCAP0\r\n").expect("write");
    std::fs::copy(
        mcap_dir.join("truncated.mcap"),
        root.join("read_bytes/truncated.mcap"),
    )
    .expect("copy");

    // json_messages: the messages of the uncompressed files as `[selector][json]` segments.
    for src in ["none_samples.mcap", "none_blocks.mcap", "estimates.mcap"] {
        let bytes = std::fs::read(mcap_dir.join(src)).expect("read");
        let mut out = Vec::new();
        let mut per_topic = std::collections::HashMap::new();
        for m in mcap::MessageStream::new(&bytes).expect("stream") {
            let m = m.expect("message");
            let Some((_, kind)) = strut_io::schema::parse_topic(&m.channel.topic) else {
                continue;
            };
            // A handful of messages a topic keeps the seed small.
            let n = per_topic.entry(m.channel.topic.clone()).or_insert(0);
            *n += 1;
            if *n > 6 {
                continue;
            }
            let ki = TopicKind::ALL
                .iter()
                .position(|k| *k == kind)
                .expect("kind") as u8;
            let dec = m
                .channel
                .metadata
                .get(strut_io::schema::CHANNEL_ROLE_KEY)
                .is_some();
            if !out.is_empty() {
                out.push(0xFF);
            }
            out.push(ki | if dec { 0x40 } else { 0 });
            out.extend_from_slice(&m.data);
        }
        let p = root
            .join("json_messages")
            .join(src.replace(".mcap", ".seg"));
        std::fs::write(&p, &out).expect("write");
        size_ok(&p);
    }

    // fusion_ops: a 64-byte paper configuration and 1 kHz accel + 100 Hz encoder at rest,
    // then a NaN sample, a backwards stamp and a jump.
    let mut ops = vec![0u8; 64];
    let mut push = |op: u8, dt: u64, v: f64| {
        ops.push(op);
        ops.extend_from_slice(&dt.to_le_bytes());
        ops.extend_from_slice(&v.to_bits().to_le_bytes());
    };
    push(3, 0, 0.1); // fix (f64), t = 0
    push(3 << 3 | 3, 0, 0.1); // fix (f32)
    push(5 << 3 | 1, 0, 0.1); // driver encoder
    for k in 1..200u64 {
        push(0, 1_000_000 / 16, 0.01); // small step: accel f64 (dt masked to < 2^20 ns)
        push(3 << 3, 0, 0.01); // accel f32, same time
        push(5 << 3, 0, 0.01); // driver accel
        if k % 10 == 0 {
            push(3, 0, 0.1);
            push(3 << 3 | 3, 0, 0.1);
            push(5 << 3 | 1, 0, 0.1);
        }
    }
    push(0, 1000, f64::NAN);
    push(2 << 6, 5, 0.0); // absolute time 5 ns: backwards
    push(3, 1000, 0.2); // jump
    push(7 << 3 | 1, 0, 1e-6); // kalman update
    std::fs::write(root.join("fusion_ops/rest.ops"), &ops).expect("write");
    println!("{:>7} B  seeds/fusion_ops/rest.ops", ops.len());
}
