//! The input options every reading command shares: a strut run file as it is, or a ROS 2 bag
//! with its mapping (`docs/ros2.md`). The command line only parses them; strut-io's
//! [`Input`] and [`Ros2Mapping::resolve`] decide what they mean.

use std::path::{Path, PathBuf};

use clap::Args;
use strut_io::Input;
use strut_io::ros2::{AccelAxis, MappingOverrides, Ros2Mapping, Ros2Options, Stamping};

use crate::common::CliError;

/// ROS 2 bag options (`docs/ros2.md`): a mapping file, or flags, or a file with flags that
/// override it.
#[derive(Debug, Clone, Default, Args)]
#[command(next_help_heading = "ROS 2 bags (docs/ros2.md)")]
pub struct RosArgs {
    /// Mapping of the bag's topics onto the strut (JSON, docs/ros2.md); the flags below
    /// override its fields.
    #[arg(long, value_name = "FILE.json")]
    pub ros2_map: Option<PathBuf>,
    /// The sensor_msgs/msg/Imu topic of the strut's accelerometer.
    #[arg(long, value_name = "TOPIC")]
    pub accel_topic: Option<String>,
    /// The strut's axis in the IMU frame: x, y, z, -x, -y, -z or a unit vector a,b,c;
    /// linear_acceleration (m/s²) is projected on it.
    #[arg(long, value_name = "x|y|z|a,b,c", allow_hyphen_values = true)]
    pub accel_axis: Option<AccelAxis>,
    /// The encoder topic: sensor_msgs/msg/JointState (with --joint), std_msgs/msg/Float64 or
    /// std_msgs/msg/Float64MultiArray (with --encoder-index).
    #[arg(long, value_name = "TOPIC")]
    pub encoder_topic: Option<String>,
    /// The strut's joint in the JointState messages.
    #[arg(long, value_name = "NAME")]
    pub joint: Option<String>,
    /// The element of a Float64MultiArray encoder topic (default 0).
    #[arg(long, value_name = "I")]
    pub encoder_index: Option<usize>,
    /// Metres per unit of the encoder's value (default 1: the joint reports metres; 0.001 for
    /// mm).
    #[arg(long, value_name = "M_PER_UNIT", allow_hyphen_values = true)]
    pub encoder_scale: Option<f64>,
    /// A laser reference topic (same types as the encoder).
    #[arg(long, value_name = "TOPIC")]
    pub reference_topic: Option<String>,
    /// The reference's joint (JointState reference topics).
    #[arg(long, value_name = "NAME")]
    pub reference_joint: Option<String>,
    /// The element of a Float64MultiArray reference topic (default 0).
    #[arg(long, value_name = "I")]
    pub reference_index: Option<usize>,
    /// Metres per unit of the reference's value (default 1).
    #[arg(long, value_name = "M_PER_UNIT", allow_hyphen_values = true)]
    pub reference_scale: Option<f64>,
    /// Which time a sample gets: the message's header stamp (default) or the recorder's
    /// log_time. Messages without a header (Float64, Float64MultiArray) always get log_time.
    #[arg(long, value_name = "header|log-time")]
    pub stamp: Option<Stamping>,
    /// A ROS 2 stamp that goes backwards is an error (default: the sample is dropped and
    /// counted, as the filter treats out-of-order samples).
    #[arg(long)]
    pub strict: bool,
}

impl RosArgs {
    /// The command's input at `path`; `strut` names the run's strut for a bag (default
    /// `strut`, or the mapping file's).
    pub fn open(&self, path: &Path, strut: Option<&str>) -> Result<Input, CliError> {
        Ok(Input::open_with(
            path,
            self.ros2_map.as_deref(),
            &self.overrides(strut),
            self.strict,
        )?)
    }

    /// The reading options of a bag these flags give.
    pub fn options(&self) -> Ros2Options {
        let mut opts = Ros2Options::default();
        opts.strict = self.strict;
        opts
    }

    /// The mapping fields these flags give.
    fn overrides(&self, strut: Option<&str>) -> MappingOverrides {
        let mut o = MappingOverrides::default();
        o.strut = strut.map(str::to_owned);
        o.stamp = self.stamp;
        o.accel_topic.clone_from(&self.accel_topic);
        o.accel_axis = self.accel_axis;
        o.encoder_topic.clone_from(&self.encoder_topic);
        o.joint.clone_from(&self.joint);
        o.encoder_index = self.encoder_index;
        o.encoder_scale_m_per_unit = self.encoder_scale;
        o.reference_topic.clone_from(&self.reference_topic);
        o.reference_joint.clone_from(&self.reference_joint);
        o.reference_index = self.reference_index;
        o.reference_scale_m_per_unit = self.reference_scale;
        o
    }

    /// The ROS 2 mapping these options give (`None` without any ROS 2 option).
    pub fn mapping(&self, strut: Option<&str>) -> Result<Option<Ros2Mapping>, CliError> {
        Ros2Mapping::resolve(self.ros2_map.as_deref(), &self.overrides(strut))
            .map_err(CliError::usage)
    }
}

/// The reading notes of an input (a bag's dropped or invalid samples) on stderr.
pub fn print_notes(input: &Input) {
    for n in input.notes() {
        eprintln!("strut: note: {}: {n}", input.path().display());
    }
}
