/* The IMU's roll estimate and the gyro-adaptive keyframe clock (docs/adapt.md, equations A1-A6).
 * Portable (AVR and host), integer arithmetic only. The MPU-6050 is set to +-500 deg/s and +-2 g and
 * read every WS_IMU_PERIOD_MS (firmware/avr/twi.c); ws_imu_update takes each sample's 8 raw bytes. */
#ifndef WS_ADAPT_H
#define WS_ADAPT_H
#include <stdint.h>

#define WS_IMU_PERIOD_MS 5        /* 200 Hz */
#define WS_IMU_FIRST_REG 0x3D      /* the burst: ACCEL_YOUT_H .. GYRO_XOUT_L, what the roll needs */
#define WS_IMU_RAW_LEN 8          /* 0x3D-0x44: accel y, accel z, temp, gyro x */
#define WS_IMU_DLPF 3             /* CONFIG DLPF_CFG 3: 44 Hz accel, 42 Hz gyro bandwidth */
#define WS_IMU_FS_SEL 1           /* +-500 deg/s: 65.5 LSB per deg/s */
#define WS_IMU_AFS_SEL 0          /* +-2 g: 16384 LSB per g */
#define WS_IMU_CAL_SHIFT 7        /* 2^7 = 128 samples (0.64 s) at rest: gyro bias and the standing roll */
#define WS_IMU_TAU_SHIFT 7        /* complementary filter: 1/128 of the accel roll per sample, tau 0.64 s (A3) */
/* (A2) one gyro LSB over one sample period in urad: 5 ms / 65.5 LSB per deg/s = 1.332312 urad, as
 * raw * 21829 >> 14 (1.332336, 18 ppm high). */
#define WS_IMU_GYRO_NUM 21829L
#define WS_IMU_GYRO_SHIFT 14
/* one gyro LSB in rad/s x 1e-3 x 2^16: 266.4624 urad/s -> 17.463 */
#define WS_IMU_RATE_Q16 17463L

/* The adaptive law's parameters (A4-A6), docs/adapt.md (#ifndef: a build may try others with -D). */
#ifndef WS_ADAPT_OMEGA_MILLI
#define WS_ADAPT_OMEGA_MILLI 11072L   /* (A4) LIP natural frequency sqrt(g / z_c), 1e-3 rad/s, g = 9.80665: z_c = the hip height
                                         0.08 m of config/lip_paper.yaml's mapping (tests/test_imu.py checks it) */
#endif
#ifndef WS_ADAPT_R0_MRAD
#define WS_ADAPT_R0_MRAD 200L         /* (A4) the normal sway: sqrt(phi^2 + (phi_dot / omega)^2) up to this: no change */
#endif
#ifndef WS_ADAPT_R1_MRAD
#define WS_ADAPT_R1_MRAD 350L         /* ... the clock stops at this while the roll grows */
#endif
#ifndef WS_ADAPT_PAUSE_MRAD
#define WS_ADAPT_PAUSE_MRAD 110L      /* (A5) |roll| at or above this while it grows: the keyframe clock stops
                                         (until the roll turns back, or is below it again) */
#endif

/* STATUS imu flags */
#define WS_IMU_FOUND 0x01         /* WHO_AM_I read 0x68 and the set-up writes were ACKed */
#define WS_IMU_CALIBRATED 0x02    /* the rest calibration is done: roll and rate are valid */
#define WS_IMU_ADAPTING 0x04      /* the playback runs with the adaptive clock */
#define WS_IMU_PAUSED 0x08        /* ... which is stopped now (A5) */

typedef struct {
    int32_t roll_urad;        /* roll of the hip bar relative to the standing pose, urad (A3);
                                 during the calibration the sum of the accelerometer rolls */
    int32_t acc0_urad;        /* the standing pose's accelerometer roll; during it the gyro sum */
    int16_t rate;             /* roll rate, mrad/s (A2) */
    int16_t bias;             /* gyro x bias, LSB */
    uint16_t samples;         /* samples since boot (saturates); the first 2^WS_IMU_CAL_SHIFT calibrate */
    uint8_t flags;
    uint8_t bytes[WS_IMU_RAW_LEN];   /* the last sample as read: 0x3D-0x44, big-endian (the TWI driver
                                        fills it; ws_imu_update reads it) */
} ws_imu_t;

typedef struct {
    uint8_t on;               /* bit 0: this PLAY adapts; bit 1: paused (A5) */
    int32_t correction_ms;    /* playback clock minus frame time since PLAY (A6): <= 0 */
} ws_adapt_t;
#define WS_ADAPT_ON 0x01
#define WS_ADAPT_PAUSED 0x02

void ws_imu_init(ws_imu_t *m);
/* The sample in m->bytes: calibration, then (A1-A3). */
void ws_imu_update(ws_imu_t *m);
int16_t ws_imu_raw(const ws_imu_t *m, uint8_t i);   /* register value i: accel y, accel z, temp, gyro x */
int16_t ws_imu_roll(const ws_imu_t *m);       /* 1e-4 rad */
int16_t ws_imu_rate(const ws_imu_t *m);       /* 1e-3 rad/s */
/* atan2(y, x) in urad for x > 0 (|result| < pi/2), the polynomial of (A1). */
int32_t ws_atan2_urad(int32_t y, int32_t x);

void ws_adapt_start(ws_adapt_t *a, uint8_t on);
/* The playback clock's step for the next frame, ms (nominal WS_FRAME_MS; A4, A5). */
uint8_t ws_adapt_frame(ws_adapt_t *a, const ws_imu_t *m);
#endif
