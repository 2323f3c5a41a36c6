#include "ws_player.h"

static void copy(uint16_t *d, const uint16_t *s)
{
    for (uint8_t i = 0; i < WS_SERVO_COUNT; i++)
        d[i] = s[i];
}

/* docs/frames.md (F4): nearest integer, exact halves up. Falling, a - x rounds its halves toward a. */
uint16_t ws_lerp(uint16_t a, uint16_t b, uint32_t num, uint32_t den)
{
    if (num >= den)
        return b;
    if (b >= a)
        return (uint16_t)(a + ((uint32_t)(b - a) * num + den / 2) / den);   /* <= 65535 * 65534 + den */
    return (uint16_t)(a - ((uint32_t)(a - b) * num + (den - 1) / 2) / den);
}

void ws_player_init(ws_player_t *pl, const uint16_t home[WS_SERVO_COUNT])
{
    pl->state = WS_STATE_HOLDING;
    pl->slot.valid = 0;
    pl->slot.n = 0;
    pl->cycle = 0;
    pl->start_frame = pl->clock_frame = 0;
    pl->adj_ms = 0;
    pl->k = 0;
    copy(pl->hold, home);
    copy(pl->start, home);
}

static void keyframe(const ws_player_t *pl, const ws_store_t *s, uint16_t k, uint16_t p[WS_SERVO_COUNT])
{
    uint16_t dt;
    ws_store_get(s, &pl->slot, k, &dt, p);
}

static void seek_start(ws_player_t *pl, const ws_store_t *s)
{
    uint16_t dt;
    pl->k = 1;
    keyframe(pl, s, 0, pl->p0);
    pl->tk0 = pl->t0;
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
    pl->start_frame = pl->clock_frame = start_frame;
    pl->clock_ms = 0;
    pl->adj_ms = 0;
    copy(pl->start, from);
    uint32_t t = 0;
    for (uint16_t k = 0; k < slot->n; k++) {
        ws_store_get(s, slot, k, &dt, p);
        if (k == 0)
            pl->t0 = dt;
        t += dt;
    }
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

/* Advance the playback clock to `frame` (F2, F3): the time within the cycle, kept per cycle so that it
 * never wraps; 1 once the last cycle is over (the last keyframe is then held). */
static uint8_t run_clock(ws_player_t *pl, uint32_t frame)
{
    uint32_t tc = pl->clock_ms + (frame - pl->clock_frame) * (uint32_t)WS_FRAME_MS;
    tc += (uint32_t)(int32_t)pl->adj_ms;   /* (A6) adaptive clock; >= the last frame's clock */
    pl->adj_ms = 0;
    uint32_t d = pl->duration_ms;
    pl->clock_frame = frame;
    if (tc >= d) {   /* into a later cycle */
        uint32_t n = d ? tc / d : 1, c = pl->cycle + n;
        tc -= n * d;
        pl->cycle = (uint16_t)(c > 0xFFFFu ? 0xFFFFu : c);
        if ((pl->repeat && c >= pl->repeat) || d == 0)   /* (F6) */
            return 1;
    }
    pl->clock_ms = tc;
    return 0;
}

void ws_player_frame(ws_player_t *pl, const ws_store_t *s, uint32_t frame, uint16_t out[WS_SERVO_COUNT])
{
    if (pl->state != WS_STATE_PLAYING) {
        copy(out, pl->hold);
        return;
    }
    if ((int32_t)(frame - pl->clock_frame) < 0) {   /* before t = 0 */
        copy(out, pl->start);
        return;
    }
    if (run_clock(pl, frame)) {   /* past the end of the last cycle: hold the last keyframe */
        pl->k = pl->slot.n - 1;
        keyframe(pl, s, pl->k, out);
        ws_player_stop(pl, out);
        return;
    }
    uint32_t tc = pl->clock_ms;
    if (tc <= pl->t0) {   /* (F5) from the pose held at the cycle's start to keyframe 0 */
        const uint16_t *from = pl->start;
        if (pl->cycle) {   /* a repeat starts from the last keyframe */
            keyframe(pl, s, pl->slot.n - 1, pl->p0);
            from = pl->p0;
        }
        pl->k = 0;
        keyframe(pl, s, 0, out);
        if (pl->t0)
            for (uint8_t i = 0; i < WS_SERVO_COUNT; i++)
                out[i] = ws_lerp(from[i], out[i], tc, pl->t0);
        return;
    }
    if (pl->k == 0 || tc < pl->tk0)
        seek_start(pl, s);
    while (tc > pl->tk1 && pl->k + 1 < pl->slot.n) {   /* advance to the segment holding tc */
        uint16_t dt;
        pl->k++;
        copy(pl->p0, pl->p1);
        pl->tk0 = pl->tk1;
        ws_store_get(s, &pl->slot, pl->k, &dt, pl->p1);
        pl->tk1 += dt;
    }
    for (uint8_t i = 0; i < WS_SERVO_COUNT; i++)   /* (F4) */
        out[i] = ws_lerp(pl->p0[i], pl->p1[i], tc - pl->tk0, pl->tk1 - pl->tk0);
}
