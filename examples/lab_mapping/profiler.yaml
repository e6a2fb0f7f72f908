# The road profiler's log (examples/make_lab_logs.py): time in ms from the start, road in mm, speed in km/h.
time: {column: time_ms, unit: ms, start: "2025-06-14T10:00:00Z"}
topics:
  /road/front: {column: road_front_mm, unit: mm}
  /vehicle/speed: {column: speed_kmh, unit: km/h}
