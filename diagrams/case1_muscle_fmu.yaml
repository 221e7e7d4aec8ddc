# Case1, muscle actuation, with the fifteen wire motors and both leg plants as FMI 3.0 FMUs
# (dc_motor_wire: the wire variant of fmus/dc_motor, in m and N; fmus/leg_plant; build them
# with `legcosim build-fmus`). Everything else is
# case1_muscle.yaml: a block defined again here replaces the Python block of the same name,
# with the same ports, and the connections are the included ones.
#   legcosim run diagrams/case1_muscle_fmu.yaml --set force.F=50 --out runs/c1mus50fmu
# The FMUs take the Python blocks' parameter words: `start: reference`, `leg: stance`
# or `swing` (Enumerations), the motor's `dob: true` from `motor` (a Boolean).
# Traces equal case1_muscle.yaml's to rounding (tests/test_fmu_plants.py); wall time in
# bench/fmu_muscle.py.
include: [case1_muscle.yaml]
blocks:
  plant_st: {type: fmu, path: ../fmus/build/leg_plant_fmi3.fmu, from: links, leg: stance, start: reference}
  plant_sw: {type: fmu, path: ../fmus/build/leg_plant_fmi3.fmu, from: links, leg: swing, start: reference}
  # stance wires e4 f4 e2 f2 e5 e1 f1 e3 f3
  m_e4:    {type: fmu, path: ../fmus/build/dc_motor_wire_fmi3.fmu, from: motor, ratio: $ratio.muscle, start: reference}
  m_f4:    {type: fmu, path: ../fmus/build/dc_motor_wire_fmi3.fmu, from: motor, ratio: $ratio.muscle, start: reference}
  m_e2:    {type: fmu, path: ../fmus/build/dc_motor_wire_fmi3.fmu, from: motor, ratio: $ratio.muscle, start: reference}
  m_f2:    {type: fmu, path: ../fmus/build/dc_motor_wire_fmi3.fmu, from: motor, ratio: $ratio.muscle, start: reference}
  m_e5:    {type: fmu, path: ../fmus/build/dc_motor_wire_fmi3.fmu, from: motor, ratio: $ratio.muscle, start: reference}
  m_st_e1: {type: fmu, path: ../fmus/build/dc_motor_wire_fmi3.fmu, from: motor, ratio: $ratio.muscle, start: reference}
  m_st_f1: {type: fmu, path: ../fmus/build/dc_motor_wire_fmi3.fmu, from: motor, ratio: $ratio.muscle, start: reference}
  m_st_e3: {type: fmu, path: ../fmus/build/dc_motor_wire_fmi3.fmu, from: motor, ratio: $ratio.muscle, start: reference}
  m_st_f3: {type: fmu, path: ../fmus/build/dc_motor_wire_fmi3.fmu, from: motor, ratio: $ratio.muscle, start: reference}
  # swing wires e1 f1 e2 f2 e3 f3
  m_e1:    {type: fmu, path: ../fmus/build/dc_motor_wire_fmi3.fmu, from: motor, ratio: $ratio.muscle, start: reference}
  m_f1:    {type: fmu, path: ../fmus/build/dc_motor_wire_fmi3.fmu, from: motor, ratio: $ratio.muscle, start: reference}
  m_sw_e2: {type: fmu, path: ../fmus/build/dc_motor_wire_fmi3.fmu, from: motor, ratio: $ratio.muscle, start: reference}
  m_sw_f2: {type: fmu, path: ../fmus/build/dc_motor_wire_fmi3.fmu, from: motor, ratio: $ratio.muscle, start: reference}
  m_e3:    {type: fmu, path: ../fmus/build/dc_motor_wire_fmi3.fmu, from: motor, ratio: $ratio.muscle, start: reference}
  m_f3:    {type: fmu, path: ../fmus/build/dc_motor_wire_fmi3.fmu, from: motor, ratio: $ratio.muscle, start: reference}
