# One MDF 4 file (examples/make_lab_logs.py --format mdf): three channel groups at three rates, each with
# its master channel `time` in s; the file's own start time is the clock (no `start` needed).
time: {column: time, unit: s}
topics:
  /road/front: {column: road_front_mm, unit: mm}
  /vehicle/speed: {column: speed_kmh, unit: km/h}
  /imu/seat: {column: seat_az_g, unit: g, gravity_included: true}
  /imu/head: {column: helmet_az_g, unit: g, gravity_included: true}
  /seat/force: {column: pad_force_kN, unit: kN}
