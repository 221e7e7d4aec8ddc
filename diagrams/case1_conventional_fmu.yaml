# Case1, conventional actuation, with the four DC motors and both leg plants as FMI 2.0 FMUs
# (fmus/dc_motor, fmus/leg_plant; build them with `legcosim build-fmus`). Everything else is
# case1_conventional.yaml: a block defined again here replaces the Python block of the same
# name, with the same ports, and the connections are the included ones.
#   legcosim run diagrams/case1_conventional_fmu.yaml --set force.F=43 --out runs/c1conv43fmu
# The FMUs take the Python blocks' parameter words: `start: reference`, `leg: stance`
# or `swing` (Enumerations), the motor's `dob: true` from `motor` (a Boolean).
# Traces equal case1_conventional.yaml's to rounding (tests/test_fmu_plants.py).
include: [case1_conventional.yaml]
blocks:
  plant_st: {type: fmu, path: ../fmus/build/leg_plant_fmi2.fmu, from: links, leg: stance, start: reference}
  plant_sw: {type: fmu, path: ../fmus/build/leg_plant_fmi2.fmu, from: links, leg: swing, start: reference}
  m_st_ank: {type: fmu, path: ../fmus/build/dc_motor_fmi2.fmu, from: motor, ratio: $ratio.conv, start: reference}
  m_st_kne: {type: fmu, path: ../fmus/build/dc_motor_fmi2.fmu, from: motor, ratio: $ratio.conv, start: reference}
  m_sw_hip: {type: fmu, path: ../fmus/build/dc_motor_fmi2.fmu, from: motor, ratio: $ratio.conv, start: reference}
  m_sw_kne: {type: fmu, path: ../fmus/build/dc_motor_fmi2.fmu, from: motor, ratio: $ratio.conv, start: reference}
