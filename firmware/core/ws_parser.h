/* Frame parser: bytes in, complete CRC-checked frames out. Portable (AVR and host). */
#ifndef WS_PARSER_H
#define WS_PARSER_H
#include <stdint.h>
#include "ws_protocol.h"

enum { WS_PARSE_NONE = 0, WS_PARSE_FRAME, WS_PARSE_BAD_CRC, WS_PARSE_TOO_LONG };

typedef struct {
    uint8_t state;
    uint8_t version, type, tag, len, idx;
    uint16_t crc, rx_crc;
    uint32_t last_ms;
    /* counters (saturating) */
    uint16_t frames, crc_errors, too_long, timeouts, garbage;
    uint8_t payload[WS_MAX_PAYLOAD];
} ws_parser_t;

void ws_parser_init(ws_parser_t *p);
/* Feed one byte received at now_ms; returns WS_PARSE_FRAME when p->type/tag/len/payload hold a
 * frame with a good CRC (any version: the caller NAKs a wrong one). */
uint8_t ws_parser_feed(ws_parser_t *p, uint8_t byte, uint32_t now_ms);
#endif
