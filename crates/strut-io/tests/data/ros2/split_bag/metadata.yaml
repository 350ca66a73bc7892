rosbag2_bagfile_information:
  version: 5
  storage_identifier: mcap
  duration:
    nanoseconds: 199000000
  starting_time:
    nanoseconds_since_epoch: 1700000000000000000
  message_count: 270
  topics_with_message_count: []
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - split_bag_0.mcap
    - split_bag_1.mcap
  files: []
