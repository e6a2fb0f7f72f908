# The paper's 9-DOF motorcycle-rider model (Honda Wave RSX, 61 kg rider), Tables 1 and 2.
# Coupling as in section 4.1.1, eq. (5), with the errata of docs/paper_errata.md corrected:
# every element is a spring k [N/m] in parallel with a damper c [N s/m] between two nodes, or between
# a node and a road input. Assembly gives the physically signed M z'' + C z' + K z = F (eq. 1).
#
# As printed, the front wheel and handlebar (nodes 1, 4) are coupled only to each other and to the
# front road input, not to the chassis (erratum 3): reproduced here as printed. To give the front road
# a path to the rider, add an element between `handlebar` (or `front_wheel`) and `chassis`.
#
# k1 = k2 = 11173.1 N/m is ~10x below a real motorcycle tyre's radial stiffness (100-200 kN/m); the
# paper's numbers need the printed value, so it is the default here.
name: paper_9dof_honda_wave_rsx
source: "Dynamic response evaluation of vibration mitigation in motorcycles, Tables 1-2, eq. (5) corrected"
gravity_m_s2: 9.80665

nodes:                       # mass [kg]; paper_index is the paper's i in z_i
  - {name: front_wheel, mass: 12.0, paper_index: 1}
  - {name: rear_wheel, mass: 12.0, paper_index: 2}
  - {name: chassis, mass: 69.0, paper_index: 3}
  - {name: handlebar, mass: 4.0, paper_index: 4}
  - {name: seat, mass: 2.0, paper_index: 5}
  - {name: lower_torso, mass: 36.0, paper_index: 6}
  - {name: viscera, mass: 5.5, paper_index: 7}
  - {name: upper_torso, mass: 15.0, paper_index: 8}
  - {name: head, mass: 4.17, paper_index: 9}

inputs:                      # road displacement inputs [m]
  - {name: road_front, kind: road_displacement, wheel: front_wheel}
  - {name: road_rear, kind: road_displacement, wheel: rear_wheel}

elements:                    # stiffness [N/m], damping [N s/m]
  - {name: tyre_front, between: [front_wheel, road_front], stiffness: 11173.1, damping: 2156.0, paper: "k1, c1"}
  - {name: tyre_rear, between: [rear_wheel, road_rear], stiffness: 11173.1, damping: 4000.0, paper: "k2, c2"}
  - {name: rear_suspension, between: [rear_wheel, chassis], stiffness: 60000.0, damping: 4000.0, paper: "k3, c3"}
  - {name: front_fork_handlebar, between: [front_wheel, handlebar], stiffness: 9000.0, damping: 1500.0, paper: "k4, c4"}
  - {name: seat_cushion, between: [chassis, seat], stiffness: 19600.0, damping: 1500.0, paper: "k5, c5"}
  - {name: buttocks, between: [seat, lower_torso], stiffness: 49340.0, damping: 2475.0, paper: "k6, c6"}
  - {name: lower_torso_viscera, between: [lower_torso, viscera], stiffness: 20000.0, damping: 330.0, paper: "k7, c7"}
  - {name: viscera_upper_torso, between: [viscera, upper_torso], stiffness: 10000.0, damping: 200.0, paper: "k8, c8"}
  - {name: lower_upper_torso, between: [lower_torso, upper_torso], stiffness: 192000.0, damping: 909.1, paper: "k86, c86"}
  - {name: neck, between: [upper_torso, head], stiffness: 134400.0, damping: 250.0, paper: "k9, c9"}

seat: seat                   # the seat-pan node (z5): STH, AM, DPMI are ratios to its motion
head: head                   # the head/neck node (z9)
rider: [lower_torso, viscera, upper_torso, head]   # segments whose sum m_k a_k is the seat force (eq. 14)
