# Proposes anything, valid or not: for fuzzing the guards. Every bad proposal is a blocked decision.
name: random
p_admissible: 0.5
p_finish: 0.02
p_invalid: 0.05
