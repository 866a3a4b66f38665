"""Every tolerance of the test suite, named in one place.

The reference values and the tolerances shared by several test files come first, then one
section per topic, each name prefixed by its topic (MODEL_, SIM_, SCREW_, ...). Finite-difference
steps sit next to the tolerance they serve. Test-size knobs (sample counts) and timeouts stay in
their test files: they bound no accuracy.
"""

# --- reference values: MECHANISM section 5, as published there (10 significant digits) ---------
#: Time on the paper's helix at which the reference values are printed (s).
REF_T = 0.3
#: Platform pose eta = (z, alpha, beta) at REF_T (m, rad, rad).
REF_ETA = (0.1301853648, 0.0679658323, 0.1809196210)
#: Actuator positions q at REF_T (m).
REF_Q = (0.3094419941, 0.2858722889, 0.1392313530)
#: Actuator forces tau at REF_T (N).
REF_TAU = (-206.0428356, -180.3019386, 65.4382875)

# --- shared: reference values, kinematics, dynamics, description -------------------------------
#: Reference eta and q (printed to 1e-10) against the computed ones, absolute (m, rad).
IK_REFERENCE = 1e-9
#: Reference actuator forces against the computed ones, absolute (N).
TAU_REFERENCE = 1e-6
#: Step of the central finite differences that FD_MATCH bounds (m, rad).
FD_STEP = 1e-6
#: Analytic derivative against central finite differences (step FD_STEP), relative to scale.
FD_MATCH = 1e-7
#: Forward kinematics: round trip of eta after q = ik(eta), absolute (m, rad).
FK_ROUND_TRIP = 1e-10
#: Agreement of the two dynamics solvers' actuator forces, absolute (N).
SOLVER_AGREEMENT = 1e-9
#: Pinocchio and yourdfpy forward kinematics of every link, absolute (m and rotation entries).
FK_AGREEMENT = 1e-12
#: Loop-closure residual (6D log of the relative placement; m, rad), closed-chain placements too.
CLOSURE = 1e-12
#: Inertias of the Pinocchio model against the parameter set, absolute (kg, kg m, kg m^2).
INERTIA_MATCH = 1e-12
#: Power balance tau . q_dot = dE/dt, relative to the largest power along the motion.
POWER_BALANCE = 1e-6

# --- closed-loop Pinocchio model (test_model.py) -----------------------------------------------
#: Step of the central finite differences of closure residuals and constraint velocities (rad, m).
MODEL_FD_STEP = 1e-6
#: Closure Jacobian and constraint velocities against those finite differences, relative to scale.
MODEL_FD_MATCH = 1e-7
#: Tree configuration recovered from q against the closed form, absolute (rad, m).
MODEL_CONFIGURATION_MATCH = 1e-10
#: Pinocchio's platform and tool placements against the closed-form kinematics (m, rotation entries).
MODEL_POSE_MATCH = 1e-12
#: Time step of the central differences of the energy along the helix (s).
MODEL_POWER_STEP = 1e-5
#: Power balance tau . q_dot = dE/dt along the helix, absolute (W).
MODEL_POWER_MATCH = 1e-7
#: Load virtual work, reduced kinetic energy, min-norm orthogonality, relative to scale.
MODEL_RELATIVE = 1e-10
#: Residual of the weld reaction solve, absolute (N, N m).
MODEL_REACTION_RESIDUAL = 1e-9

# --- forward dynamics of the closed chain (test_simulate.py) -----------------------------------
#: Feed-forward of the helix's inverse-dynamics forces, no feedback: tool-point and q error (m).
SIM_ROUND_TRIP_TOOL = 1e-5
#: Closure position drift during a simulation, and tool point against eta (m, rad).
SIM_DRIFT_POSITION = 1e-9
#: Closure velocity drift during a simulation (m/s, rad/s).
SIM_DRIFT_VELOCITY = 1e-7
#: |J_c a + gamma| of the accelerations the proximal solver returns (m/s^2, rad/s^2).
SIM_CONSTRAINT_ACCELERATION = 1e-6
#: Energy change over a free fall, relative to the potential energy released.
SIM_ENERGY_DRIFT = 1e-4
#: constraintDynamics on the simulation tree against the inverse-dynamics acceleration (m/s^2, rad/s^2).
SIM_FD_ID_MATCH = 1e-10
#: Simulation tree against the URDF tree on the closed manifold, relative to scale.
SIM_EQUIVALENT = 1e-12

# --- screw-theory solver (test_screw.py) --------------------------------------------------------
#: Identities of the screw algebra on O(1) random data, absolute.
SCREW_ALGEBRA = 1e-12
#: Screw solver against the exact jets of pru_upr.kinematics: rates, accelerations, J_d (SI, absolute).
SCREW_JETS = 1e-11
#: Left inverse of a limb Jacobian times the Jacobian against the identity, absolute.
SCREW_LEFT_INVERSE = 1e-12
#: Screw solver's power balance tau . q_dot = dE/dt, relative to the largest power along the motion.
SCREW_POWER = 1e-6
#: Time step of the 4th-order central differences of the energy (s).
SCREW_ENERGY_STEP = 1e-3
#: Virtual-work statics against finite differences, relative to scale.
SCREW_STATICS = 1e-7
#: Two ways to the same floating-point quantity (reduced inertia, symmetry), relative.
SCREW_SAME = 1e-10

# --- compiled (numba) backend of the screw solver (test_screw_kernel.py) -----------------------
#: Compiled against numpy tau, absolute (N).
KERNEL_BACKENDS_ABS = 1e-11
#: Compiled against numpy tau, relative to the largest |tau| of the batch.
KERNEL_BACKENDS_REL = 1e-13
#: Compiled against numpy M_eta, relative to its largest entry.
KERNEL_INERTIA_REL = 1e-13

# --- serial chains through the screw package (test_screw_serial.py) -----------------------------
#: Screw package against Pinocchio: Jacobian entries, poses (m), torques (N m), absolute.
SERIAL_PINOCCHIO = 1e-10
#: Twists and their rates against central differences of the PoE poses, absolute (rad/s, m/s, .../s^2).
SERIAL_FD = 1e-7

# --- self-collision (test_collision.py) ---------------------------------------------------------
#: Coal distance of two facing flat pin ends against the closed form, absolute (m).
COLLISION_ANALYTIC_DISTANCE = 1e-9

# --- dynamic manipulability (test_manipulability.py) --------------------------------------------
#: Screw vs Pinocchio reduced inertia, |dM_ij| / sqrt(M_ii M_jj) (dimensionless).
MANIP_INERTIA_SOLVERS = 1e-10
#: Reduced inertia from finite differences of body poses vs the solvers (same measure).
MANIP_INERTIA_BRUTE_FORCE = 1e-6
#: Central-difference step for body poses (m, rad).
MANIP_POSE_STEP = 1e-5
#: omega(alpha, beta) - omega(-alpha, beta) for a mirror-symmetric robot (dimensionless).
MANIP_SYMMETRY = 1e-9
#: A deliberately asymmetric robot must break the symmetry by more than this (dimensionless).
MANIP_ASYMMETRY_VISIBLE = 1e-3
#: Indices from the eigenvalues of J~^+T M~^T M~ J~^+ (eq. 53) vs from the SVD, absolute or relative.
MANIP_INDEX_CROSS_CHECK = 1e-9
#: |A x| = 1 on a semi-axis x, orthogonality of the semi-axes, normal component (relative).
MANIP_AXES = 1e-9

# --- viewer scene (test_viewer.py) ---------------------------------------------------------------
#: Poses from Pinocchio's forward kinematics against the closed form (m, and rotation entries).
VIEWER_POSE_MATCH = 1e-12
#: Quaternions against meshcat's own conversion, and rotations rebuilt from them (unit quaternion).
VIEWER_QUAT_MATCH = 1e-12

# --- viewer in a real browser: pixel thresholds (test_browser.py) -------------------------------
#: A pixel "changed" when one channel differs by more than this from the empty scene (0..255).
BROWSER_CHANGED_LEVEL = 40
#: The robot must change at least this fraction of the canvas (0..1).
BROWSER_MIN_CHANGED_FRACTION = 0.03
#: At least this many orange (platform) pixels on the robot's page (pixels).
BROWSER_MIN_ORANGE = 300
#: The empty scene must have fewer orange pixels than this (pixels).
BROWSER_EMPTY_ORANGE = 20
#: At least this many pixels of the tool path's colour: an unlit 1 px line and the marker (pixels).
BROWSER_MIN_PATH_PIXELS = 8

# --- weld reactions from screw theory (test_screw_reactions.py) ---------------------------------
#: Screw against Pinocchio minimum-norm weld wrenches and tree joint forces, absolute (N, N m).
REACTION_AGREEMENT = 1e-9
#: Residual max |J_c^T lambda - (f - S^T tau)| of the screw reactions, absolute (N, N m).
REACTION_RESIDUAL = 1e-10
#: Screw-built weld constraint Jacobian against Pinocchio's, entries (m, dimensionless).
CONSTRAINT_JACOBIAN_MATCH = 1e-12
