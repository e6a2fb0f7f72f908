# The seat force pad's log: time in s from the start, force in kN (the rider's weight included).
time: {column: t_s, unit: s, start: "2025-06-14T10:00:00Z"}
topics:
  /seat/force: {column: pad_force_kN, unit: kN}
