rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 4468518414
  starting_time:
    nanoseconds_since_epoch: 1798126904561492561
  message_count: 808
  topics_with_message_count:
  - topic_metadata:
      name: /commutator_description
      type: std_msgs/msg/String
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 2147483647
          nsec: 4294967295
        lifespan:
          sec: 2147483647
          nsec: 4294967295
        liveliness: automatic
        liveliness_lease_duration:
          sec: 2147483647
          nsec: 4294967295
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18
    message_count: 1
  - topic_metadata:
      name: /gates
      type: bldc_interfaces/msg/GateCommand
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 2147483647
          nsec: 4294967295
        lifespan:
          sec: 2147483647
          nsec: 4294967295
        liveliness: automatic
        liveliness_lease_duration:
          sec: 2147483647
          nsec: 4294967295
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_4017895433a5e7e2489515564a4a899f23da0519aadaf288531281b62ff14ae3
    message_count: 373
  - topic_metadata:
      name: /hall
      type: bldc_interfaces/msg/HallStop
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 2147483647
          nsec: 4294967295
        lifespan:
          sec: 2147483647
          nsec: 4294967295
        liveliness: automatic
        liveliness_lease_duration:
          sec: 2147483647
          nsec: 4294967295
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_8f257a72fa7417058fe2721961c58ea28393fb458876f2de79167187e156506c
    message_count: 373
  - topic_metadata:
      name: /plant_description
      type: std_msgs/msg/String
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 2147483647
          nsec: 4294967295
        lifespan:
          sec: 2147483647
          nsec: 4294967295
        liveliness: automatic
        liveliness_lease_duration:
          sec: 2147483647
          nsec: 4294967295
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18
    message_count: 1
  - topic_metadata:
      name: /telemetry
      type: bldc_interfaces/msg/Telemetry
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 2147483647
          nsec: 4294967295
        lifespan:
          sec: 2147483647
          nsec: 4294967295
        liveliness: automatic
        liveliness_lease_duration:
          sec: 2147483647
          nsec: 4294967295
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_3b923fa90890578e5aef1123f8d7d67a4392f38703819b09da6387d59872e547
    message_count: 60
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - rated_3hall_0.mcap
  files:
  - path: rated_3hall_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1798126904561492561
    duration:
      nanoseconds: 4468518414
    message_count: 808
  custom_data:
    bldc_bag.loss: '{/commutator_description: {lost: 0, published: 1, publishers:
      1, received: 1}, /gates: {lost: 0, published: 373, publishers: 1, received:
      373}, /hall: {lost: 0, published: 373, publishers: 1, received: 373}, /plant_description:
      {lost: 0, published: 1, publishers: 1, received: 1}, /telemetry: {lost: 0, published:
      60, publishers: 1, received: 60}}'
    bldc_bag.lossless: 'true'
  ros_distro: jazzy
