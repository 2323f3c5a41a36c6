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
    uint16_t naks, late_frames, tx_dropped;
    uint16_t tx_crc;                       /* CRC of the reply being queued */
    uint8_t last_error, flags;
    uint8_t moving;                        /* the frame last computed was one of a playback */
    uint16_t cal_until;                    /* calibration mode: the frame (low 16 bits) it times out at */
    uint16_t cal_pulse;                    /* ... the raw pulse of the servo being jogged */
    uint8_t cal_servo;                     /* ... that servo (WS_SERVO_COUNT: none yet) */
} ws_app_t;

/* The compiled default calibration (gen/ws_config.h); the EEPROM's replaces it when valid. */
extern const WS_FLASH uint16_t ws_home_pulse[WS_SERVO_COUNT];

/* The calibration in the EEPROM (else the compiled default), the home pose for frame 0, then the
 * sequence saved in EEPROM (playing it if its autoplay flag is set). */
void ws_app_init(ws_app_t *a);
/* One received byte (and every request it completes); never waits for the transmitter: a reply
 * that does not fit is dropped and counted (STATUS tx_dropped). */
void ws_app_rx(ws_app_t *a, uint8_t byte, uint32_t now_ms);
/* While no byte waits: a partial frame stalled for more than WS_RX_TIMEOUT_MS is dropped and the
 * requests inside it are read (returns 1 if there was one). */
uint8_t ws_app_poll(ws_app_t *a, uint32_t now_ms);
/* Pulses for servo frame `frame` (> computed_for), clamped to the limits. Frames skipped since the
 * last one computed are counted late (while playing). */
void ws_app_frame(ws_app_t *a, uint32_t frame, uint16_t out[WS_SERVO_COUNT]);
/* The frame just computed could not be armed in time (it had started): counted late. */
void ws_app_frame_missed(ws_app_t *a);
#endif
