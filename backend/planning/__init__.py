"""Planning for antagonistic joints and the cannula (issue 11, sections 3-4): pure, no clocks, no I/O.

angle_trajectory: the joint-angle trajectory formats; planner: angle -> per-wire
temperature programs with the fewest switches; period_fit: the joints' widths in
one PWM period; kinematics: the cannula's tip; joint_run: a headless check.
"""
