#include "ws_player.h"

static void copy(uint16_t *d, const uint16_t *s)
{
    for (uint8_t i = 0; i < WS_SERVO_COUNT; i++)
        d[i] = s[i];
}

uint16_t ws_lerp(uint16_t a, uint16_t b, uint32_t num, uint32_t den)
{
    if (num >= den)
        return b;
    int32_t d = (int32_t)b - (int32_t)a;
    uint32_t m = (uint32_t)(d < 0 ? -d : d) * num;   /* <= 65535 * 65535 */
    uint32_t q = (m + den / 2) / den;
    return (uint16_t)(d < 0 ? a - q : a + q);
}

void ws_player_init(ws_player_t *pl, const uint16_t home[WS_SERVO_COUNT])
{
    pl->state = WS_STATE_HOLDING;
    pl->slot.valid = 0;
    pl->slot.n = 0;
    pl->cycle = 0;
    pl->t_ms = 0;
    pl->k = 0;
    copy(pl->hold, home);
    copy(pl->start, home);
}

static void seek_start(ws_player_t *pl, const ws_store_t *s)
{
    uint16_t dt;
    pl->k = 1;
    ws_store_get(s, &pl->slot, 0, &dt, pl->p0);
    pl->tk0 = dt;
    if (pl->slot.n > 1) {
        ws_store_get(s, &pl->slot, 1, &dt, pl->p1);
        pl->tk1 = pl->tk0 + dt;
    } else {
        copy(pl->p1, pl->p0);
        pl->tk1 = pl->tk0;
    }
}

uint32_t ws_player_play(ws_player_t *pl, const ws_store_t *s, const ws_slot_t *slot, uint16_t repeat,
                        uint32_t start_frame, const uint16_t from[WS_SERVO_COUNT])
{
    uint16_t dt, p[WS_SERVO_COUNT];
    pl->slot = *slot;
    pl->repeat = repeat;
    pl->cycle = 0;
    pl->start_frame = start_frame;
    pl->t_ms = 0;
    copy(pl->start, from);
    uint32_t t = 0;
    for (uint16_t k = 0; k < slot->n; k++) {
        ws_store_get(s, slot, k, &dt, p);
        t += dt;
        if (k == 0) {
            pl->t0 = t;
            copy(pl->kf0, p);
        }
    }
    copy(pl->last, p);
    pl->duration_ms = t;
    seek_start(pl, s);
    pl->state = WS_STATE_PLAYING;
    return t;
}

void ws_player_stop(ws_player_t *pl, const uint16_t pose[WS_SERVO_COUNT])
{
    copy(pl->hold, pose);
    pl->state = WS_STATE_HOLDING;
}

void ws_player_frame(ws_player_t *pl, const ws_store_t *s, uint32_t frame, uint16_t out[WS_SERVO_COUNT])
{
    if (pl->state != WS_STATE_PLAYING) {
        copy(out, pl->hold);
        return;
    }
    if (frame < pl->start_frame) {
        copy(out, pl->start);
        return;
    }
    uint32_t t = (frame - pl->start_frame) * (uint32_t)WS_FRAME_MS;
    uint32_t c = pl->duration_ms ? t / pl->duration_ms : 1;
    pl->t_ms = t;
    if ((pl->repeat && c >= pl->repeat) || pl->duration_ms == 0) {
        /* Past the end of the last cycle: hold the last keyframe. */
        copy(out, pl->last);
        ws_player_stop(pl, out);
        pl->cycle = (uint16_t)(c > 0xFFFFu ? 0xFFFFu : c);
        pl->k = pl->slot.n - 1;
        return;
    }
    uint32_t tc = t - c * pl->duration_ms;       /* time within this cycle */
    const uint16_t *from = c ? pl->last : pl->start;   /* a repeat starts from the last keyframe */
    if (c != pl->cycle || tc < pl->tk0) {
        pl->cycle = (uint16_t)c;
        seek_start(pl, s);
    }
    if (tc <= pl->t0) {
        pl->k = 0;
        for (uint8_t i = 0; i < WS_SERVO_COUNT; i++)
            out[i] = pl->t0 ? ws_lerp(from[i], pl->kf0[i], tc, pl->t0) : pl->kf0[i];
        return;
    }
    if (pl->k == 0)
        seek_start(pl, s);
    while (tc > pl->tk1 && pl->k + 1 < pl->slot.n) {   /* advance to the segment holding tc */
        uint16_t dt;
        pl->k++;
        copy(pl->p0, pl->p1);
        pl->tk0 = pl->tk1;
        ws_store_get(s, &pl->slot, pl->k, &dt, pl->p1);
        pl->tk1 += dt;
    }
    for (uint8_t i = 0; i < WS_SERVO_COUNT; i++)
        out[i] = ws_lerp(pl->p0[i], pl->p1[i], tc - pl->tk0, pl->tk1 - pl->tk0);
}
