rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  relative_file_paths:
  - rig_sine_sweep_0.mcap
  duration:
    nanoseconds: 99997999872
  starting_time:
    nanoseconds_since_epoch: 1750000000000000000
  message_count: 175000
  topics_with_message_count:
  - topic_metadata:
      name: /road/front
      type: geometry_msgs/msg/PointStamped
      serialization_format: cdr
      offered_qos_profiles: []
      type_description_hash: RIHS01_4c0296af86e01e562e9e0405d138a01537247580076c58ea38d7923ac1045897
    message_count: 25000
  - topic_metadata:
      name: /road/rear
      type: geometry_msgs/msg/PointStamped
      serialization_format: cdr
      offered_qos_profiles: []
      type_description_hash: RIHS01_4c0296af86e01e562e9e0405d138a01537247580076c58ea38d7923ac1045897
    message_count: 25000
  - topic_metadata:
      name: /imu/seat
      type: sensor_msgs/msg/Imu
      serialization_format: cdr
      offered_qos_profiles: []
      type_description_hash: RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b
    message_count: 50000
  - topic_metadata:
      name: /imu/head
      type: sensor_msgs/msg/Imu
      serialization_format: cdr
      offered_qos_profiles: []
      type_description_hash: RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b
    message_count: 50000
  - topic_metadata:
      name: /seat/force
      type: geometry_msgs/msg/WrenchStamped
      serialization_format: cdr
      offered_qos_profiles: []
      type_description_hash: RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77
    message_count: 25000
  compression_format: ''
  compression_mode: ''
  files:
  - path: rig_sine_sweep_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1750000000000000000
    duration:
      nanoseconds: 99997999872
    message_count: 175000
  custom_data:
    writer: moto_vib_ros
    synthetic: 'true'
    description: 'SYNTHETIC rig test: log sine sweep 0.1-20 Hz, 15 mm, both wheels
      (paper eq. 2)'
  ros_distro: jazzy
