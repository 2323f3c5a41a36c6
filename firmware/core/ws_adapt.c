#include "ws_adapt.h"
#include "ws_player.h"

void ws_imu_init(ws_imu_t *m)
{
    uint8_t *p = (uint8_t *)m;
    for (uint16_t i = 0; i < sizeof *m; i++)
        p[i] = 0;
}

static int32_t iabs32(int32_t v) { return v < 0 ? -v : v; }

/* (A1) atan(t) ~ t (pi/4 + 0.273 (1 - |t|)) for |t| <= 1 (max error 0.0038 rad), the other octants by
 * atan(t) = +-pi/2 - atan(1/t). */
int32_t ws_atan2_urad(int32_t y, int32_t x)
{
    int32_t ay = iabs32(y), ax = iabs32(x);
    int8_t swap = ay > ax;
    int32_t num = swap ? ax : ay, den = swap ? ay : ax;
    if (den == 0)
        return 0;
    int32_t t = (num << 15) / den;                           /* |t| in Q15, <= 32768 (num < 2^16) */
    int32_t k = 785398L + (int32_t)((273000L * (32768L - t)) >> 15);   /* urad */
    int32_t a = (t * (k >> 5)) >> 10;                          /* urad */
    if (swap)
        a = 1570796L - a;
    return y < 0 ? -a : a;
}

int16_t ws_imu_raw(const ws_imu_t *m, uint8_t i)
{
    return (int16_t)(((uint16_t)m->bytes[2 * i] << 8) | m->bytes[2 * i + 1]);
}

void ws_imu_update(ws_imu_t *m)
{
    if (m->samples != 0xFFFFu)
        m->samples++;
    int32_t acc = ws_atan2_urad(ws_imu_raw(m, 0), ws_imu_raw(m, 1));   /* (A1) roll from accel y, z */
    int16_t gx = ws_imu_raw(m, 3);
    if (!(m->flags & WS_IMU_CALIBRATED)) {   /* at rest: the mean gyro is its bias, the mean roll the standing */
        m->acc0_urad += gx;
        m->roll_urad += acc >> WS_IMU_CAL_SHIFT;
        if (m->samples == (1u << WS_IMU_CAL_SHIFT)) {
            m->bias = (int16_t)(m->acc0_urad >> WS_IMU_CAL_SHIFT);
            m->acc0_urad = m->roll_urad;
            m->roll_urad = 0;
            m->flags |= WS_IMU_CALIBRATED;
        }
        return;
    }
    int32_t g = (int32_t)gx - m->bias;
    m->rate = (int16_t)((g * WS_IMU_RATE_Q16) >> 16);                   /* (A2) */
    m->roll_urad += (g * WS_IMU_GYRO_NUM) >> WS_IMU_GYRO_SHIFT;          /* (A2) integrate */
    m->roll_urad += ((acc - m->acc0_urad) - m->roll_urad) >> WS_IMU_TAU_SHIFT;   /* (A3) */
}

int16_t ws_imu_roll(const ws_imu_t *m)
{
    int32_t r = m->roll_urad / 100;
    return (int16_t)(r > 32767 ? 32767 : r < -32767 ? -32767 : r);
}

int16_t ws_imu_rate(const ws_imu_t *m) { return m->rate; }

void ws_adapt_start(ws_adapt_t *a, uint8_t on)
{
    a->on = on ? WS_ADAPT_ON : 0;
    a->correction_ms = 0;
}

uint8_t ws_adapt_frame(ws_adapt_t *a, const ws_imu_t *m)
{
    int32_t phi = m->roll_urad / 1000;                       /* mrad */
    phi = phi > 20000 ? 20000 : phi < -20000 ? -20000 : phi;
    uint8_t away = phi && m->rate && (phi > 0) == (m->rate > 0);   /* rolling away from upright */
    int32_t r = iabs32(phi);
    if (away && r >= WS_ADAPT_PAUSE_MRAD)   /* (A5) the fall guard: wait while it leans out further */
        a->on |= WS_ADAPT_PAUSED;
    else
        a->on &= (uint8_t)~WS_ADAPT_PAUSED;
    uint8_t step = WS_FRAME_MS;
    if (a->on & WS_ADAPT_PAUSED) {
        step = 0;
    } else if (away) {   /* (A4) outside the normal sway, the clock slows as the LIP's orbit grows */
        int32_t v = (int32_t)m->rate * 1000 / WS_ADAPT_OMEGA_MILLI;   /* roll rate / omega, mrad */
        int32_t e = phi * phi + v * v;                               /* mrad^2 */
        const int32_t e0 = WS_ADAPT_R0_MRAD * WS_ADAPT_R0_MRAD, e1 = WS_ADAPT_R1_MRAD * WS_ADAPT_R1_MRAD;
        if (e >= e1)
            step = 0;
        else if (e > e0)
            step = (uint8_t)(WS_FRAME_MS - (e - e0) * WS_FRAME_MS / (e1 - e0));
    }
    a->correction_ms -= WS_FRAME_MS - step;   /* (A6) */
    return step;
}
