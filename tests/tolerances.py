"""Every tolerance of the test suite, named in one place."""

#: MECHANISM section 5 reference values, as published there (10 significant digits).
REF_T = 0.3
REF_ETA = (0.1301853648, 0.0679658323, 0.1809196210)
REF_Q = (0.3094419941, 0.2858722889, 0.1392313530)
REF_TAU = (-206.0428356, -180.3019386, 65.4382875)

#: The reference eta and q are printed to 1e-10; match them to 1e-9.
IK_REFERENCE = 1e-9
#: Reference actuator forces, N.
TAU_REFERENCE = 1e-6
#: Analytic derivative against central finite differences (step FD_STEP), relative to scale.
FD_STEP = 1e-6
FD_MATCH = 1e-7
#: Forward kinematics: round trip of eta after q = ik(eta).
FK_ROUND_TRIP = 1e-10
#: Agreement of the two dynamics solvers, N.
SOLVER_AGREEMENT = 1e-9
#: Pinocchio and yourdfpy forward kinematics of every link (m and rotation entries).
FK_AGREEMENT = 1e-12
#: Loop-closure residual (6D, log of the relative placement).
CLOSURE = 1e-12
#: Inertias of the Pinocchio model against the parameter set.
INERTIA_MATCH = 1e-12
#: Power balance tau . q_dot = dE/dt, relative to the largest power along the motion.
POWER_BALANCE = 1e-6
