/* Calls the C ABI the wrong way on purpose: NULLs, wrong lengths, NaN,
 * unknown codes, bad memory; checks each documented status and that the
 * tracker still works afterwards. Run by ffi/tests/c_clients.rs.
 *
 *   api_checks SEQUENCE.jsonl [DVRK_ARM.json DVRK_TOOL.json] */
#define _POSIX_C_SOURCE 200809L /* getline */
#include "lumped.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int passed = 0, failed = 0;

#define EXPECT(cond)                                                        \
    do {                                                                    \
        if (cond) {                                                         \
            passed++;                                                       \
        } else {                                                            \
            failed++;                                                       \
            fprintf(stderr, "%s:%d: expected %s\n", __FILE__, __LINE__, #cond); \
        }                                                                   \
    } while (0)

#define EXPECT_STATUS(call, want) EXPECT((call) == (want))

/* The last call's message (lumped_last_error) contains `needle`. */
#define EXPECT_MESSAGE(needle)                                              \
    do {                                                                    \
        char m_[512];                                                       \
        lumped_last_error(m_, sizeof m_);                                   \
        if (strstr(m_, needle) == NULL) fprintf(stderr, "message: %s\n", m_); \
        EXPECT(strstr(m_, needle) != NULL);                                 \
    } while (0)

/* The dVRK PSM with the Large Needle Driver (psm_large_needle_driver.json). */
static const double HALF_PI = 1.5707963267948966;

static void psm_rows(LumpedDhRow rows[6]) {
    const LumpedDhRow r[6] = {
        {LUMPED_JOINT_KIND_REVOLUTE, HALF_PI, 0.0, 0.0, 0.0, HALF_PI},
        {LUMPED_JOINT_KIND_REVOLUTE, -HALF_PI, 0.0, 0.0, 0.0, -HALF_PI},
        {LUMPED_JOINT_KIND_PRISMATIC, HALF_PI, 0.0, 0.0, 0.0, -0.4318},
        {LUMPED_JOINT_KIND_REVOLUTE, 0.0, 0.0, 0.0, 0.4162, 0.0},
        {LUMPED_JOINT_KIND_REVOLUTE, -HALF_PI, 0.0, 0.0, 0.0, -HALF_PI},
        {LUMPED_JOINT_KIND_REVOLUTE, -HALF_PI, 0.0091, 0.0, 0.0, -HALF_PI},
    };
    memcpy(rows, r, sizeof r);
}

/* c = a b, row-major 4x4. */
static void mul4(const double a[16], const double b[16], double c[16]) {
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++) {
            double s = 0.0;
            for (int k = 0; k < 4; k++) s += a[4 * i + k] * b[4 * k + j];
            c[4 * i + j] = s;
        }
}

/* The pose [exp(w) | b] of a Lumped Error [w; b] (Rodrigues' formula). */
static void pose_of_lumped(const double v[6], double m[16]) {
    double t = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    double k[3] = {0, 0, 0};
    if (t > 0) { k[0] = v[0] / t; k[1] = v[1] / t; k[2] = v[2] / t; }
    double c = cos(t), s = sin(t), C = 1.0 - c;
    double r[9] = {c + k[0] * k[0] * C, k[0] * k[1] * C - k[2] * s, k[0] * k[2] * C + k[1] * s,
                   k[1] * k[0] * C + k[2] * s, c + k[1] * k[1] * C, k[1] * k[2] * C - k[0] * s,
                   k[2] * k[0] * C - k[1] * s, k[2] * k[1] * C + k[0] * s, c + k[2] * k[2] * C};
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) m[4 * i + j] = r[3 * i + j];
        m[4 * i + 3] = v[3 + i];
    }
    m[12] = m[13] = m[14] = 0.0;
    m[15] = 1.0;
}

static double max_diff(const double a[16], const double b[16]) {
    double d = 0.0;
    for (int i = 0; i < 16; i++) d = fmax(d, fabs(a[i] - b[i]));
    return d;
}

static void identity(double m[16]) {
    memset(m, 0, 16 * sizeof *m);
    m[0] = m[5] = m[10] = m[15] = 1.0;
}

int main(int argc, char **argv) {
    if (argc < 2) return 2;

    /* Static strings. */
    EXPECT(strlen(lumped_version()) > 0);
    EXPECT(strcmp(lumped_status_message(LUMPED_STATUS_OK), "ok") == 0);
    EXPECT(strcmp(lumped_status_message(999), "unknown status") == 0); /* bad input #87 */
    EXPECT(strcmp(lumped_status_message(-1), "unknown status") == 0); /* bad input #87 */

    /* Configuration. */
    LumpedConfig config;
    EXPECT_STATUS(lumped_config_default(99, &config), LUMPED_STATUS_INVALID_ARGUMENT); /* bad input #36 */
    EXPECT_STATUS(lumped_config_default(LUMPED_MODE_LUMPED, NULL), LUMPED_STATUS_NULL_POINTER); /* bad input #77 */
    EXPECT_STATUS(lumped_config_default(LUMPED_MODE_LUMPED_JOINTS, &config), LUMPED_STATUS_OK);
    EXPECT(config.joint_count == 7 && config.particles == 1000);
    config.particles = 200;

    /* A scene built from C structs: PSM, 3 markers, a stereo pair. */
    LumpedDhRow rows[6];
    psm_rows(rows);
    double ee[16];
    identity(ee);
    ee[7] = 0.0102;
    LumpedPointFeature points[3] = {
        {4, {0.0042, 0.0, -0.004}}, {LUMPED_LINK_JAW_LEFT, {0.0, 0.008, 0.001}}, {LUMPED_LINK_JAW_RIGHT, {0.0, 0.008, -0.001}}};
    LumpedCylinderFeature shaft = {4, {0.0, 0.0, -0.02}, {0.0, 0.0, 1.0}, 0.0042};
    LumpedRobot robot = {rows, 6, 1, ee, points, 3, &shaft, 1, NULL, 0};
    LumpedCamera cameras[2];
    for (int c = 0; c < 2; c++) {
        LumpedCamera cam = {540, 432, 467.65, 467.65, 270, 216, {0}};
        identity(cam.camera_from_rig);
        cam.camera_from_rig[3] = -0.005 * c;
        cameras[c] = cam;
    }
    double camera_from_base[16];
    identity(camera_from_base);
    camera_from_base[11] = 0.1;
    LumpedSetup setup = {robot, cameras, 2, 4, camera_from_base, NULL, NULL, NULL};

    /* Caller memory: size, alignment, and every way to get it wrong. */
    size_t size = lumped_tracker_size(), align = lumped_tracker_align();
    EXPECT(size > 0 && align >= 8 && (align & (align - 1)) == 0);
    size_t rounded = (size + align) / align * align;
    unsigned char *mem = aligned_alloc(align, rounded + align);
    EXPECT(mem != NULL);
    LumpedTracker *t = NULL;
    EXPECT_STATUS(lumped_tracker_init(NULL, size, &setup, &config, &t), LUMPED_STATUS_NULL_POINTER); /* bad input #77 */
    EXPECT_STATUS(lumped_tracker_init(mem, size - 1, &setup, &config, &t), LUMPED_STATUS_BUFFER_TOO_SMALL); /* bad input #80 */
    EXPECT_STATUS(lumped_tracker_init(mem + 1, size, &setup, &config, &t), LUMPED_STATUS_MISALIGNED); /* bad input #79 */
    EXPECT_STATUS(lumped_tracker_init(mem, size, NULL, &config, &t), LUMPED_STATUS_NULL_POINTER); /* bad input #77 */
    EXPECT_STATUS(lumped_tracker_init(mem, size, &setup, &config, NULL), LUMPED_STATUS_NULL_POINTER); /* bad input #77 */
    rows[2].kind = 7; /* unknown joint kind */
    EXPECT_STATUS(lumped_tracker_init(mem, size, &setup, &config, &t), LUMPED_STATUS_INVALID_ARGUMENT); /* bad input #37 */
    rows[2].kind = LUMPED_JOINT_KIND_PRISMATIC;
    rows[3].d = NAN;
    EXPECT_STATUS(lumped_tracker_init(mem, size, &setup, &config, &t), LUMPED_STATUS_NOT_FINITE); /* bad input #38 */
    EXPECT_MESSAGE("setup.robot.rows[3]: "); /* bad input #119 */
    rows[3].d = 0.4162;
    camera_from_base[0] = 1.5; /* not a rotation */
    EXPECT_STATUS(lumped_tracker_init(mem, size, &setup, &config, &t), LUMPED_STATUS_NOT_RIGID); /* bad input #11 */
    camera_from_base[0] = 1.0;
    cameras[0].fx = 1e308; /* finite, but no lens: focal lengths are bounded */
    EXPECT_STATUS(lumped_tracker_init(mem, size, &setup, &config, &t), LUMPED_STATUS_INVALID_ARGUMENT); /* bad input #111 */
    EXPECT_MESSAGE("setup.cameras[0]: "); /* bad input #119 */
    cameras[0].fx = 467.65;
    setup.robot.row_count = 7; /* more rows than the array: the count is the contract */
    setup.robot.rows = NULL;
    EXPECT_STATUS(lumped_tracker_init(mem, size, &setup, &config, &t), LUMPED_STATUS_NULL_POINTER); /* bad input #77 */
    setup.robot.rows = rows;
    setup.robot.row_count = 6;
    setup.camera_count = 0;
    EXPECT_STATUS(lumped_tracker_init(mem, size, &setup, &config, &t), LUMPED_STATUS_INVALID_LENGTH); /* bad input #15 */
    setup.camera_count = 2;
    setup.n_b = 5; /* a marker and the shaft sit on link 4, before n_b */
    EXPECT_STATUS(lumped_tracker_init(mem, size, &setup, &config, &t), LUMPED_STATUS_SETUP); /* bad input #17 */
    setup.n_b = 4;
    config.particles = 0;
    EXPECT_STATUS(lumped_tracker_init(mem, size, &setup, &config, &t), LUMPED_STATUS_INVALID_ARGUMENT); /* bad input #34 */
    EXPECT_MESSAGE("config.particles"); /* bad input #119 */
    config.particles = 200;
    config.mode = 42;
    EXPECT_STATUS(lumped_tracker_init(mem, size, &setup, &config, &t), LUMPED_STATUS_INVALID_ARGUMENT); /* bad input #36 */
    EXPECT_MESSAGE("config.mode: 42"); /* bad input #119 */
    config.mode = LUMPED_MODE_LUMPED_JOINTS;
    config.joint_count = 6; /* the robot has 7 readings */
    EXPECT_STATUS(lumped_tracker_init(mem, size, &setup, &config, &t), LUMPED_STATUS_INVALID_ARGUMENT); /* bad input #21 */
    config.joint_count = 7;
    EXPECT(config.joint_motion_walk == 0.05); /* the default: the paper's largest stretch coefficient */
    config.joint_motion_walk = -0.05; /* a walk that shrinks with motion */
    EXPECT_STATUS(lumped_tracker_init(mem, size, &setup, &config, &t), LUMPED_STATUS_INVALID_ARGUMENT);
    EXPECT_MESSAGE("joint_motion_walk"); /* bad input #30 */
    config.joint_motion_walk = 0.05;
    EXPECT(config.joint_error_spread == 0.0); /* the default: the paper's unbounded walk */
    config.joint_error_spread = -0.5;
    EXPECT_STATUS(lumped_tracker_init(mem, size, &setup, &config, &t), LUMPED_STATUS_INVALID_ARGUMENT);
    EXPECT_MESSAGE("joint_error_spread"); /* bad input #30 */
    config.joint_error_spread = 0.0;
    EXPECT(config.lumped_motion_walk == 0.0); /* the default: the paper's walk */
    config.lumped_motion_walk = 1.5;
    EXPECT_STATUS(lumped_tracker_init(mem, size, &setup, &config, &t), LUMPED_STATUS_INVALID_ARGUMENT);
    EXPECT_MESSAGE("lumped_motion_walk"); /* bad input #30 */
    config.lumped_motion_walk = 0.0;
    EXPECT(t == NULL); /* nothing written on failure */ /* bad input #77 */
    EXPECT_STATUS(lumped_tracker_init(mem, size, &setup, &config, &t), LUMPED_STATUS_OK);
    EXPECT(t == (LumpedTracker *)mem);

    /* Before any frame there is no pose. */
    double pose[16];
    EXPECT_STATUS(lumped_tracker_camera_from_end_effector(t, pose), LUMPED_STATUS_NO_FRAME_YET); /* bad input #74 */

    /* Frames from the sequence file. */
    LumpedSequence *seq = NULL;
    EXPECT_STATUS(lumped_sequence_open("/nonexistent.jsonl", &seq), LUMPED_STATUS_PARSE); /* bad input #8 */
    EXPECT_STATUS(lumped_sequence_open(NULL, &seq), LUMPED_STATUS_NULL_POINTER); /* bad input #77 */
    EXPECT_STATUS(lumped_sequence_open(argv[1], &seq), LUMPED_STATUS_OK);
    size_t n = 0;
    EXPECT_STATUS(lumped_sequence_frame_count(seq, &n), LUMPED_STATUS_OK);
    EXPECT(n > 10);
    LumpedFrame frame;
    EXPECT_STATUS(lumped_sequence_frame(seq, n, &frame, NULL, NULL, NULL), LUMPED_STATUS_INVALID_ARGUMENT); /* bad input #88 */
    EXPECT_STATUS(lumped_sequence_frame(seq, 0, &frame, NULL, NULL, NULL), LUMPED_STATUS_OK);

    /* Bad handles. */
    LumpedDiagnostics d;
    EXPECT_STATUS(lumped_tracker_step(NULL, &frame, &d), LUMPED_STATUS_NULL_POINTER); /* bad input #77 */
    double *garbage = calloc(1, size + 64);
    EXPECT_STATUS(lumped_tracker_step((LumpedTracker *)garbage, &frame, &d), LUMPED_STATUS_INVALID_HANDLE); /* bad input #81 */
    EXPECT_STATUS(lumped_tracker_step((LumpedTracker *)((char *)garbage + 4), &frame, &d), LUMPED_STATUS_MISALIGNED); /* bad input #79 */
    free(garbage);
    EXPECT_STATUS(lumped_tracker_step(t, NULL, &d), LUMPED_STATUS_NULL_POINTER); /* bad input #77 */

    /* Bad frames: each refused with its status, the tracker untouched. */
    LumpedFrame bad = frame;
    bad.joint_count = 6;
    EXPECT_STATUS(lumped_tracker_step(t, &bad, &d), LUMPED_STATUS_INVALID_LENGTH); /* bad input #42 */
    double nan_joints[7];
    memcpy(nan_joints, frame.joints, sizeof nan_joints);
    nan_joints[2] = NAN;
    bad = frame;
    bad.joints = nan_joints;
    EXPECT_STATUS(lumped_tracker_step(t, &bad, &d), LUMPED_STATUS_NOT_FINITE); /* bad input #40 */
    double crowd[2 * 33];
    for (int i = 0; i < 66; i++) crowd[i] = 100.0 + i;
    LumpedCameraFrame cams[2] = {frame.cameras[0], frame.cameras[1]};
    cams[0].points = crowd;
    cams[0].point_count = 33;
    bad = frame;
    bad.cameras = cams;
    EXPECT_STATUS(lumped_tracker_step(t, &bad, &d), LUMPED_STATUS_TOO_MANY_DETECTIONS); /* bad input #45 */
    EXPECT_MESSAGE("frame.cameras[0]: "); /* bad input #119 */
    cams[0] = frame.cameras[0];
    cams[0].points = NULL; /* count > 0 with NULL */
    EXPECT_STATUS(lumped_tracker_step(t, &bad, &d), LUMPED_STATUS_NULL_POINTER); /* bad input #77 */
    cams[0] = frame.cameras[0];
    LumpedKeypointDetection kp = {0, 10.0, 10.0, 2.0};
    cams[0].keypoints = &kp;
    cams[0].keypoint_count = 1;
    EXPECT_STATUS(lumped_tracker_step(t, &bad, &d), LUMPED_STATUS_INVALID_CONFIDENCE); /* bad input #46 */
    EXPECT_MESSAGE("a keypoint confidence is outside [0, 1]"); /* bad input #119 */
    cams[0] = frame.cameras[0];
    bad.camera_count = 5;
    EXPECT_STATUS(lumped_tracker_step(t, &bad, &d), LUMPED_STATUS_INVALID_LENGTH); /* bad input #47 */
    EXPECT_STATUS(lumped_tracker_camera_from_end_effector(t, pose), LUMPED_STATUS_NO_FRAME_YET); /* bad input #74 */

    /* And a good frame still works, with NULL diagnostics allowed. */
    EXPECT_STATUS(lumped_tracker_step(t, &frame, NULL), LUMPED_STATUS_OK); /* bad input #78 */
    /* Times: the sequence's frames carry theirs; the same time again is
       refused (the tracker unchanged), a frame without one is one period on. */
    EXPECT(frame.has_time == 1);
    EXPECT_STATUS(lumped_tracker_step(t, &frame, &d), LUMPED_STATUS_TIME_NOT_INCREASING); /* bad input #48 */
    bad = frame;
    bad.time = frame.time - 1.0;
    EXPECT_STATUS(lumped_tracker_step(t, &bad, &d), LUMPED_STATUS_TIME_NOT_INCREASING); /* bad input #49 */
    bad.time = NAN;
    EXPECT_STATUS(lumped_tracker_step(t, &bad, &d), LUMPED_STATUS_TIME_NOT_INCREASING); /* bad input #50 */
    bad = frame;
    bad.has_time = 2;
    EXPECT_STATUS(lumped_tracker_step(t, &bad, &d), LUMPED_STATUS_INVALID_ARGUMENT); /* bad input #51 */
    frame.has_time = 0;
    EXPECT_STATUS(lumped_tracker_step(t, &frame, &d), LUMPED_STATUS_OK);
    EXPECT(d.stages >= 1);
    EXPECT_STATUS(lumped_tracker_camera_from_end_effector(t, NULL), LUMPED_STATUS_NULL_POINTER); /* bad input #77 */
    EXPECT_STATUS(lumped_tracker_camera_from_end_effector(t, pose), LUMPED_STATUS_OK);
    EXPECT(isfinite(pose[3]) && pose[15] == 1.0);
    EXPECT_STATUS(lumped_tracker_camera_from_link(t, -7, pose), LUMPED_STATUS_INVALID_ARGUMENT); /* bad input #75 */
    EXPECT_STATUS(lumped_tracker_camera_from_link(t, 2, pose), LUMPED_STATUS_INVALID_ARGUMENT); /* bad input #75 */
    EXPECT_STATUS(lumped_tracker_camera_from_link(t, LUMPED_LINK_JAW_LEFT, pose), LUMPED_STATUS_OK);
    size_t count = 99;
    double errors[3];
    EXPECT_STATUS(lumped_tracker_joint_errors(t, NULL, 0, &count), LUMPED_STATUS_BUFFER_TOO_SMALL); /* bad input #80 */
    EXPECT(count == 3); /* bad input #80 */
    EXPECT_STATUS(lumped_tracker_joint_errors(t, errors, 3, &count), LUMPED_STATUS_OK);
    double lumped[6];
    EXPECT_STATUS(lumped_tracker_lumped_error(t, lumped), LUMPED_STATUS_OK);
    int32_t lost = -1;
    EXPECT_STATUS(lumped_tracker_is_lost(t, &lost), LUMPED_STATUS_OK);
    EXPECT(lost == 0);

    /* Forward kinematics and features. */
    double q[7] = {0, 0, 0.1, 0, 0, 0, 0.3}, fk[16];
    EXPECT_STATUS(lumped_tracker_forward_kinematics(t, LUMPED_LINK_END_EFFECTOR, q, 6, fk), LUMPED_STATUS_INVALID_LENGTH); /* bad input #76 */
    EXPECT_STATUS(lumped_tracker_forward_kinematics(t, 40, q, 7, fk), LUMPED_STATUS_INVALID_ARGUMENT); /* bad input #75 */
    EXPECT_STATUS(lumped_tracker_forward_kinematics(t, 6, q, 7, fk), LUMPED_STATUS_OK);
    /* psm_large_needle_driver.json reference_fk, q = (0, 0, 0.1, 0, 0, 0): frame 6 at z = -0.0935. */
    EXPECT(fabs(fk[11] + 0.0935) < 1e-9 && fabs(fk[3]) < 1e-12);
    q[1] = NAN;
    EXPECT_STATUS(lumped_tracker_forward_kinematics(t, 6, q, 7, fk), LUMPED_STATUS_NOT_FINITE); /* bad input #76 */
    size_t np = 0, nc = 0;
    LumpedPointFeature fp[3];
    LumpedCylinderFeature fc[1];
    EXPECT_STATUS(lumped_tracker_features(t, NULL, 0, &np, NULL, 0, &nc), LUMPED_STATUS_BUFFER_TOO_SMALL); /* bad input #80 */
    EXPECT(np == 3 && nc == 1); /* bad input #80 */
    EXPECT_STATUS(lumped_tracker_features(t, fp, 3, &np, fc, 1, &nc), LUMPED_STATUS_OK);
    EXPECT(fp[1].link == LUMPED_LINK_JAW_LEFT && fc[0].radius == 0.0042);

    /* Poses at the controller's rate: a correction copied out of the
       tracker, applied by a corrector to newer readings. Checked against a
       construction in C: camera_from_base * [exp(w) | b] * FK(q + e), the
       errors added to the readings from n_b = 4 on (eq:final_estimation_equation). */
    {
        size_t csize = lumped_corrector_size(), calign = lumped_corrector_align();
        EXPECT(csize > 0 && (calign & (calign - 1)) == 0);
        unsigned char *cmem = aligned_alloc(calign, (csize + calign) / calign * calign + calign);
        LumpedCorrector *k = NULL;
        EXPECT_STATUS(lumped_corrector_init(NULL, cmem, csize, &k), LUMPED_STATUS_NULL_POINTER); /* bad input #121 */
        EXPECT_STATUS(lumped_corrector_init(t, NULL, csize, &k), LUMPED_STATUS_NULL_POINTER); /* bad input #121 */
        EXPECT_STATUS(lumped_corrector_init(t, cmem, csize - 1, &k), LUMPED_STATUS_BUFFER_TOO_SMALL); /* bad input #121 */
        EXPECT_STATUS(lumped_corrector_init(t, cmem + 1, csize, &k), LUMPED_STATUS_MISALIGNED); /* bad input #121 */
        EXPECT(k == NULL);
        memset(cmem, 0, csize);
        LumpedCorrection c;
        EXPECT_STATUS(lumped_tracker_correction(t, NULL), LUMPED_STATUS_NULL_POINTER); /* bad input #77 */
        EXPECT_STATUS(lumped_tracker_correction(t, &c), LUMPED_STATUS_OK);
        EXPECT(c.started == 1 && c.error_count == 3 && c.camera_count == 0);
        double kp[16], want[16], fk[16], tl[16], tmp[16];
        /* Memory that holds no corrector. */
        EXPECT_STATUS(lumped_corrector_camera_from_end_effector((LumpedCorrector *)cmem, &c, q, 7, NULL, 0, kp),
                      LUMPED_STATUS_INVALID_HANDLE); /* bad input #121 */
        EXPECT_STATUS(lumped_corrector_init(t, cmem, csize, &k), LUMPED_STATUS_OK);
        EXPECT(k == (LumpedCorrector *)cmem);
        double qn[7] = {0.1, -0.2, 0.12, 0.3, 0.2, -0.1, 0.4}, qe[7];
        for (int j = 0; j < 7; j++) qe[j] = qn[j] + (j >= 4 ? c.errors[j - 4] : 0.0);
        EXPECT_STATUS(lumped_corrector_camera_from_end_effector(k, &c, qn, 7, NULL, 0, kp), LUMPED_STATUS_OK);
        EXPECT_STATUS(lumped_tracker_forward_kinematics(t, LUMPED_LINK_END_EFFECTOR, qe, 7, fk), LUMPED_STATUS_OK);
        pose_of_lumped(c.lumped, tl);
        mul4(camera_from_base, tl, tmp);
        mul4(tmp, fk, want);
        EXPECT(max_diff(kp, want) < 1e-9);
        /* The tracker's own pose is the same call at its last frame's readings. */
        EXPECT_STATUS(lumped_corrector_camera_from_end_effector(k, &c, frame.joints, frame.joint_count, NULL, 0, kp), LUMPED_STATUS_OK);
        EXPECT_STATUS(lumped_tracker_camera_from_end_effector(t, pose), LUMPED_STATUS_OK);
        EXPECT(max_diff(kp, pose) < 1e-12);
        /* A zero correction is calibration only. */
        LumpedCorrection zero;
        memset(&zero, 0, sizeof zero);
        zero.error_count = 3;
        EXPECT_STATUS(lumped_corrector_camera_from_end_effector(k, &zero, qn, 7, NULL, 0, kp), LUMPED_STATUS_OK);
        EXPECT_STATUS(lumped_tracker_forward_kinematics(t, LUMPED_LINK_END_EFFECTOR, qn, 7, fk), LUMPED_STATUS_OK);
        mul4(camera_from_base, fk, want);
        EXPECT(max_diff(kp, want) < 1e-12);
        /* A link: the jaw. */
        EXPECT_STATUS(lumped_corrector_camera_from_link(k, &c, qn, 7, NULL, 0, LUMPED_LINK_JAW_LEFT, kp), LUMPED_STATUS_OK);
        EXPECT_STATUS(lumped_corrector_camera_from_link(k, &c, qn, 7, NULL, 0, 2, kp), LUMPED_STATUS_INVALID_ARGUMENT); /* bad input #121 */
        EXPECT_MESSAGE("link: before frame n_b");
        /* Bad input: a status and a message, nothing written. */
        kp[0] = 42.0;
        EXPECT_STATUS(lumped_corrector_camera_from_end_effector(k, &c, qn, 6, NULL, 0, kp), LUMPED_STATUS_INVALID_LENGTH); /* bad input #121 */
        EXPECT_MESSAGE("joints: not one per tool reading");
        EXPECT_STATUS(lumped_corrector_camera_from_end_effector(k, &c, qn, 7, qn, 1, kp), LUMPED_STATUS_INVALID_LENGTH); /* bad input #121 */
        EXPECT_STATUS(lumped_corrector_camera_from_end_effector(k, &c, qn, 100, NULL, 0, kp), LUMPED_STATUS_INVALID_LENGTH); /* bad input #121 */
        EXPECT_STATUS(lumped_corrector_camera_from_end_effector(k, &c, NULL, 7, NULL, 0, kp), LUMPED_STATUS_NULL_POINTER); /* bad input #121 */
        EXPECT_STATUS(lumped_corrector_camera_from_end_effector(k, NULL, qn, 7, NULL, 0, kp), LUMPED_STATUS_NULL_POINTER); /* bad input #121 */
        EXPECT_STATUS(lumped_corrector_camera_from_end_effector(k, &c, qn, 7, NULL, 0, NULL), LUMPED_STATUS_NULL_POINTER); /* bad input #121 */
        qe[1] = NAN;
        EXPECT_STATUS(lumped_corrector_camera_from_end_effector(k, &c, qe, 7, NULL, 0, kp), LUMPED_STATUS_NOT_FINITE); /* bad input #121 */
        qe[1] = 1e308;
        qe[2] = 1e308;
        EXPECT_STATUS(lumped_corrector_camera_from_end_effector(k, &c, qe, 7, NULL, 0, kp), LUMPED_STATUS_NOT_FINITE); /* bad input #121 */
        LumpedCorrection bad_c = c;
        bad_c.error_count = 99;
        EXPECT_STATUS(lumped_corrector_camera_from_end_effector(k, &bad_c, qn, 7, NULL, 0, kp), LUMPED_STATUS_INVALID_LENGTH); /* bad input #121 */
        bad_c.error_count = 0; /* a Lumped Error tracker's */
        EXPECT_STATUS(lumped_corrector_camera_from_end_effector(k, &bad_c, qn, 7, NULL, 0, kp), LUMPED_STATUS_INVALID_ARGUMENT); /* bad input #121 */
        EXPECT_MESSAGE("another configuration");
        bad_c = c;
        bad_c.lumped[4] = INFINITY;
        EXPECT_STATUS(lumped_corrector_camera_from_end_effector(k, &bad_c, qn, 7, NULL, 0, kp), LUMPED_STATUS_NOT_FINITE); /* bad input #121 */
        EXPECT(kp[0] == 42.0); /* bad input #121 */
        free(cmem);
    }

    /* Controllers. */
    double goal[3] = {0.0, 0.0, 0.1}, here[3] = {0.0, 0.0, 0.0}, target[3], dist = -1.0;
    EXPECT_STATUS(lumped_tracker_position_step(t, goal, here, 0.0, target, &dist), LUMPED_STATUS_INVALID_ARGUMENT); /* bad input #73 */
    EXPECT_STATUS(lumped_tracker_position_step(t, goal, here, 0.001, target, &dist), LUMPED_STATUS_OK);
    EXPECT(dist > 0.0 && fabs(sqrt(target[0] * target[0] + target[1] * target[1] + target[2] * target[2]) - 0.001) < 1e-12);
    double rot[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, out_rot[9];
    EXPECT_STATUS(lumped_tracker_orientation_target(t, rot, out_rot), LUMPED_STATUS_OK);
    rot[0] = 2.0;
    EXPECT_STATUS(lumped_tracker_orientation_target(t, rot, out_rot), LUMPED_STATUS_NOT_RIGID); /* bad input #13 */
    EXPECT_STATUS(lumped_tracker_reinitialize(t), LUMPED_STATUS_OK);

    /* Heap trackers, JSON, free. */
    LumpedTracker *h = NULL;
    /* Unbounded work is refused at set-up (UINT32_MAX tries or stages). */
    LumpedConfig huge = config;
    huge.init_tries = UINT32_MAX;
    EXPECT_STATUS(lumped_tracker_new(&setup, &huge, &h), LUMPED_STATUS_INVALID_ARGUMENT); /* bad input #23 */
    EXPECT(h == NULL); /* bad input #23 */
    huge = config;
    huge.max_stages = UINT32_MAX;
    EXPECT_STATUS(lumped_tracker_new(&setup, &huge, &h), LUMPED_STATUS_INVALID_ARGUMENT); /* bad input #25 */
    huge = config;
    huge.frame_period = 0.0;
    EXPECT_STATUS(lumped_tracker_new(&setup, &huge, &h), LUMPED_STATUS_INVALID_ARGUMENT); /* bad input #31 */
    EXPECT(h == NULL); /* bad input #31 */
    EXPECT_STATUS(lumped_tracker_new(&setup, &config, &h), LUMPED_STATUS_OK);
    EXPECT_STATUS(lumped_tracker_step(h, &frame, &d), LUMPED_STATUS_OK);

    /* The storage does not change a result: a heap tracker and one in
       caller memory, set up alike, give the same bits. Only the heap takes
       more than LUMPED_MAX_PARTICLES, up to LUMPED_MAX_HEAP_PARTICLES. */
    {
        unsigned char *mem2 = aligned_alloc(align, rounded);
        LumpedTracker *c2 = NULL, *big = NULL;
        EXPECT(mem2 != NULL);
        EXPECT_STATUS(lumped_tracker_init(mem2, rounded, &setup, &config, &c2), LUMPED_STATUS_OK);
        EXPECT_STATUS(lumped_tracker_step(c2, &frame, &d), LUMPED_STATUS_OK);
        double from_heap[6], from_caller[6];
        EXPECT_STATUS(lumped_tracker_lumped_error(h, from_heap), LUMPED_STATUS_OK);
        EXPECT_STATUS(lumped_tracker_lumped_error(c2, from_caller), LUMPED_STATUS_OK);
        EXPECT(memcmp(from_heap, from_caller, sizeof from_heap) == 0); /* bad input #114 */
        LumpedConfig many = config;
        many.particles = LUMPED_MAX_PARTICLES + 1;
        EXPECT_STATUS(lumped_tracker_init(mem2, rounded, &setup, &many, &c2), LUMPED_STATUS_INVALID_ARGUMENT); /* bad input #35 */
        many.particles = 3000;
        EXPECT_STATUS(lumped_tracker_new(&setup, &many, &big), LUMPED_STATUS_OK); /* bad input #114 */
        /* A frame that shows nothing leaves the initial draw's equal
           weights: the effective count is then the count in use. */
        LumpedCameraFrame blind[2] = {{NULL, 0, NULL, 0, NULL, 0}, {NULL, 0, NULL, 0, NULL, 0}};
        LumpedFrame dark = frame;
        dark.cameras = blind;
        dark.has_time = 0;
        EXPECT_STATUS(lumped_tracker_step(big, &dark, &d), LUMPED_STATUS_OK); /* bad input #60 */
        EXPECT(fabs(d.effective_particles - 3000.0) < 1e-6); /* bad input #60 */
        EXPECT_STATUS(lumped_tracker_step(big, &frame, &d), LUMPED_STATUS_OK);
        EXPECT_STATUS(lumped_tracker_free(big), LUMPED_STATUS_OK);
        many.particles = LUMPED_MAX_HEAP_PARTICLES + 1;
        big = NULL;
        EXPECT_STATUS(lumped_tracker_new(&setup, &many, &big), LUMPED_STATUS_INVALID_ARGUMENT); /* bad input #35 */
        EXPECT(big == NULL); /* bad input #35 */
        free(mem2);
    }
    EXPECT_STATUS(lumped_tracker_free(h), LUMPED_STATUS_OK);
    EXPECT_STATUS(lumped_tracker_free(NULL), LUMPED_STATUS_OK); /* bad input #78 */

    /* Lifetimes: misuse gets a status and reads no freed memory (this
       program also runs under valgrind). */
    double lum_after[6];
    EXPECT_STATUS(lumped_tracker_free(h), LUMPED_STATUS_INVALID_HANDLE);                 /* double free */ /* bad input #82 */
    EXPECT_STATUS(lumped_tracker_step(h, &frame, &d), LUMPED_STATUS_INVALID_HANDLE);     /* step after free */ /* bad input #83 */
    EXPECT_STATUS(lumped_tracker_lumped_error(h, lum_after), LUMPED_STATUS_INVALID_HANDLE); /* bad input #83 */
    EXPECT_STATUS(lumped_tracker_free(t), LUMPED_STATUS_CALLER_MEMORY);                  /* caller memory */ /* bad input #84 */
    EXPECT_STATUS(lumped_tracker_step(t, &frame, &d), LUMPED_STATUS_OK);                 /* still live */ /* bad input #84 */
    EXPECT_STATUS(lumped_tracker_free((LumpedTracker *)&config), LUMPED_STATUS_INVALID_HANDLE); /* never a tracker */ /* bad input #85 */
    setup.n_b = 5; /* reusing the memory for a set-up that fails ... */
    EXPECT_STATUS(lumped_tracker_init(mem, size, &setup, &config, &t), LUMPED_STATUS_SETUP); /* bad input #86 */
    /* lumped_last_error says what the status cannot: here the rule broken. */
    char why[256];
    size_t why_len = lumped_last_error(why, sizeof why);
    EXPECT(why_len == strlen(why) && strstr(why, "before frame n_b") != NULL); /* bad input #119 */
    char tiny[8];
    EXPECT(lumped_last_error(tiny, sizeof tiny) == why_len && strlen(tiny) == 7); /* cut, NUL-terminated */ /* bad input #119 */
    EXPECT(lumped_last_error(NULL, 0) == why_len); /* bad input #119 */
    setup.n_b = 4;
    EXPECT_STATUS(lumped_tracker_step(t, &frame, &d), LUMPED_STATUS_INVALID_HANDLE);     /* ... ends the old tracker */ /* bad input #86 */
    EXPECT_STATUS(lumped_tracker_init(mem, size, &setup, &config, &t), LUMPED_STATUS_OK);
    EXPECT(lumped_last_error(NULL, 0) == 0); /* a call that succeeds clears it */ /* bad input #119 */
    const char *not_json = "{\"format\": 3}";
    EXPECT_STATUS(lumped_tracker_new_from_json(not_json, strlen(not_json), LUMPED_MODE_LUMPED, 0, 0, &h), LUMPED_STATUS_PARSE); /* bad input #10 */
    lumped_last_error(why, sizeof why);
    EXPECT(strstr(why, "format") != NULL); /* bad input #119 */
    /* A sequence whose third line is bad: the message names the line. */
    {
        char bad_path[4096];
        snprintf(bad_path, sizeof bad_path, "%s.bad.jsonl", argv[0]);
        FILE *in = fopen(argv[1], "r"), *bad_file = fopen(bad_path, "w");
        EXPECT(in != NULL && bad_file != NULL);
        if (in && bad_file) {
            char *line = NULL;
            size_t cap = 0;
            for (int k = 0; k < 2 && getline(&line, &cap, in) > 0; k++) fputs(line, bad_file);
            fputs("{\"t\": \"later\"}\n", bad_file);
            free(line);
        }
        if (in) fclose(in);
        if (bad_file) fclose(bad_file);
        LumpedSequence *bad_seq = NULL;
        EXPECT_STATUS(lumped_sequence_open(bad_path, &bad_seq), LUMPED_STATUS_PARSE);
        lumped_last_error(why, sizeof why);
        EXPECT(strncmp(why, "line 3: ", 8) == 0); /* bad input #119 */
        remove(bad_path);
    }
    EXPECT_STATUS(lumped_sequence_new_tracker(seq, 9, 0, 0, &h), LUMPED_STATUS_INVALID_ARGUMENT); /* bad input #36 */
    EXPECT_STATUS(lumped_sequence_new_tracker(seq, LUMPED_MODE_LUMPED, LUMPED_MAX_HEAP_PARTICLES + 1, 0, &h), LUMPED_STATUS_INVALID_ARGUMENT); /* bad input #35 */
    EXPECT_STATUS(lumped_sequence_new_tracker(seq, LUMPED_MODE_LUMPED, 3000, 0, &h), LUMPED_STATUS_OK);
    EXPECT_STATUS(lumped_tracker_free(h), LUMPED_STATUS_OK);

    /* dVRK kinematics files: the same PSM, so the same forward kinematics. */
    if (argc > 3) {
        LumpedTracker *dv = NULL;
        EXPECT_STATUS(lumped_tracker_new_with_dvrk_files(NULL, argv[3], &setup, &config, &dv), LUMPED_STATUS_NULL_POINTER); /* bad input #77 */
        EXPECT_STATUS(lumped_tracker_new_with_dvrk_files("/nonexistent.json", NULL, &setup, &config, &dv), LUMPED_STATUS_PARSE); /* bad input #106 */
        EXPECT_STATUS(lumped_tracker_new_with_dvrk_files(argv[2], argv[3], &setup, &config, &dv), LUMPED_STATUS_OK);
        double q2[7] = {0.1, -0.2, 0.15, 0.3, -0.4, 0.5, 0.2}, a[16], b[16];
        EXPECT_STATUS(lumped_tracker_forward_kinematics(dv, LUMPED_LINK_END_EFFECTOR, q2, 7, a), LUMPED_STATUS_OK);
        EXPECT_STATUS(lumped_tracker_forward_kinematics(t, LUMPED_LINK_END_EFFECTOR, q2, 7, b), LUMPED_STATUS_OK);
        double worst = 0.0;
        for (int i = 0; i < 16; i++) worst = fmax(worst, fabs(a[i] - b[i]));
        EXPECT(worst < 1e-12);
        EXPECT_STATUS(lumped_tracker_step(dv, &frame, &d), LUMPED_STATUS_OK);
        lumped_tracker_free(dv);
    }
    /* A dVRK arm configuration in the current layout (share folder, tool
       index, `tooltip_offset`): loads with nothing skipped; the insertion
       read in millimetres is refused by the file's limits. */
    if (argc > 4) {
        char arm[4096];
        snprintf(arm, sizeof arm, "%s/arm/PSM_LARGE_NEEDLE_DRIVER_400006.json", argv[4]);
        LumpedTracker *dv = NULL;
        uint32_t skipped = 99;
        EXPECT_STATUS(lumped_tracker_new_with_dvrk_arm(NULL, arm, NULL, &setup, &config, &skipped, &dv), LUMPED_STATUS_NULL_POINTER); /* bad input #77 */
        EXPECT_STATUS(lumped_tracker_new_with_dvrk_arm(argv[4], arm, "NO_SUCH_TOOL:1", &setup, &config, &skipped, &dv), LUMPED_STATUS_PARSE); /* bad input #101 */
        EXPECT_STATUS(lumped_tracker_new_with_dvrk_arm(argv[4], arm, NULL, &setup, &config, &skipped, &dv), LUMPED_STATUS_OK);
        EXPECT(skipped == 0);
        double q_mm[7];
        memcpy(q_mm, frame.joints, sizeof q_mm);
        q_mm[2] *= 1000.0;
        LumpedFrame mm = frame;
        mm.joints = q_mm;
        EXPECT_STATUS(lumped_tracker_step(dv, &mm, &d), LUMPED_STATUS_OUTSIDE_LIMITS); /* bad input #52 */
        EXPECT_STATUS(lumped_tracker_step(dv, &frame, &d), LUMPED_STATUS_OK);
        lumped_tracker_free(dv);
    }
    EXPECT_STATUS(lumped_sequence_free(seq), LUMPED_STATUS_OK);
    EXPECT_STATUS(lumped_sequence_free(seq), LUMPED_STATUS_INVALID_HANDLE);              /* double free */ /* bad input #82 */
    EXPECT_STATUS(lumped_sequence_free(NULL), LUMPED_STATUS_OK); /* bad input #78 */
    free(mem);

    printf("%d passed, %d failed\n", passed, failed);
    return failed ? 1 : 0;
}
