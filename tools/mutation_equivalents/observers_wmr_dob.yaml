# Equivalent surviving mutants of dob_control_ros/observers/wmr_dob.py (see README.md in this folder).
# "dtype=float dropped": np.asarray keeps an integer input as integers; every value that then enters the arithmetic
# (cos/sin of a pose, products with the float gain or exosystem, place_poles) is exact and gives the same floats.
dob_control_ros.observers.wmr_dob.xǁUnknownDisturbanceObserverǁreset__mutmut_4: dtype=float dropped (see above)
dob_control_ros.observers.wmr_dob.xǁUnknownDisturbanceObserverǁreset__mutmut_6: dtype=float dropped (see above)
dob_control_ros.observers.wmr_dob.x_harmonic_exosystem__mutmut_3: >-
  dtype=float dropped: integer frequencies are written into the float W and compared exactly
dob_control_ros.observers.wmr_dob.x_harmonic_exosystem__mutmut_5: dtype=float dropped (as mutmut_3)
dob_control_ros.observers.wmr_dob.xǁHarmonicDisturbanceObserverǁ__init____mutmut_8: >-
  W.shape[1] for W.shape[0]: the exosystem matrix W is square (2m x 2m)
dob_control_ros.observers.wmr_dob.xǁHarmonicDisturbanceObserverǁ__init____mutmut_18: >-
  dtype=float dropped for the poles: integer poles compare, round and place (scipy converts) identically
dob_control_ros.observers.wmr_dob.xǁHarmonicDisturbanceObserverǁ__init____mutmut_20: dtype=float dropped (as mutmut_18)
dob_control_ros.observers.wmr_dob.xǁHarmonicDisturbanceObserverǁ__init____mutmut_41: >-
  reshape(n, 1) -> reshape(n,): the gain is flattened by .ravel() on the next line either way
dob_control_ros.observers.wmr_dob.xǁHarmonicDisturbanceObserverǁ__init____mutmut_43: >-
  dtype=float dropped for a given gain: integer gain entries multiply exactly into the float error matrix and states
dob_control_ros.observers.wmr_dob.xǁHarmonicDisturbanceObserverǁ__init____mutmut_45: dtype=float dropped (as mutmut_43)
dob_control_ros.observers.wmr_dob.xǁHarmonicDisturbanceObserverǁ__init____mutmut_65: >-
  spectral radius < 1 -> <= 1: differs only at a radius of exactly 1.0, which eigenvalues computed in floating point
  of any gain a user gives do not hit (tested on both sides: the default poles accepted, poles -40..-43 refused)
dob_control_ros.observers.wmr_dob.xǁHarmonicDisturbanceObserverǁreset__mutmut_4: dtype=float dropped (see above)
dob_control_ros.observers.wmr_dob.xǁHarmonicDisturbanceObserverǁreset__mutmut_6: dtype=float dropped (see above)
dob_control_ros.observers.wmr_dob.xǁHarmonicDisturbanceObserverǁreset__mutmut_13: >-
  dtype=float dropped for the initial estimate state d0: integer entries subtract exactly from the float L s
dob_control_ros.observers.wmr_dob.xǁHarmonicDisturbanceObserverǁreset__mutmut_15: dtype=float dropped (as mutmut_13)
