rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  relative_file_paths:
  - iso8608_class_c_0.mcap
  duration:
    nanoseconds: 89997499904
  starting_time:
    nanoseconds_since_epoch: 1750000000000000000
  message_count: 113400
  topics_with_message_count:
  - topic_metadata:
      name: /road/front
      type: geometry_msgs/msg/PointStamped
      serialization_format: cdr
      offered_qos_profiles: []
      type_description_hash: RIHS01_4c0296af86e01e562e9e0405d138a01537247580076c58ea38d7923ac1045897
    message_count: 18000
  - topic_metadata:
      name: /vehicle/speed
      type: geometry_msgs/msg/TwistStamped
      serialization_format: cdr
      offered_qos_profiles: []
      type_description_hash: RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64
    message_count: 900
  - topic_metadata:
      name: /imu/seat
      type: sensor_msgs/msg/Imu
      serialization_format: cdr
      offered_qos_profiles: []
      type_description_hash: RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b
    message_count: 36000
  - topic_metadata:
      name: /imu/head
      type: sensor_msgs/msg/Imu
      serialization_format: cdr
      offered_qos_profiles: []
      type_description_hash: RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b
    message_count: 36000
  - topic_metadata:
      name: /seat/force
      type: geometry_msgs/msg/WrenchStamped
      serialization_format: cdr
      offered_qos_profiles: []
      type_description_hash: RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77
    message_count: 22500
  compression_format: ''
  compression_mode: ''
  files:
  - path: iso8608_class_c_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1750000000000000000
    duration:
      nanoseconds: 89997499904
    message_count: 113400
  custom_data:
    writer: moto_vib_ros
    synthetic: 'true'
    description: 'SYNTHETIC ride: ISO 8608 class C road at 23.56 km/h; front profile
      only; the plant''s rear wheel is delayed by the wheelbase (1.23 m)'
  ros_distro: jazzy
