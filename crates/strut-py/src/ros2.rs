//! The ROS 2 keyword arguments of `read_run` and `fuse_file`: the flags of `strut`'s reading
//! commands (`docs/ros2.md`), handed to `strut_io::Input::open_with`. Conversion only.

use std::path::{Path, PathBuf};
use std::str::FromStr;

use pyo3::prelude::*;
use strut_io::Input;
use strut_io::ros2::{AccelAxis, MappingOverrides, Stamping};

use crate::error::{PyStrutErr, param_err};

/// `--ros2-map`, `--accel-topic`, … as keyword arguments.
#[derive(Debug, Default)]
pub struct RosKwargs {
    pub ros2_map: Option<PathBuf>,
    pub accel_topic: Option<String>,
    pub accel_axis: Option<String>,
    pub encoder_topic: Option<String>,
    pub joint: Option<String>,
    pub encoder_index: Option<usize>,
    pub encoder_scale: Option<f64>,
    pub reference_topic: Option<String>,
    pub reference_joint: Option<String>,
    pub reference_index: Option<usize>,
    pub reference_scale: Option<f64>,
    pub stamp: Option<String>,
    pub strict: bool,
}

impl RosKwargs {
    /// The input at `path`: a ROS 2 bag when any mapping argument is given, else a strut run
    /// file; `strut` names a bag's strut.
    pub fn input(&self, path: &Path, strut: Option<&str>) -> PyResult<Input> {
        let mut o = MappingOverrides::default();
        o.strut = strut.map(str::to_owned);
        o.stamp = parse::<Stamping>(self.stamp.as_deref(), "stamp")?;
        o.accel_topic.clone_from(&self.accel_topic);
        o.accel_axis = parse::<AccelAxis>(self.accel_axis.as_deref(), "accel_axis")?;
        o.encoder_topic.clone_from(&self.encoder_topic);
        o.joint.clone_from(&self.joint);
        o.encoder_index = self.encoder_index;
        o.encoder_scale_m_per_unit = self.encoder_scale;
        o.reference_topic.clone_from(&self.reference_topic);
        o.reference_joint.clone_from(&self.reference_joint);
        o.reference_index = self.reference_index;
        o.reference_scale_m_per_unit = self.reference_scale;
        Input::open_with(path, self.ros2_map.as_deref(), &o, self.strict)
            .map_err(|e| PyStrutErr(e).into())
    }
}

fn parse<T: FromStr<Err = String>>(s: Option<&str>, what: &str) -> PyResult<Option<T>> {
    s.map(|s| T::from_str(s).map_err(|e| param_err(format!("{what}: {e}"))))
        .transpose()
}
