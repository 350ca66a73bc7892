//! Hexapod files (`docs/mcap-schema.md`, "Hexapod files"): six legs as the struts `leg1` …
//! `leg6` in the strut layout, the geometry in the `strut_kf.run` metadata, and Foxglove's
//! topics for the 3D panel — `/hexapod/pose` (`foxglove.PoseInFrame`), `/tf`
//! (`foxglove.FrameTransforms`, `base` → `platform`), `/hexapod/scene` (`foxglove.SceneUpdate`:
//! the six legs as lines and the tool point's 2σ position ellipsoid, magnified) — plus the
//! tracker and the truth as `foxglove.PoseInFrame` and the fused pose with its covariance on
//! `/hexapod/pose_estimate` (`strut_kf.HexapodEstimate`).
//!
//! The application functions of the hexapod live here too, so that `strut` and `strut_kf`
//! only parse and print: [`calibrate_hexapod`] (one configuration file per leg) and
//! [`fuse_hexapod_file`].

use std::path::Path;

use nalgebra::{Matrix3, Rotation3, SymmetricEigen, UnitQuaternion, Vector3};
use serde_json::{Value, json};
use strut_kf::hexapod::Pose;
use strut_kf::hexapod::fusion::{PoseEstimate, pose_flags, tool_point};
use strut_kf::hexapod::run::{
    Geometry, HexapodRun, PoseFit, PoseStream, fit_pose_model_error, fuse_run, keys, leg_setups,
    tracker_compensated_legs,
};
use strut_kf::strut::fusion::FusionConfig;

use crate::app::{AppError, Progress, TuneOptions, tune_run_with_progress};
use crate::config::ConfigFile;
use crate::error::IoError;
use crate::pipeline::EstimateEncoder;
use crate::read::{ReadOptions, read_recording};
use crate::write::{JsonChannel, RunWriter, WriteStats, WriterOptions};

/// Fused platform pose, `foxglove.PoseInFrame`.
pub const TOPIC_POSE: &str = "/hexapod/pose";
/// Fused pose with covariance and flags, `strut_kf.HexapodEstimate`.
pub const TOPIC_ESTIMATE: &str = "/hexapod/pose_estimate";
/// 6-DoF tracker, `foxglove.PoseInFrame`.
pub const TOPIC_TRACKER: &str = "/hexapod/tracker";
/// True pose (simulations), `foxglove.PoseInFrame`.
pub const TOPIC_TRUTH: &str = "/hexapod/true_pose";
/// `base` → `platform`, `foxglove.FrameTransforms`.
pub const TOPIC_TF: &str = "/tf";
/// Legs and the 2σ ellipsoid, `foxglove.SceneUpdate`.
pub const TOPIC_SCENE: &str = "/hexapod/scene";
/// Frame of the base.
pub const BASE_FRAME: &str = "base";
/// Frame of the platform.
pub const PLATFORM_FRAME: &str = "platform";
/// Metadata key of the scene entity giving the ellipsoid's magnification.
pub const MAGNIFICATION_KEY: &str = "ellipsoid_magnification";

/// Foxglove's JSON schemas, copied from `@foxglove/schemas` 2.1.0
/// (`require("@foxglove/schemas/jsonschema")`, `tools/mcap-ts-check` checks them).
pub mod foxglove {
    /// `foxglove.PoseInFrame`.
    pub const POSE_IN_FRAME: &str = include_str!("foxglove/PoseInFrame.json");
    /// `foxglove.FrameTransforms`.
    pub const FRAME_TRANSFORMS: &str = include_str!("foxglove/FrameTransforms.json");
    /// `foxglove.SceneUpdate`.
    pub const SCENE_UPDATE: &str = include_str!("foxglove/SceneUpdate.json");
}

/// The schema of `/hexapod/estimate`.
pub const HEXAPOD_ESTIMATE_SCHEMA: &str = r#"{
  "title": "strut_kf.HexapodEstimate",
  "description": "Fused platform pose (FK of the six fused legs) with its covariance",
  "type": "object",
  "properties": {
    "timestamp": {"type": "object", "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}, "required": ["sec", "nsec"]},
    "position_m": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}, "required": ["x", "y", "z"]},
    "orientation": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}, "required": ["x", "y", "z", "w"]},
    "covariance": {"type": "array", "items": {"type": "number"}, "minItems": 36, "maxItems": 36, "description": "6x6 row-major covariance of [x, y, z (m), rotation vector (rad, base frame)]"},
    "tool_position_m": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}, "required": ["x", "y", "z"]},
    "tool_sigma_m": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}, "required": ["x", "y", "z"]},
    "flags": {"type": "array", "items": {"type": "string", "enum": ["leg_degraded", "leg_missing", "fk_failed"]}},
    "valid": {"type": "boolean"}
  },
  "required": ["timestamp", "position_m", "orientation", "covariance", "tool_position_m", "tool_sigma_m", "flags", "valid"]
}
"#;

/// Options of [`write_hexapod`].
#[derive(Debug, Clone, PartialEq)]
pub struct HexapodWriteOptions {
    /// The strut writer's options.
    pub writer: WriterOptions,
    /// Rate of `/tf` and `/hexapod/scene`, Hz (the pose topics keep every sample).
    pub scene_rate_hz: f64,
    /// Magnification of the 2σ ellipsoid in the scene (stated in the entity's metadata).
    pub magnification: f64,
}

impl Default for HexapodWriteOptions {
    fn default() -> Self {
        Self {
            writer: WriterOptions::default(),
            scene_rate_hz: 100.0,
            magnification: 1000.0,
        }
    }
}

fn stamp(t_ns: u64) -> Value {
    json!({"sec": t_ns / 1_000_000_000, "nsec": t_ns % 1_000_000_000})
}

fn finite_or_zero(x: f64) -> f64 {
    if x.is_finite() { x } else { 0.0 }
}

fn v3(p: [f64; 3]) -> Value {
    json!({"x": finite_or_zero(p[0]), "y": finite_or_zero(p[1]), "z": finite_or_zero(p[2])})
}

fn quat(q: [f64; 4]) -> Value {
    json!({"x": q[0], "y": q[1], "z": q[2], "w": q[3]})
}

fn pose_json(p: &Pose<f64>) -> Value {
    json!({"position": v3(p.position_m()), "orientation": quat(p.quat_xyzw())})
}

/// `foxglove.PoseInFrame` of `pose` in the base frame.
pub fn pose_in_frame(t_ns: u64, pose: &Pose<f64>) -> Value {
    json!({"timestamp": stamp(t_ns), "frame_id": BASE_FRAME, "pose": pose_json(pose)})
}

/// `foxglove.FrameTransforms` holding `base` → `platform`.
pub fn frame_transforms(t_ns: u64, pose: &Pose<f64>) -> Value {
    json!({"transforms": [{
        "timestamp": stamp(t_ns),
        "parent_frame_id": BASE_FRAME,
        "child_frame_id": PLATFORM_FRAME,
        "translation": v3(pose.position_m()),
        "rotation": quat(pose.quat_xyzw()),
    }]})
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Value {
    json!({"r": r, "g": g, "b": b, "a": a})
}

/// The 2σ ellipsoid of a 3×3 position covariance: orientation (principal axes) and the
/// diameters `2·2σ_k·magnification` along them, m.
pub fn ellipsoid(cov_m2: &Matrix3<f64>, magnification: f64) -> ([f64; 4], [f64; 3]) {
    let sym = (cov_m2 + cov_m2.transpose()) * 0.5;
    let eig = SymmetricEigen::new(sym);
    let mut axes = eig.eigenvectors;
    if axes.determinant() < 0.0 {
        let c = -axes.column(2);
        axes.set_column(2, &c);
    }
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(axes));
    let qq = q.quaternion();
    let size = eig
        .eigenvalues
        .map(|l| finite_or_zero(4.0 * l.max(0.0).sqrt() * magnification));
    ([qq.i, qq.j, qq.k, qq.w], [size[0], size[1], size[2]])
}

/// `foxglove.SceneUpdate` of the machine at `pose`: the six legs as a line list (base joint →
/// platform joint), the platform's outline, and the tool point's 2σ position ellipsoid from
/// `tool_cov_m2` (when given) as a sphere primitive magnified `magnification` times.
pub fn scene_update(
    t_ns: u64,
    geometry: &Geometry,
    pose: &Pose<f64>,
    tool_cov_m2: Option<&Matrix3<f64>>,
    magnification: f64,
) -> Value {
    let rot = pose.orientation();
    let t = Vector3::from(pose.position_m());
    let joint = |i: usize| t + rot * Vector3::from(geometry.platform_m[i]);
    let mut points = Vec::with_capacity(12);
    for i in 0..6 {
        points.push(v3(geometry.base_m[i]));
        let j = joint(i);
        points.push(v3([j.x, j.y, j.z]));
    }
    let outline: Vec<Value> = (0..6)
        .map(|i| {
            let j = joint(i);
            v3([j.x, j.y, j.z])
        })
        .collect();
    let identity = json!({"position": v3([0.0; 3]), "orientation": quat([0.0, 0.0, 0.0, 1.0])});
    let line = |kind: u8, pts: Vec<Value>, c: Value| {
        json!({
            "type": kind, "pose": identity.clone(), "thickness": 0.01, "scale_invariant": false,
            "points": pts, "color": c, "colors": [], "indices": []
        })
    };
    let mut spheres = Vec::new();
    if let Some(cov) = tool_cov_m2 {
        let (p, _) = tool_point(pose, &nalgebra::Matrix6::zeros(), &geometry.tool_offset_m);
        let (q, size) = ellipsoid(cov, magnification);
        spheres.push(json!({
            "pose": {"position": v3(p), "orientation": quat(q)},
            "size": v3(size),
            "color": color(1.0, 0.3, 0.1, 0.5),
        }));
    }
    json!({
        "deletions": [],
        "entities": [{
            "timestamp": stamp(t_ns),
            "frame_id": BASE_FRAME,
            "id": "hexapod",
            "lifetime": {"sec": 0, "nsec": 0},
            "frame_locked": false,
            "metadata": [
                {"key": MAGNIFICATION_KEY, "value": format!("{magnification}")},
                {"key": "ellipsoid", "value": "2 sigma tool-point position, diameters magnified"},
            ],
            "arrows": [], "cubes": [], "spheres": spheres, "cylinders": [],
            "lines": [
                line(2, points, color(0.2, 0.6, 1.0, 1.0)),
                line(1, outline, color(0.8, 0.8, 0.8, 1.0)),
            ],
            "triangles": [], "texts": [], "models": [],
        }],
    })
}

/// `strut_kf.HexapodEstimate` of a fused pose.
pub fn estimate_json(e: &PoseEstimate<f64>, tool_offset_m: &[f64; 3]) -> Value {
    let (p, cov3) = tool_point(&e.pose, &e.covariance, tool_offset_m);
    let finite = e.covariance.iter().all(|x| x.is_finite());
    let cov: Vec<f64> = (0..36)
        .map(|k| finite_or_zero(e.covariance[(k / 6, k % 6)]))
        .collect();
    let flags: Vec<&str> = pose_flags::NAMES
        .iter()
        .enumerate()
        .filter(|(i, _)| e.flags & (1 << i) != 0)
        .map(|(_, n)| *n)
        .collect();
    json!({
        "timestamp": stamp(e.t_ns),
        "position_m": v3(e.pose.position_m()),
        "orientation": quat(e.pose.quat_xyzw()),
        "covariance": cov,
        "tool_position_m": v3(p),
        "tool_sigma_m": v3([
            cov3[(0, 0)].max(0.0).sqrt(),
            cov3[(1, 1)].max(0.0).sqrt(),
            cov3[(2, 2)].max(0.0).sqrt(),
        ]),
        "flags": flags,
        "valid": finite && e.flags & pose_flags::FK_FAILED == 0,
    })
}

struct Channels {
    pose: JsonChannel,
    estimate: JsonChannel,
    tf: JsonChannel,
    scene: JsonChannel,
}

/// Writes a hexapod run (and its fused poses and leg estimates, when given) to a new file.
///
/// # Errors
/// The writer's; [`IoError::InvalidInput`] for a run that is not six legs.
pub fn write_hexapod(
    path: impl AsRef<Path>,
    run: &HexapodRun,
    estimates: Option<&[PoseEstimate<f64>]>,
    opts: &HexapodWriteOptions,
) -> Result<WriteStats, IoError> {
    let path = path.as_ref();
    run.validate().map_err(|e| IoError::InvalidInput {
        path: path.to_path_buf(),
        detail: format!("not a hexapod run: {e}"),
    })?;
    let mut w = RunWriter::create(path, &opts.writer)?;
    // File-level keys (geometry, the run's record) once; each leg's own keys beside them (a
    // leg read back from a file also carries the file's keys: those are not repeated).
    let mut file_keys = std::collections::BTreeSet::new();
    let file_meta = run.geometry.to_metadata();
    for (k, v) in file_meta.iter().chain(&run.metadata) {
        if file_keys.insert(k.clone()) {
            w.set_metadata(k, v)?;
        }
    }
    for leg in &run.legs {
        w.add_strut(&leg.strut)?;
        let mut seen = std::collections::BTreeSet::new();
        for (k, v) in &leg.metadata {
            if !k.starts_with("hexapod.") && !file_keys.contains(k) && seen.insert(k.clone()) {
                w.set_strut_metadata(&leg.strut, k, v)?;
            }
        }
    }
    let pose_schema = foxglove::POSE_IN_FRAME;
    for (topic, stream) in [(TOPIC_TRACKER, &run.tracker), (TOPIC_TRUTH, &run.truth)] {
        if let Some(s) = stream {
            let mut ch = w.add_json_channel(topic, "foxglove.PoseInFrame", pose_schema)?;
            for k in 0..s.len() {
                if let Some(p) = s.pose(k) {
                    w.write_json(&mut ch, s.t_ns[k], &pose_in_frame(s.t_ns[k], &p))?;
                }
            }
        }
    }
    let mut chans = Channels {
        pose: w.add_json_channel(TOPIC_POSE, "foxglove.PoseInFrame", pose_schema)?,
        estimate: w.add_json_channel(
            TOPIC_ESTIMATE,
            "strut_kf.HexapodEstimate",
            HEXAPOD_ESTIMATE_SCHEMA,
        )?,
        tf: w.add_json_channel(
            TOPIC_TF,
            "foxglove.FrameTransforms",
            foxglove::FRAME_TRANSFORMS,
        )?,
        scene: w.add_json_channel(TOPIC_SCENE, "foxglove.SceneUpdate", foxglove::SCENE_UPDATE)?,
    };
    let every_ns = (1e9 / opts.scene_rate_hz.max(1e-3)) as u64;
    let mut next_scene = 0_u64;
    let g = &run.geometry;
    if let Some(est) = estimates {
        for e in est {
            if e.flags & pose_flags::FK_FAILED == 0 {
                w.write_json(&mut chans.pose, e.t_ns, &pose_in_frame(e.t_ns, &e.pose))?;
            }
            w.write_json(
                &mut chans.estimate,
                e.t_ns,
                &estimate_json(e, &g.tool_offset_m),
            )?;
            if e.t_ns >= next_scene {
                next_scene = e.t_ns + every_ns;
                let (_, cov3) = tool_point(&e.pose, &e.covariance, &g.tool_offset_m);
                w.write_json(&mut chans.tf, e.t_ns, &frame_transforms(e.t_ns, &e.pose))?;
                let scene = scene_update(e.t_ns, g, &e.pose, Some(&cov3), opts.magnification);
                w.write_json(&mut chans.scene, e.t_ns, &scene)?;
            }
        }
        let mut enc = EstimateEncoder::default();
        for (i, leg) in run.legs.iter().enumerate() {
            let samples: Vec<_> = est
                .iter()
                .map(|e| (e.t_ns, enc.sample(&e.legs[i], None).clone()))
                .collect();
            w.write_run_with_estimates(leg, &samples)?;
        }
    } else {
        // No estimates: the 3D panel shows the truth, else the tracker.
        if let Some(s) = run.truth.as_ref().or(run.tracker.as_ref()) {
            for k in 0..s.len() {
                let Some(p) = s.pose(k) else { continue };
                let t = s.t_ns[k];
                if t >= next_scene {
                    next_scene = t + every_ns;
                    w.write_json(&mut chans.tf, t, &frame_transforms(t, &p))?;
                    w.write_json(
                        &mut chans.scene,
                        t,
                        &scene_update(t, g, &p, None, opts.magnification),
                    )?;
                }
            }
        }
        for leg in &run.legs {
            w.write_run(leg)?;
        }
    }
    w.finish()
}

/// Bytes at the start of a file that [`is_hexapod_file`] reads, at most.
const SNIFF_BYTES: u64 = 1 << 20;

fn u32_at(b: &[u8], at: usize) -> Option<usize> {
    let s = b.get(at..at + 4)?;
    Some(u32::from_le_bytes([s[0], s[1], s[2], s[3]]) as usize)
}

/// Whether the `strut_kf.run` metadata record at the start of `bytes` (an MCAP file's first
/// bytes) holds `key`. Records are walked from the header (chunks skipped whole: the writer puts
/// its metadata before any message, after at most a chunk of schemas and channels); a
/// top-level message or the end of the data section ends the search.
fn run_metadata_has(bytes: &[u8], key: &str) -> bool {
    const MAGIC: &[u8] = b"\x89MCAP0\r\n";
    const OP_METADATA: u8 = 0x0C;
    const OP_MESSAGE: u8 = 0x05;
    const OP_DATA_END: u8 = 0x0F;
    if !bytes.starts_with(MAGIC) {
        return false;
    }
    let mut at = MAGIC.len();
    while let (Some(&op), Some(len)) = (bytes.get(at), bytes.get(at + 1..at + 9)) {
        let len = u64::from_le_bytes([
            len[0], len[1], len[2], len[3], len[4], len[5], len[6], len[7],
        ]);
        let body = at + 9;
        let Some(end) = usize::try_from(len).ok().and_then(|l| body.checked_add(l)) else {
            return false;
        };
        match op {
            OP_MESSAGE | OP_DATA_END => return false,
            OP_METADATA => {
                let Some(rec) = bytes.get(body..end) else {
                    return false;
                };
                let Some(n) = u32_at(rec, 0) else {
                    return false;
                };
                if rec.get(4..4 + n) == Some(crate::schema::RUN_METADATA.as_bytes()) {
                    // Map: byte length, then length-prefixed key and value strings.
                    let mut p = 4 + n + 4;
                    while let Some(kl) = u32_at(rec, p) {
                        let k = rec.get(p + 4..p + 4 + kl);
                        let Some(vl) = u32_at(rec, p + 4 + kl) else {
                            return false;
                        };
                        if k == Some(key.as_bytes()) {
                            return true;
                        }
                        p += 8 + kl + vl;
                    }
                    return false;
                }
            }
            _ => {}
        }
        at = end;
    }
    false
}

/// Whether a run file is a hexapod's: its `strut_kf.run` metadata holds the geometry's base
/// joints. Reads at most the first MiB of the file.
///
/// # Errors
/// [`IoError::Open`] when the file cannot be read.
pub fn is_hexapod_file(path: impl AsRef<Path>) -> Result<bool, IoError> {
    use std::io::Read as _;
    let path = path.as_ref();
    let open = |source| IoError::Open {
        path: path.to_path_buf(),
        source,
    };
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .map_err(open)?
        .take(SNIFF_BYTES)
        .read_to_end(&mut bytes)
        .map_err(open)?;
    Ok(run_metadata_has(&bytes, keys::BASE_M))
}

/// Decodes a `foxglove.PoseInFrame` message.
fn pose_of_json(v: &Value) -> Option<Pose<f64>> {
    let p = &v["pose"]["position"];
    let q = &v["pose"]["orientation"];
    let f = |x: &Value| x.as_f64();
    Pose::new(
        [f(&p["x"])?, f(&p["y"])?, f(&p["z"])?],
        [f(&q["x"])?, f(&q["y"])?, f(&q["z"])?, f(&q["w"])?],
    )
    .ok()
}

fn bad(path: &Path, detail: String) -> IoError {
    IoError::InvalidInput {
        path: path.to_path_buf(),
        detail,
    }
}

/// Reads a hexapod file: the six legs, the geometry (from the file's metadata), the tracker
/// and the truth (from their `foxglove.PoseInFrame` topics, when present).
///
/// # Errors
/// The reader's; [`IoError::InvalidInput`] when the file lacks a leg or the geometry
/// (naming the missing key), or a pose message cannot be decoded.
pub fn read_hexapod(path: impl AsRef<Path>) -> Result<HexapodRun, IoError> {
    let path = path.as_ref();
    let rec = read_recording(path, None, &ReadOptions::default())?;
    let file_meta: Vec<(String, String)> = rec
        .metadata
        .iter()
        .find(|(name, _)| name == crate::schema::RUN_METADATA)
        .map(|(_, kv)| kv.clone())
        .unwrap_or_default();
    let geometry = Geometry::from_metadata(&file_meta).map_err(|e| {
        bad(
            path,
            format!("not a hexapod file, or its geometry is broken: {e} (the strut_kf.run metadata must hold {})", keys::REQUIRED.join(", ")),
        )
    })?;
    let mut legs = Vec::with_capacity(6);
    for i in 1..=6 {
        let name = format!("leg{i}");
        let leg = rec
            .run(&name)
            .ok_or_else(|| bad(path, format!("hexapod file without strut {name}")))?;
        legs.push(leg.clone());
    }
    let bytes = std::fs::read(path).map_err(|source| IoError::Open {
        path: path.to_path_buf(),
        source,
    })?;
    let mut tracker: Option<PoseStream> = None;
    let mut truth: Option<PoseStream> = None;
    let stream = mcap::MessageStream::new(&bytes).map_err(|source| IoError::Mcap {
        path: path.to_path_buf(),
        at: crate::error::Location::default(),
        source,
    })?;
    for m in stream {
        let m = m.map_err(|source| IoError::Mcap {
            path: path.to_path_buf(),
            at: crate::error::Location::default(),
            source,
        })?;
        let slot = match m.channel.topic.as_str() {
            TOPIC_TRACKER => &mut tracker,
            TOPIC_TRUTH => &mut truth,
            _ => continue,
        };
        let v: Value = serde_json::from_slice(&m.data)
            .map_err(|e| bad(path, format!("{}: not JSON: {e}", m.channel.topic)))?;
        let p = pose_of_json(&v).ok_or_else(|| {
            bad(
                path,
                format!(
                    "{} sequence {}: not a foxglove.PoseInFrame",
                    m.channel.topic, m.sequence
                ),
            )
        })?;
        let s = slot.get_or_insert_with(PoseStream::default);
        s.t_ns.push(m.log_time);
        s.position_m.push(p.position_m());
        s.quat_xyzw.push(p.quat_xyzw());
        s.valid.push(true);
    }
    for s in [&mut tracker, &mut truth].into_iter().flatten() {
        // Chunks come back in file order, which is time order per topic for our writer; sort
        // to be safe with other writers.
        let mut idx: Vec<usize> = (0..s.len()).collect();
        idx.sort_by_key(|&k| s.t_ns[k]);
        *s = PoseStream {
            t_ns: idx.iter().map(|&k| s.t_ns[k]).collect(),
            position_m: idx.iter().map(|&k| s.position_m[k]).collect(),
            quat_xyzw: idx.iter().map(|&k| s.quat_xyzw[k]).collect(),
            valid: idx.iter().map(|&k| s.valid[k]).collect(),
        };
    }
    let metadata = file_meta
        .into_iter()
        .filter(|(k, _)| {
            !k.starts_with("strut_kf.") && !keys::REQUIRED.contains(&k.as_str()) && k != keys::NAME
        })
        .collect();
    let run = HexapodRun {
        geometry,
        legs,
        tracker,
        truth,
        metadata,
    };
    run.validate()
        .map_err(|e| bad(path, format!("hexapod run: {e}")))?;
    Ok(run)
}

/// Most filter passes of each leg's search when the caller gives none: the default of
/// `strut hexapod-calibrate --max-evaluations` and of Python's `calibrate_hexapod`. A leg's
/// reference run is short and its search coarse-scanned first, so 120 passes reach the
/// refinement's tolerance (the hexapod table of docs/hexapod.md was taken with it).
pub const LEG_EVALUATIONS: usize = 120;

/// A hexapod's calibration: one configuration file per leg and the pose fit of their model
/// errors ([`calibrate_hexapod`]).
#[derive(Debug, Clone, PartialEq)]
pub struct HexapodCalibration {
    /// `leg1` … `leg6`, their `model_error_m` scaled by the pose fit (a note says by what).
    pub legs: Vec<ConfigFile>,
    /// The pose-level fit ([`fit_pose_model_error`]).
    pub pose_fit: PoseFit,
}

/// Each leg of a calibration run tuned like a strut (`strut tune`) on its tracker-compensated
/// run against its tracker-derived reference, then the six legs' model errors fitted together
/// for the pose ([`fit_pose_model_error`]): one configuration file per leg.
///
/// # Errors
/// [`AppError::Core`] without a tracker or when a leg cannot be tuned or the pose fit fails.
pub fn calibrate_hexapod(
    run: &HexapodRun,
    source: &str,
    max_evaluations: usize,
) -> Result<HexapodCalibration, AppError> {
    calibrate_hexapod_with_progress(run, source, max_evaluations, &|_, _| {})
}

/// [`calibrate_hexapod`], reporting the six tunings as one [`Progress`]: leg `i`'s pass `d` of
/// `t` planned is `i·t + d` of `6·t`.
///
/// # Errors
/// As [`calibrate_hexapod`].
pub fn calibrate_hexapod_with_progress(
    run: &HexapodRun,
    source: &str,
    max_evaluations: usize,
    progress: Progress<'_>,
) -> Result<HexapodCalibration, AppError> {
    let legs = tracker_compensated_legs(run).map_err(|error| AppError::Core {
        during: "compensating the legs with the tracker",
        error,
    })?;
    let opts = TuneOptions {
        max_evaluations,
        ..TuneOptions::default()
    };
    let n = legs.len();
    let mut files = legs
        .iter()
        .enumerate()
        .map(|(i, leg)| {
            let leg_progress = |d: usize, t: usize| progress(i * t + d.min(t), n * t);
            tune_run_with_progress(leg, source, &opts, &leg_progress).map(|t| t.file)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut pairs = leg_pairs(run, &files);
    let pose_fit = fit_pose_model_error(run, &mut pairs).map_err(|error| AppError::Core {
        during: "fitting the legs' model errors to the pose",
        error,
    })?;
    for (f, (c, _)) in files.iter_mut().zip(&pairs) {
        f.notes.push(format!(
            "model_error_m = sqrt((s m)^2 + shared^2) of the pose fit: the leg's own fit m = {:.3e} m, s = {:.4}, shared_model_error_m = {:.3e} m ({:.1} % of {} calibration poses within chi2_3 95 % against the tracker, its noise {:.3e} m, {:.3e} rad)",
            f.fusion.model_error_m,
            pose_fit.factor,
            c.shared_model_error_m,
            pose_fit.within_chi2_95 * 100.0,
            pose_fit.poses,
            pose_fit.tracker_position_sigma_m,
            pose_fit.tracker_angle_sigma_rad
        ));
        f.fusion.model_error_m = c.model_error_m;
        f.fusion.shared_model_error_m = c.shared_model_error_m;
    }
    Ok(HexapodCalibration {
        legs: files,
        pose_fit,
    })
}

/// Each leg's filter and encoder latency (s): its configuration's, else the leg's
/// `encoder.latency_s` metadata, else 0.
fn leg_pairs(run: &HexapodRun, configs: &[ConfigFile]) -> Vec<(FusionConfig<f64>, f64)> {
    configs
        .iter()
        .zip(&run.legs)
        .map(|(c, leg)| {
            let lat = c
                .encoder_latency_s
                .or_else(|| leg.encoder_latency_meta_s())
                .unwrap_or(0.0);
            (c.fusion, lat)
        })
        .collect()
}

/// Fuses a hexapod run with one configuration file per leg (their encoder latencies, else the
/// leg's `encoder.latency_s` metadata).
///
/// # Errors
/// [`AppError::Usage`] unless six configurations are given; [`AppError::Core`] for the
/// fusion's errors.
pub fn fuse_hexapod(
    run: &HexapodRun,
    configs: &[ConfigFile],
) -> Result<Vec<PoseEstimate<f64>>, AppError> {
    if configs.len() != 6 {
        return Err(AppError::Usage(format!(
            "a hexapod needs six leg configurations (leg1 … leg6), got {}",
            configs.len()
        )));
    }
    let pairs = leg_pairs(run, configs);
    let setups = leg_setups(&run.geometry, &pairs).map_err(|error| AppError::Core {
        during: "leg setups",
        error,
    })?;
    fuse_run(run, &setups).map_err(|error| AppError::Core {
        during: "fusing the hexapod",
        error,
    })
}

/// Reads a hexapod file, fuses it and writes the legs' estimates and the pose to `output`.
/// Returns the estimates.
///
/// # Errors
/// [`AppError::Io`] for the files; [`fuse_hexapod`]'s.
pub fn fuse_hexapod_file(
    input: &Path,
    configs: &[ConfigFile],
    output: &Path,
    opts: &HexapodWriteOptions,
) -> Result<Vec<PoseEstimate<f64>>, AppError> {
    let run = read_hexapod(input).map_err(|e| AppError::Io(Box::new(e)))?;
    let est = fuse_hexapod(&run, configs)?;
    write_hexapod(output, &run, Some(&est), opts).map_err(|e| AppError::Io(Box::new(e)))?;
    Ok(est)
}

/// What `strut fuse` reports for a hexapod file.
#[derive(Debug, Clone, PartialEq)]
pub struct HexapodReport {
    /// Poses fused.
    pub poses: usize,
    /// Poses flagged with each of [`pose_flags::NAMES`].
    pub flagged: [usize; 3],
    /// Tool-point errors of the fused poses against the truth (simulated runs).
    pub fused: Option<strut_kf::hexapod::run::ToolErrors>,
    /// Tool-point errors of FK of the encoders alone against the truth.
    pub encoder_only: Option<strut_kf::hexapod::run::ToolErrors>,
}

/// Seconds at the start of a run left out of the report's errors (the filters settle).
pub const REPORT_SKIP_S: f64 = 0.5;

/// The report of a fused hexapod run (errors only where the run has a truth).
pub fn hexapod_report(
    run: &HexapodRun,
    estimates: &[PoseEstimate<f64>],
    encoder_latency_s: f64,
) -> HexapodReport {
    let mut flagged = [0; 3];
    for e in estimates {
        for (i, f) in flagged.iter_mut().enumerate() {
            if e.flags & (1 << i) != 0 {
                *f += 1;
            }
        }
    }
    let fused: Vec<_> = estimates
        .iter()
        .map(|p| (p.t_ns, p.pose, Some(p.covariance)))
        .collect();
    let enc: Vec<_> = strut_kf::hexapod::run::encoder_only_poses(run, encoder_latency_s)
        .map(|v| {
            v.into_iter()
                .filter_map(|(t, p)| p.map(|p| (t, p, None)))
                .collect()
        })
        .unwrap_or_default();
    HexapodReport {
        poses: estimates.len(),
        flagged,
        fused: strut_kf::hexapod::run::tool_errors(run, &fused, REPORT_SKIP_S).ok(),
        encoder_only: strut_kf::hexapod::run::tool_errors(run, &enc, REPORT_SKIP_S).ok(),
    }
}

/// The encoder latency that [`hexapod_report`] gives FK of the encoders alone for a fuse with
/// `configs`: leg 1's configured latency, else 0 (what `strut fuse` and `strut_kf.fuse_hexapod`
/// report).
pub fn report_latency_s(configs: &[ConfigFile]) -> f64 {
    configs
        .first()
        .and_then(|c| c.encoder_latency_s)
        .unwrap_or(0.0)
}

/// The file name of leg `i` (1–6)'s configuration in a hexapod configuration folder.
pub fn leg_config_name(i: usize) -> String {
    format!("leg{i}.json")
}

/// Reads `leg1.json` … `leg6.json` from a folder written by `strut hexapod-calibrate`.
///
/// # Errors
/// [`AppError::Config`] naming the file that is missing or broken.
pub fn read_leg_configs(dir: &Path) -> Result<Vec<ConfigFile>, AppError> {
    (1..=6)
        .map(|i| {
            crate::config::read_config_file(dir.join(leg_config_name(i)))
                .map_err(|e| AppError::Config(Box::new(e)))
        })
        .collect()
}

/// Writes `leg1.json` … `leg6.json` into `dir` (created).
///
/// # Errors
/// [`AppError::Config`] when a file cannot be written.
pub fn write_leg_configs(dir: &Path, configs: &[ConfigFile]) -> Result<(), AppError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| AppError::Usage(format!("cannot create {}: {e}", dir.display())))?;
    for (i, c) in configs.iter().enumerate() {
        crate::config::write_config_file(dir.join(leg_config_name(i + 1)), c)
            .map_err(|e| AppError::Config(Box::new(e)))?;
    }
    Ok(())
}
