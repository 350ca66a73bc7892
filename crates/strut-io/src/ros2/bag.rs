//! A `ros2 bag record` directory: `metadata.yaml` beside one or more `.mcap` files, read as one
//! recording in the order the metadata lists them.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::IoError;

/// The name of a bag's metadata file.
pub const METADATA_FILE: &str = "metadata.yaml";

/// Largest metadata.yaml read, bytes (a bag of thousands of files is a few hundred kB).
const METADATA_MAX_BYTES: u64 = 16 << 20;

#[derive(Deserialize)]
struct MetadataFile {
    rosbag2_bagfile_information: BagInfo,
}

#[derive(Deserialize)]
struct BagInfo {
    #[serde(default)]
    storage_identifier: Option<String>,
    #[serde(default)]
    relative_file_paths: Vec<String>,
    #[serde(default)]
    files: Vec<FileInfo>,
}

#[derive(Deserialize)]
struct FileInfo {
    path: String,
}

fn bag_err(path: &Path, detail: impl Into<String>) -> IoError {
    IoError::Ros2 {
        path: path.to_path_buf(),
        detail: detail.into(),
    }
}

/// The MCAP files of a recording: a bag directory's files in the order of its
/// `metadata.yaml`, or the one file `path`. A directory without `metadata.yaml` is refused:
/// it is not one recording.
pub fn recording_files(path: &Path) -> Result<Vec<PathBuf>, IoError> {
    let meta = std::fs::metadata(path).map_err(|source| IoError::Open {
        path: path.to_path_buf(),
        source,
    })?;
    if !meta.is_dir() {
        return Ok(vec![path.to_path_buf()]);
    }
    let yaml_path = path.join(METADATA_FILE);
    if !yaml_path.is_file() {
        return Err(bag_err(
            path,
            format!(
                "a directory, not a regular file: without {METADATA_FILE} it is not one \
                 recording (a `ros2 bag record` directory has one); name a run's .mcap file or a \
                 bag directory, or fuse every run in it as a batch into an output directory \
                 (`strut fuse DIR -o OUTDIR/`)"
            ),
        ));
    }
    let len = std::fs::metadata(&yaml_path).map_or(0, |m| m.len());
    if len > METADATA_MAX_BYTES {
        return Err(bag_err(
            &yaml_path,
            format!("{len} bytes: larger than a bag's metadata ({METADATA_MAX_BYTES} at most)"),
        ));
    }
    let text = std::fs::read_to_string(&yaml_path).map_err(|source| IoError::Open {
        path: yaml_path.clone(),
        source,
    })?;
    let m: MetadataFile = serde_yaml_ng::from_str(&text)
        .map_err(|e| bag_err(&yaml_path, format!("not a rosbag2 metadata file: {e}")))?;
    let info = m.rosbag2_bagfile_information;
    if let Some(s) = &info.storage_identifier
        && s != "mcap"
    {
        return Err(bag_err(
            &yaml_path,
            format!(
                "the bag's storage is {s:?}; only \"mcap\" bags are read (record with `-s mcap`, or convert with `ros2 bag convert`)"
            ),
        ));
    }
    let names: Vec<String> = if info.relative_file_paths.is_empty() {
        info.files.into_iter().map(|f| f.path).collect()
    } else {
        info.relative_file_paths
    };
    if names.is_empty() {
        return Err(bag_err(&yaml_path, "the bag lists no files"));
    }
    let mut out = Vec::with_capacity(names.len());
    for n in names {
        let rel = Path::new(&n);
        // rosbag2 before Humble wrote the bag directory's name in front of each file.
        let p = if path.join(rel).is_file() {
            path.join(rel)
        } else {
            match rel.file_name() {
                Some(f) if path.join(f).is_file() => path.join(f),
                _ => {
                    return Err(bag_err(
                        &yaml_path,
                        format!("lists {n}, which is not in the bag directory"),
                    ));
                }
            }
        };
        if p.extension().and_then(|e| e.to_str()) != Some("mcap") {
            return Err(bag_err(
                &p,
                "not an .mcap file (compressed or sqlite3 bag files are not read)",
            ));
        }
        out.push(p);
    }
    Ok(out)
}

/// Whether `path` is a directory with a `metadata.yaml` (a ROS 2 bag).
pub fn is_bag_dir(path: &Path) -> bool {
    path.is_dir() && path.join(METADATA_FILE).is_file()
}
