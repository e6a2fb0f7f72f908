# The body IMUs' log: vertical acceleration in g, gravity included (+1 g at rest).
time: {column: time_ms, unit: ms, start: "2025-06-14T10:00:00Z"}
topics:
  /imu/seat: {column: seat_az_g, unit: g, gravity_included: true}
  /imu/head: {column: helmet_az_g, unit: g, gravity_included: true}
