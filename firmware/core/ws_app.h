/* The firmware's behaviour without the hardware: requests in, replies out, pulses per frame. */
#ifndef WS_APP_H
#define WS_APP_H
#include <stdint.h>
#include "ws_parser.h"
#include "ws_player.h"
#include "ws_store.h"

typedef struct {
    ws_parser_t parser;
    ws_store_t store;
    ws_player_t player;
    uint32_t computed_for;                 /* last frame whose pulses were computed */
    uint16_t pulses[WS_SERVO_COUNT];       /* ... and those pulses (clamped) */
    uint16_t naks, late_frames;
    uint8_t last_error, flags;
} ws_app_t;

extern const uint16_t ws_home_pulse[WS_SERVO_COUNT];

/* Home pose for frame 0, then the sequence saved in EEPROM (playing it if its autoplay flag is set). */
void ws_app_init(ws_app_t *a);
void ws_app_rx(ws_app_t *a, uint8_t byte, uint32_t now_ms);
/* Pulses for servo frame `frame` (> computed_for), clamped to the limits. */
void ws_app_frame(ws_app_t *a, uint32_t frame, uint16_t out[WS_SERVO_COUNT]);
#endif
