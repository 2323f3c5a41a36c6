/* Playback: the pulses of each 20 ms servo frame by linear interpolation, with the semantics of
 * KeyframeSequence.sample: from the pose held at start to keyframe 0 over [0, t0], then keyframe
 * to keyframe, holding the last. The arithmetic, equation by equation: docs/frames.md
 * (watschel_core/frames.py is its Python copy, tested bit for bit against this code).
 * Portable (AVR and host). */
#ifndef WS_PLAYER_H
#define WS_PLAYER_H
#include <stdint.h>
#include "ws_store.h"

#define WS_FRAME_MS (WS_FRAME_PERIOD_US / 1000)

typedef struct {
    uint8_t state;
    ws_slot_t slot;                   /* the keyframes being played (the store never overwrites them) */
    uint16_t repeat, cycle;           /* repeat 0: forever; cycle saturates at 65535 */
    uint32_t start_frame, duration_ms;
    uint32_t clock_frame, clock_ms;   /* the playback clock: frame clock_frame is at clock_ms within `cycle`;
                                         STATUS time = 20 ms x (clock_frame - start_frame) (wraps at 2^32 ms) */
    uint16_t start[WS_SERVO_COUNT];   /* pose held when PLAY came */
    uint16_t hold[WS_SERVO_COUNT];    /* pose held while not playing */
    uint16_t k;                       /* cursor: segment (keyframe k-1, keyframe k] */
    uint32_t tk0, tk1;                /* times of keyframes k-1 and k (ms, within the cycle) */
    uint16_t p0[WS_SERVO_COUNT], p1[WS_SERVO_COUNT];   /* their pulses (p0: scratch while k = 0) */
    uint16_t t0;                      /* time of keyframe 0 (ms) */
    int8_t adj_ms;                    /* gyro-adaptive clock (ws_adapt.c): added once to the next frame's
                                         advance, in [-WS_FRAME_MS, 0]; 0 = the open loop (A6) */
} ws_player_t;

void ws_player_init(ws_player_t *pl, const uint16_t home[WS_SERVO_COUNT]);
/* Start playing slot from frame start_frame on, from pose `from`; returns duration (ms). */
uint32_t ws_player_play(ws_player_t *pl, const ws_store_t *s, const ws_slot_t *slot, uint16_t repeat,
                        uint32_t start_frame, const uint16_t from[WS_SERVO_COUNT]);
void ws_player_stop(ws_player_t *pl, const uint16_t pose[WS_SERVO_COUNT]);
/* Pulses (µs, unclamped) of servo frame `frame`. While playing, frames must not go backwards, and two
 * computed frames at most 2^31 ms apart (the chip computes every one); the clock never wraps. */
void ws_player_frame(ws_player_t *pl, const ws_store_t *s, uint32_t frame, uint16_t out[WS_SERVO_COUNT]);
/* a + (b - a) * num / den to the nearest integer, exact halves up (to the larger pulse); b once
 * num >= den. 0 < den <= 65535. */
uint16_t ws_lerp(uint16_t a, uint16_t b, uint32_t num, uint32_t den);
#endif
