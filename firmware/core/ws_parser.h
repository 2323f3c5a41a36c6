/* Frame parser: bytes in, complete CRC-checked frames out. Portable (AVR and host).
 *
 * Every byte after a SYNC pair is kept in `body` (VER TYPE TAG LEN PAYLOAD CRC). A frame that fails
 * (bad CRC, LEN over the buffer, or bytes stopping for more than WS_RX_TIMEOUT_MS) is not thrown
 * away whole: its bytes after the SYNC pair are searched for the next SYNC pair and parsed again
 * from there, so a truncated frame never swallows the request sent right behind it. */
#ifndef WS_PARSER_H
#define WS_PARSER_H
#include <stdint.h>
#include "ws_protocol.h"

enum { WS_PARSE_NONE = 0, WS_PARSE_FRAME, WS_PARSE_BAD_CRC, WS_PARSE_TOO_LONG };

/* Offsets in body[]. */
#define WS_BODY_VER 0
#define WS_BODY_TYPE 1
#define WS_BODY_TAG 2
#define WS_BODY_LEN 3
#define WS_BODY_PAYLOAD 4
#define WS_BODY_MAX (WS_BODY_PAYLOAD + WS_MAX_PAYLOAD + WS_CRC_LEN)

typedef struct {
    uint8_t state;
    uint8_t n;                      /* body bytes of the frame being received */
    uint8_t replay, replay_end;     /* body[replay..replay_end): bytes of a failed frame to parse again */
    uint8_t late;                   /* ... the last of which came after a receive timeout */
    uint16_t crc;
    uint32_t last_ms;
    /* counters (saturating); dropped: LEN over the buffer, or truncated (timeout) */
    uint16_t frames, crc_errors, dropped, garbage;
    uint8_t body[WS_BODY_MAX];
} ws_parser_t;

void ws_parser_init(ws_parser_t *p);
/* Feed one byte received at now_ms; returns WS_PARSE_FRAME when body holds a frame with a good CRC
 * (any version: the caller NAKs a wrong one). Call ws_parser_replay() until it returns 0 afterwards. */
uint8_t ws_parser_feed(ws_parser_t *p, uint8_t byte, uint32_t now_ms);
/* Parse the next byte of a failed frame again: 0 when none is left, else 1 + the WS_PARSE_* result. */
uint8_t ws_parser_replay(ws_parser_t *p, uint32_t now_ms);
/* A frame whose bytes stopped more than WS_RX_TIMEOUT_MS ago is dropped (its bytes searched for the
 * next SYNC pair, then ws_parser_replay()); returns 1 if that happened. Call while no byte waits. */
uint8_t ws_parser_expire(ws_parser_t *p, uint32_t now_ms);

static inline uint8_t ws_parser_type(const ws_parser_t *p) { return p->body[WS_BODY_TYPE]; }
static inline uint8_t ws_parser_tag(const ws_parser_t *p) { return p->body[WS_BODY_TAG]; }
static inline uint8_t ws_parser_len(const ws_parser_t *p) { return p->body[WS_BODY_LEN]; }
static inline uint8_t ws_parser_version(const ws_parser_t *p) { return p->body[WS_BODY_VER]; }
static inline uint8_t *ws_parser_payload(ws_parser_t *p) { return p->body + WS_BODY_PAYLOAD; }
#endif
