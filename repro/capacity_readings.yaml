# Readings of the thesis' capacity rule (Sec. 4.3.1, Table 4.3) for a leg with muscles #1-#5.
# `legcosim reproduce` runs the muscle thresholds under each and reports them beside the
# diagrams' own reading (Table 4.3a per three-muscle set: 2/3 for every muscle); none is
# chosen from its result. Per reading: the rule in words, and the maximum joint torque of
# each of #2/#4/#5 and of each of #1/#3, as fractions of the conventional joint's tau_max.
whole_leg_equal_total:
  rule: >-
    Table 4.3a over the whole leg: the five muscles #1-#5 share the total of the
    conventional leg's three joint motors (hip, knee, ankle)
  muscles_2_4_5: 3/5
  hip_pairs_1_3: 3/5
hip_pairs_share_the_hip_motor:
  rule: >-
    Table 4.3a for #2/#4/#5 (the total of the knee and ankle motors, as the thesis
    simulated them); #1 and #3 share the conventional hip motor's total
  muscles_2_4_5: 2/3
  hip_pairs_1_3: 1/2
stance_equal_total:
  rule: >-
    Table 4.3a over the stance leg: all five stance muscles share the total of its two
    joint motors (knee, ankle)
  muscles_2_4_5: 2/5
  hip_pairs_1_3: 2/5
table_4_3b:
  rule: >-
    Table 4.3b: muscles sized so that the mono-bi set's maximum joint torque equals
    tau_max
  muscles_2_4_5: 1/2
  hip_pairs_1_3: 1/2
