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
#: Actuator power of a static platform load against the load's own virtual power, absolute (W).
LOAD_VIRTUAL_POWER = 1e-9
#: Triangle inequality m0 + m1 >= m2 of principal moments: rounding slack, relative to m2.
INERTIA_TRIANGLE_SLACK = 1e-12
#: Tree joint values of kinematics.joint_positions against the description's tree_values (rad, m).
DESCRIPTION_JOINT_POSITIONS = 1e-13

# --- closed-form kinematics (test_kinematics.py) -----------------------------------------------
#: Inverse kinematics against the paper's eq. (8) written out, absolute (m).
KIN_PAPER_EQ8 = 1e-14
#: Anchors and platform axes rebuilt by hand from the tree's joint values (m, rotation entries).
KIN_TREE_REBUILD = 1e-14
#: Round trip eta -> tool point -> eta, absolute (m, rad).
KIN_TOOL_ROUND_TRIP = 1e-14
#: Tool point along the paper helix against the helix written out, absolute (m).
KIN_HELIX_TOOL_POINT = 1e-15
#: Platform twist against central differences (h = 1e-6) of the platform pose (rad/s, m/s).
KIN_TWIST_FD = 1e-8
#: Rigid-link velocity closures (A - B) . (vA - vB) = 0 and q3_dot = d . vA, absolute (m^2/s, m/s).
KIN_RIGID_LINK_RATES = 1e-14
#: Tree joint velocities of joint_motion against G eta_dot, absolute (rad/s, m/s).
KIN_JOINT_VELOCITY = 1e-13
#: Tree joint accelerations of joint_motion against G eta_ddot + G_dot eta_dot (rad/s^2, m/s^2).
KIN_JOINT_ACCELERATION = 1e-12
#: Convergence of FK in q, times ||J_d^-1||_2 the bound on the eta round trip near singularities (m).
KIN_FK_Q_CONVERGENCE = 2e-12
#: q = ik(fk(q)) on the paper's assembly mode beyond the limb-3 singularity, absolute (m).
KIN_FK_Q_ROUND_TRIP = 1e-12
#: Largest q1 along the paper helix against 0.31155 m (printed to 5 digits), absolute (m).
KIN_HELIX_Q1_MAX = 1e-4

# --- trajectories (test_trajectory.py) ----------------------------------------------------------
#: A trajectory's eta against its formula written out (helix eq. 48, quintic), absolute (m, rad).
TRAJ_CLOSED_FORM_POSITION = 1e-15
#: A quintic's eta_ddot against its formula written out, absolute (m/s^2, rad/s^2).
TRAJ_CLOSED_FORM_ACCELERATION = 1e-12
#: tool_path of the helix's tool points against paper_helix: eta and its rates (SI, absolute).
TRAJ_TOOL_PATH = 1e-12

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
#: Closure Jacobian against minus the weld constraint Jacobian at a closed configuration (absolute).
MODEL_CLOSURE_JACOBIAN_SIGN = 1e-12
#: Tree velocities of motion() against central differences (h = 1e-6 s) along the helix (rad/s, m/s).
MODEL_TREE_VELOCITY_FD = 1e-6
#: Singular values of J_c beyond its rank 9, relative to the largest (numerically zero).
MODEL_NULL_SINGULAR_VALUE = 1e-12
#: J_c times the mobility's motion basis, and its redundant wrenches times J_c, absolute.
MODEL_NULL_SPACE = 1e-12
#: Inverse dynamics of one sample of a batch against the same sample alone, absolute (N).
MODEL_BATCH_SINGLE = 1e-12
#: Actuator forces of reactions() against those of inverse_dynamics(), absolute (N).
MODEL_REACTION_TAU = 1e-12
#: Weld frame rotations R^T R against the identity, absolute (rotation entries).
MODEL_ROTATION_ORTHONORMAL = 1e-12
#: Asymmetry |M - M^T| of Pinocchio's reduced inertia, absolute (kg, kg m, kg m^2).
MODEL_INERTIA_SYMMETRY = 1e-14
#: potential_energy against total mass * g * centre-of-mass height, relative to the largest (J).
MODEL_POTENTIAL_ENERGY = 1e-12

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
#: Forces a simulation records at t = 0.3 s against the feed-forward it was given, absolute (N).
SIM_RECORDED_TAU = 1e-9
#: Static hold by the gravity forces: eta against the pose held, absolute (m, rad).
SIM_STATIC_HOLD_POSITION = 1e-9
#: Static hold by the gravity forces: eta_dot against zero, absolute (m/s, rad/s).
SIM_STATIC_HOLD_VELOCITY = 1e-8
#: PD controller: the final eta against its target after 0.4 s, absolute (m, rad).
SIM_FEEDBACK_SETTLED = 1e-4
#: First recorded eta of a simulation against its initial pose, absolute (m, rad).
SIM_INITIAL_POSE = 1e-12
#: eta recovered from the platform pose against eta, absolute (m, rad).
SIM_ETA_FROM_PLATFORM = 1e-14
#: eta_dot recovered from the platform twist against eta_dot, absolute (m/s, rad/s).
SIM_ETA_DOT_FROM_TWIST = 1e-13
#: Smallest eigenvalue of the URDF tree's singular mass matrix: numerically zero (kg, kg m^2).
SIM_SINGULAR_EIGENVALUE = 1e-15

# --- screw-theory solver (test_screw.py) --------------------------------------------------------
#: Identities of the screw algebra on O(1) random data, absolute.
SCREW_ALGEBRA = 1e-12
#: Screw-algebra identities that compose many products (64 exp steps, adjoint of a bracket), absolute.
SCREW_ALGEBRA_COMPOSED = 1e-11
#: Central difference (h = 1e-6) of exp_twist times its inverse against hat(S), absolute.
SCREW_EXP_FD = 1e-8
#: This file's hand-derived helix and its derivatives against pru_upr.trajectory's (SI, absolute).
SCREW_HELIX_HELPER = 1e-12
#: That helper's eta_dot against central differences (h = 1e-5 s) of its eta (m/s, rad/s).
SCREW_HELIX_FD_RATE = 1e-8
#: That helper's eta_ddot against central differences (h = 1e-5 s) of its eta_dot (m/s^2, rad/s^2).
SCREW_HELIX_FD_ACCELERATION = 1e-7
#: Limb 1's twist system against eq. (13) as printed, absolute (dimensionless, m).
SCREW_EQ13 = 1e-14
#: Joint screws as lines: unit prismatic directions, zero pitch, no velocity at the joint centre.
SCREW_JOINT_LINES = 1e-14
#: J_i theta_dot_i through every limb against the platform twist (eq. 17), absolute (rad/s, m/s).
SCREW_LIMB_TWISTS = 1e-13
#: Solver's platform twist carried from o to O against the kinematics' one, absolute (rad/s, m/s).
SCREW_PLATFORM_TWIST = 1e-14
#: Solver's q against pru_upr.kinematics.inverse_kinematics, absolute (m).
SCREW_IK = 1e-15
#: Reciprocal product of an actuation wrench with the limb's passive joint screws (W per unit rate).
SCREW_RECIPROCAL = 1e-15
#: Actuator rates from eq. (21) and from J_d eta_dot against the solver's q_dot, absolute (m/s).
SCREW_ACTUATOR_RATES = 1e-14
#: Influence coefficients (eq. 25) and centroid partial screws (eq. 28) against the rates they give.
SCREW_INFLUENCE = 1e-13
#: Body frames at the reference pose: orthonormal, det 1, axes and centroids (rotation entries, m).
SCREW_BODY_FRAMES = 1e-15
#: Slider 2's frame against diag(-1, -1, 1), the rounding of a turn by pi (rotation entries).
SCREW_BODY_FRAME_TURNED = 1e-16
#: J_d^T tau against tau_eta (virtual work through the actuators), absolute (N, N m).
SCREW_ACTUATOR_STATICS = 1e-9
#: 2 T against eta_dot^T M_eta eta_dot, relative.
SCREW_KINETIC_ENERGY = 1e-12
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
#: UR5 adapter's masses, centres of mass and inertias against Pinocchio's, absolute (kg, m, kg m^2).
SERIAL_INERTIA_READ = 1e-14
#: Virtual-work shortcut against eq. (47) with body Jacobians as partial screws, absolute (N m).
SERIAL_VIRTUAL_WORK = 1e-11
#: Mass of a body with welded children merged in against the sum of their masses, absolute (kg).
SERIAL_MERGED_MASS = 1e-14

# --- self-collision (test_collision.py) ---------------------------------------------------------
#: Coal distance of two facing flat pin ends against the closed form, absolute (m).
COLLISION_ANALYTIC_DISTANCE = 1e-9
#: One pair's distance from distances() against distance_between(), absolute (m).
COLLISION_SAME_DISTANCE = 1e-15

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
#: Asymmetry |M - M^T| of the screw reduced inertia, relative to its largest entry.
MANIP_INERTIA_SYMMETRY = 1e-12
#: Rounding above 1 allowed to an index omega in (0, 1] (dimensionless).
MANIP_UNIT_BOUND = 1e-15
#: Smallest eigenvalue or singular value of a rank-2 product, relative to the largest.
MANIP_RANK_TWO = 1e-12
#: The rank_defect the indices report at reachable poses (dimensionless).
MANIP_RANK_DEFECT = 1e-13
#: Indices (absolute) and ellipses X X^T (relative to the largest entry) under a scaled M_eta.
MANIP_MASS_SCALE = 1e-12
#: Screw against Pinocchio indices omega_t and omega_r, absolute (dimensionless).
MANIP_INDEX_SOLVERS = 1e-9
#: A DME map's indices against manipulability() at the same pose, absolute (dimensionless).
MANIP_MAP_POINTWISE = 1e-13
#: A DME map computed in threaded chunks against one batch, absolute (dimensionless).
MANIP_CHUNKED = 1e-14
#: omega_r read back from the maps' CSV against the map, relative.
MANIP_CSV_ROUND_TRIP = 1e-11

# --- viewer scene (test_viewer.py) ---------------------------------------------------------------
#: Poses from Pinocchio's forward kinematics against the closed form (m, and rotation entries).
VIEWER_POSE_MATCH = 1e-12
#: Quaternions against meshcat's own conversion, and rotations rebuilt from them (unit quaternion).
VIEWER_QUAT_MATCH = 1e-12
#: Animation frame interval against 1 / fps, relative.
VIEWER_FRAME_INTERVAL = 1e-9
#: Ellipsoid frames: det U = 1 and U S^2 U^T = A A^T for a full-rank A, absolute.
VIEWER_ELLIPSOID_FRAMES = 1e-12
#: U S^2 U^T = A A^T for a rank-2 A, absolute.
VIEWER_ELLIPSOID_RANK_2 = 1e-11
#: The drawn tool path (float32 vertices) against the closed-form tool point (m).
VIEWER_FLOAT32_PATH = 1e-7
#: Visuals' rotations orthonormal, and the live matrices' column norms equal to the mesh scale.
VIEWER_VISUAL_TRANSFORM = 1e-12
#: Force arrows: direction along the actuator, side offset, tip at the shaft's end (m, direction entries).
VIEWER_ARROW_GEOMETRY = 1e-12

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

# --- drive loads and the sizing report (test_sizing.py) -----------------------------------------
#: motor_loads against the section-7 formula written out by hand, absolute (N m, rad/s, W).
DRIVES_FORMULA = 1e-10
#: Motor torque from the two solvers' forces, absolute (N m): SOLVER_AGREEMENT through the screw.
DRIVES_SOLVER_AGREEMENT = 1e-10
#: Actuator motion of the two solvers' motor loads, relative: the screw path takes it from the
#: compiled kernel's pass, the Pinocchio path from the closed-form jets (measured 2.2e-16 of the
#: largest value, 2.2e-14 of the smallest).
DRIVES_MOTION_AGREEMENT = 1e-13
#: Step of the central difference of the energies in the power balance (s).
DRIVES_POWER_STEP = 1e-6
#: Motor power = d(E_mech + E_drive)/dt + losses, relative to the largest motor power.
DRIVES_POWER_BALANCE = 1e-6
#: Worst limit use at the speed-up found, re-evaluated on the time-scaled trajectory, absolute.
DRIVES_SPEED_UP_USE = 1e-9
#: Relative step above the speed-up at which some limit must fail.
DRIVES_SPEED_UP_STEP = 1e-6
#: RMS torque of a non-uniformly sampled helix against a dense uniform one, relative.
DRIVES_RMS_OVER_TIME = 1e-4

# --- MJCF export, MuJoCo and Pinocchio's MJCF reader (test_mjcf.py) -----------------------------
#: Closed-loop inverse dynamics from Pinocchio's reading of the MJCF against the package's (N).
#: The 1e-12 kg floor MuJoCo needs on the massless bodies (mjcf.BOUND_MASS) moves it by ~5e-11 N.
MJCF_ID_AGREEMENT = 1e-9
#: Weld residual of the keyframe and of Pinocchio's closures at closed configurations (m, rad).
MJCF_CLOSED = 1e-12
#: The closure target of issue 15 along the paper helix at MuJoCo's 2 ms step (m).
MJCF_CLOSURE_TARGET = 1e-4
#: Tool error of the PD-assisted helix in MuJoCo (Euler, 2 ms: O(dt) lag ~2.3e-4 m measured) (m).
MJCF_TRACK_PD = 4e-4
#: Tool error of the open-loop helix over its first 0.2 s (2.6e-4 m measured) (m).
MJCF_TRACK_OPEN_LOOP = 5e-4
#: Drift of the home keyframe held by its ctrl for 0.2 s (m, rad).
MJCF_HOME_HOLD = 1e-5
#: MuJoCo's closest-pair distance (mj_geomDistance on the explicit pairs) against Coal's, along the
#: helix (m); 1.8e-9 m measured. On the closest pair (cross_3, the limb-3 rod) the cross's convex hull,
#: which MuJoCo collides, meets the rod where Coal's triangle mesh does; on other pairs the hull of
#: the tube differs from Coal's mesh distance by up to ~4e-5 m.
MJCF_CLEARANCE_MATCH = 1e-6

# --- dynamic parameter identification (test_identification.py) ---------------------------------
#: Screw and Pinocchio regressors, per column, relative to the column's largest entry.
IDENT_REGRESSOR_AGREEMENT = 1e-9
#: Y pi against inverse_dynamics(..., drives=True), absolute (N).
IDENT_REGRESSOR_FORCES = 1e-9
#: Parameters -> pi -> Parameters round trip, absolute (kg, m, kg m^2).
IDENT_ROUND_TRIP = 1e-12
#: Prediction error on motions other than the excitation, relative to each axis's peak force.
IDENT_PREDICTION = 0.01

# --- time-optimal planning (test_planning.py) ---------------------------------------------------
#: Largest accepted overshoot of any limit on the dense check (the issue's 0.5 %).
PLAN_OVERSHOOT = 0.005
#: A time-optimal plan has some limit at least this close to its bound (use).
PLAN_BINDING = 0.99
#: a s_ddot + b s_dot^2 + c against the inverse dynamics of the same state, relative to |tau|.
PLAN_ABC_EXACT = 1e-9
#: Motor torque from the constraint rows against drives.motor_torque where the rows are exact (N m / peak).
PLAN_ROWS_EXACT = 1e-9
#: Feed-forward simulation of the planned forces over 40 ms: tool point against the plan (m).
PLAN_SIMULATED_TOOL = 5e-6
#: resample() at the plan's own samples against them (m, rad and rates).
PLAN_RESAMPLE = 1e-9

# --- forward dynamics in eta, screw path (test_forward.py) --------------------------------------
#: Forward dynamics fed with inverse-dynamics forces returns the motion's eta_ddot, relative to max |eta_ddot|.
FWD_ROUND_TRIP = 1e-12
#: Compiled against numpy forward dynamics, relative to max |eta_ddot|.
FWD_BACKENDS = 1e-12
#: Screw-path and Pinocchio-path simulations of the helix with its feed-forward forces, tool point (m).
FWD_SOLVERS_AGREE = 1e-7
#: Energy drift of a free fall over its span (RK4, 1 ms), relative to the energy released.
FWD_ENERGY_DRIFT = 1e-6
#: Compiled loop against the Python RK4 loop of the same simulation (m, rad).
FWD_LOOPS_AGREE = 1e-12

# --- sampled-data control (test_control.py) ------------------------------------------------------
#: Computed torque, exact model, no noise, 1 kHz, paper helix: tool error after the first 50 ms (m).
CTRL_COMPUTED_TORQUE = 1e-6
#: The built-in PD and the same PD as a Python callable, all recorded arrays (m, N).
CTRL_CALLABLE_MATCH = 1e-12
#: Screw and Pinocchio plants under the same controller: tool points and measured q (m) over 0.3 s
#: (about 5e-13 m measured; the issue asks 1e-7 m).
CTRL_SOLVERS_AGREE = 1e-10
#: Computed torque (exact model, 1 kHz, no noise) along the time-optimal helix planned at the
#: drives' full limits: the motors saturate, 2.4e-4 m measured (m).
PLAN_TRACKED_FULL = 5e-4
#: The same, planned at 90 % of the peak torque: 2.8e-5 m measured (m).
PLAN_TRACKED_RESERVE = 5e-5

# --- calibration (issue 22) ------------------------------------------------------------------
#: Prediction error on other poses against the floor the noise allows (the issue's 1.5x).
CALIB_FLOOR_RATIO = 1.5
#: A noise-free campaign: the fit and the prediction on other poses reproduce the truth (m).
CALIB_EXACT = 1e-8
#: Compensation of a noise-free calibration: the real reflector lands on the target (m).
CALIB_COMPENSATION_EXACT = 1e-9
#: Identification Jacobian (implicit differentiation) against central differences through the
#: forward kinematics, relative to the largest entry of the column.
CALIB_JACOBIAN = 1e-6
#: Registration of exact points with the true reflector: the frame recovered (m, rad).
CALIB_REGISTRATION = 1e-9
