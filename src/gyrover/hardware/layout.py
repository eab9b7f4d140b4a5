"""Index layout of the hardware parameter vector ``hp``, the estimator memory ``em`` and
the actuator states appended to the mechanical state.

Module-level integer constants: the numba engine freezes them into the compiled code,
the numpy engine uses them as plain indices. :func:`gyrover.hardware.settings.hp_vector`
fills ``hp`` by these names; :data:`HP_NAMES` lists them in order.
"""

from __future__ import annotations

HP_NAMES: tuple[str, ...] = (
    # switches (1.0 on, 0.0 off)
    "est", "enc", "gyro", "tilt", "camera", "friction", "friction_lean", "push",
    # nominal model used by the estimator (dead reckoning, camera) [m]
    "R",
    # wheel encoder: counts per wheel revolution
    "enc_cpr",
    # gyros: noise std [rad/s], biases (yaw, roll, pitch) [rad/s], resolution [rad/s], rate [Hz]
    "gyro_noise", "gyro_bias_yaw", "gyro_bias_roll", "gyro_bias_pitch", "gyro_res", "gyro_rate",
    # tilt sensor (lean): noise [rad], bias [rad], resolution [rad], rate [Hz]
    "tilt_noise", "tilt_bias", "tilt_res", "tilt_rate",
    # camera: rate [Hz], latency [s], field origin [m], pixel size [m], pixel counts, noise [px]
    "cam_rate", "cam_lat", "cam_x0", "cam_y0", "cam_px", "cam_py", "cam_nx", "cam_ny",
    "cam_noise",
    # estimator: complementary filter gains kp [1/s], ki [1/s^2]; encoder tracker l1, l2,
    # l3; camera correction gain per frame
    "est_kp", "est_ki", "est_l1", "est_l2", "est_l3", "est_camk",
    # actuators: torque limits [N m], torque lag [s], inner PI gains, rate limits [rad/s]
    "tmax_a", "tmax_g", "lag", "kp_a", "ki_a", "kp_g", "ki_g", "rmax_a", "rmax_g",
    # friction, eq. (29): mu_v, mu_d, mu_s for alpha, beta, gamma; D, eps; compensation gain
    "muv_a", "muv_b", "muv_g", "mud_a", "mud_b", "mud_g", "mus_a", "mus_b", "mus_g",
    "fric_D", "fric_eps", "comp",
    # push: time [s], beta_dot and alpha_dot increments [rad/s]
    "push_t", "push_dbd", "push_dad",
    # ground slope [rad] and the azimuth of the uphill direction [rad]
    "slope", "slope_dir",
)
N_HP = len(HP_NAMES)
_I = {n: i for i, n in enumerate(HP_NAMES)}

H_EST, H_ENC, H_GYRO, H_TILT, H_CAM = _I["est"], _I["enc"], _I["gyro"], _I["tilt"], _I["camera"]
H_FRIC, H_FRIC_LEAN, H_PUSH = _I["friction"], _I["friction_lean"], _I["push"]
H_R = _I["R"]
H_ENC_CPR = _I["enc_cpr"]
H_GYRO_NOISE, H_GYRO_RES, H_GYRO_RATE = _I["gyro_noise"], _I["gyro_res"], _I["gyro_rate"]
H_GYRO_BZ, H_GYRO_BX, H_GYRO_BY = _I["gyro_bias_yaw"], _I["gyro_bias_roll"], _I["gyro_bias_pitch"]
H_TILT_NOISE, H_TILT_BIAS, H_TILT_RES, H_TILT_RATE = (
    _I["tilt_noise"], _I["tilt_bias"], _I["tilt_res"], _I["tilt_rate"])
H_CAM_RATE, H_CAM_LAT, H_CAM_X0, H_CAM_Y0 = (
    _I["cam_rate"], _I["cam_lat"], _I["cam_x0"], _I["cam_y0"])
H_CAM_PX, H_CAM_PY, H_CAM_NX, H_CAM_NY, H_CAM_NOISE = (
    _I["cam_px"], _I["cam_py"], _I["cam_nx"], _I["cam_ny"], _I["cam_noise"])
H_EST_KP, H_EST_KI, H_EST_CAMK = _I["est_kp"], _I["est_ki"], _I["est_camk"]
H_EST_L1, H_EST_L2, H_EST_L3 = _I["est_l1"], _I["est_l2"], _I["est_l3"]
H_TMAX_A, H_TMAX_G, H_LAG = _I["tmax_a"], _I["tmax_g"], _I["lag"]
H_KP_A, H_KI_A, H_KP_G, H_KI_G = _I["kp_a"], _I["ki_a"], _I["kp_g"], _I["ki_g"]
H_RMAX_A, H_RMAX_G = _I["rmax_a"], _I["rmax_g"]
H_MUV_A, H_MUV_B, H_MUV_G = _I["muv_a"], _I["muv_b"], _I["muv_g"]
H_MUD_A, H_MUD_B, H_MUD_G = _I["mud_a"], _I["mud_b"], _I["mud_g"]
H_MUS_A, H_MUS_B, H_MUS_G = _I["mus_a"], _I["mus_b"], _I["mus_g"]
H_FRIC_D, H_FRIC_EPS, H_COMP = _I["fric_D"], _I["fric_eps"], _I["comp"]
H_PUSH_T, H_PUSH_DBD, H_PUSH_DAD = _I["push_t"], _I["push_dbd"], _I["push_dad"]
H_SLOPE, H_SLOPE_DIR = _I["slope"], _I["slope_dir"]

# ------------------------------------------------------------- actuator states in s
#: s[8], s[9]: motor torques (steering, drive) when the torque lag is on [N m]
S_TAU_A, S_TAU_G = 8, 9
#: s[10], s[11]: integrals of the rate errors of the inner PI loops (velocity kind) [rad]
S_INT_A, S_INT_G = 10, 11

# ----------------------------------------------------------------- estimator memory
E_TPREV = 0  #: time of the previous sample [s]
E_GAM, E_GAMD = 1, 2  #: encoder tracker: gamma, gamma_dot (gamma_ddot: E_GAMDD)
E_BETA, E_RBIAS = 3, 4  #: complementary filter: beta, roll-gyro bias
E_ALPHA, E_ADOT = 5, 6  #: heading and heading rate
E_X, E_Y = 7, 8  #: contact point
E_GZ, E_GX, E_GY, E_GIDX = 9, 10, 11, 12  #: held gyro readings (yaw, roll, pitch), update index
E_TILT, E_TIDX = 13, 14  #: held tilt reading, update index
E_CIDX = 15  #: index of the last camera frame exposed
E_CX, E_CY = 16, 17  #: sum of the camera corrections applied so far
E_GAMDD = 18  #: encoder tracker: gamma_ddot
E_CAM0 = 19  #: camera frame buffer: CAM_BUF slots of CAM_SLOT numbers
CAM_BUF = 8  #: frames in flight at most (latency * rate <= CAM_BUF - 2)
CAM_SLOT = 6  #: per frame: z_x, z_y, x_hat - C_x, y_hat - C_y at exposure, t_exposure, pending
#: offsets in a camera slot: the reading (z_x, z_y), the estimate less the corrections
#: applied so far at exposure, the exposure time, and 1.0 while the frame is pending
CAM_ZX, CAM_ZY, CAM_XR, CAM_YR, CAM_T, CAM_PENDING = range(CAM_SLOT)
N_EM = E_CAM0 + CAM_BUF * CAM_SLOT

# ----------------------------------------------------------------- noise channels
#: channel numbers of :func:`gyrover.hardware.kernels.noise_k`
CH_GYRO_YAW, CH_GYRO_ROLL, CH_GYRO_PITCH, CH_TILT, CH_CAM_X, CH_CAM_Y = 1, 2, 3, 4, 5, 6
CH_ACCEL, CH_TILT_PITCH = 7, 8
CH_BASE = 4096  #: offset of the hardware channels in the counter-based RNG

#: bandwidth x sample period below which the third-order tracker
#: (:func:`gyrover.hardware.kernels.tracker3_k`: gains 3 w, 3 w^2, w^3 discretised as in
#: the kernel) has stable error dynamics (spectral radius < 1; the root is w dt = 0.52752;
#: tests/test_hardware.py, test_the_tracker_bound_is_where_its_error_dynamics_turn_unstable).
#: Scenarios keep the control period below it; the estimator treats a longer step as a gap.
TRACKER3_MAX_WDT = 0.5275
