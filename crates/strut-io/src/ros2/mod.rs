//! ROS 2 bags as runs: MCAP files with `ros2msg` schemas and CDR messages (one file, or a
//! `ros2 bag record` directory), read into the core's run model through a [`Ros2Mapping`]
//! (`docs/ros2.md`).
//!
//! The accelerometer is a `sensor_msgs/msg/Imu` topic's `linear_acceleration` (m/s²) along an
//! axis of the IMU frame; the encoder (and an optional reference) a `sensor_msgs/msg/JointState`
//! joint, or a `std_msgs/msg/Float64` / `Float64MultiArray` topic, times a scale in m per unit.
//! Messages are decoded by the `cdr` crate into serde structs of the ROS 2 types ([`msgs`]),
//! after each channel's schema record has been checked against them.

mod bag;
mod mapping;
mod msgdef;
pub mod msgs;
mod reader;
mod stream;

pub use bag::{METADATA_FILE, is_bag_dir, recording_files};
pub use mapping::{
    AccelAxis, AccelMapping, MAPPING_FORMAT, MAPPING_VERSION, MappingOverrides, PositionMapping,
    Ros2Mapping, Stamping,
};
pub use msgdef::check as check_schema;
pub(crate) use reader::read_bag;
pub use reader::{
    DroppedAt, ROS2_MESSAGE_ENCODING, ROS2_SCHEMA_ENCODING, Ros2Options, Ros2Report, Ros2Run,
    STREAM_NAMES, is_ros2_file, read_ros2,
};
pub(crate) use stream::ReportSlot;
pub use stream::Ros2Events;
