"""The behaviors of thesis §3.2.2-3.2.4, one module each.

External (a force each, eq. (1) with Table 1 parameters): target reaching, obstacle avoidance,
robot separation, heuristic wander, adaptive wander, communication, environment monitor.
Internal (no force; they drive the suppress/inhibit/reset buses): state evaluation, physical
situation. ``base`` holds what a behavior of Fig 12 takes and gives.
"""
