# Equivalent surviving mutants of dob_control_ros/controllers/ctc.py (see README.md in this folder).
dob_control_ros.controllers.ctc.x_damping_torque__mutmut_3: >-
  np.asarray(qd) without dtype=float: a finite input keeps its values and the product with the float damping is
  float; a non-finite input is float already
dob_control_ros.controllers.ctc.x_damping_torque__mutmut_5: >-
  the same (the dtype argument removed)
dob_control_ros.controllers.ctc.x_damping_torque__mutmut_19: >-
  np.asarray(damping) without dtype=float: qd is float (first line), so the product is float whatever damping's type
dob_control_ros.controllers.ctc.x_damping_torque__mutmut_21: >-
  the same (the dtype argument removed)
