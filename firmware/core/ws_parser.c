#include "ws_parser.h"
#include "ws_crc.h"

enum { S_SYNC0, S_SYNC1, S_VER, S_TYPE, S_TAG, S_LEN, S_PAYLOAD, S_CRC0, S_CRC1 };

static void inc(uint16_t *c)
{
    if (*c != 0xFFFFu)
        (*c)++;
}

void ws_parser_init(ws_parser_t *p)
{
    uint8_t *b = (uint8_t *)p;
    for (uint16_t i = 0; i < sizeof(*p); i++)
        b[i] = 0;
    p->state = S_SYNC0;
}

uint8_t ws_parser_feed(ws_parser_t *p, uint8_t byte, uint32_t now_ms)
{
    if (p->state != S_SYNC0 && (uint32_t)(now_ms - p->last_ms) > WS_RX_TIMEOUT_MS) {
        inc(&p->timeouts);   /* the rest of that frame never came: drop it, hunt for sync */
        p->state = S_SYNC0;
    }
    p->last_ms = now_ms;
    switch (p->state) {
    case S_SYNC0:
        if (byte == WS_SYNC0)
            p->state = S_SYNC1;
        else
            inc(&p->garbage);
        break;
    case S_SYNC1:
        if (byte == WS_SYNC1)
            p->state = S_VER;
        else if (byte != WS_SYNC0) {
            inc(&p->garbage);
            p->state = S_SYNC0;
        } else
            inc(&p->garbage);
        break;
    case S_VER:
        p->version = byte;
        p->crc = ws_crc16_update(WS_CRC_INIT, byte);
        p->state = S_TYPE;
        break;
    case S_TYPE:
        p->type = byte;
        p->crc = ws_crc16_update(p->crc, byte);
        p->state = S_TAG;
        break;
    case S_TAG:
        p->tag = byte;
        p->crc = ws_crc16_update(p->crc, byte);
        p->state = S_LEN;
        break;
    case S_LEN:
        if (byte > WS_MAX_PAYLOAD) {
            inc(&p->too_long);
            p->state = S_SYNC0;
            return WS_PARSE_TOO_LONG;
        }
        p->len = byte;
        p->idx = 0;
        p->crc = ws_crc16_update(p->crc, byte);
        p->state = byte ? S_PAYLOAD : S_CRC0;
        break;
    case S_PAYLOAD:
        p->payload[p->idx++] = byte;
        p->crc = ws_crc16_update(p->crc, byte);
        if (p->idx == p->len)
            p->state = S_CRC0;
        break;
    case S_CRC0:
        p->rx_crc = byte;
        p->state = S_CRC1;
        break;
    default: /* S_CRC1 */
        p->rx_crc |= (uint16_t)byte << 8;
        p->state = S_SYNC0;
        if (p->rx_crc != p->crc) {
            inc(&p->crc_errors);
            return WS_PARSE_BAD_CRC;
        }
        inc(&p->frames);
        return WS_PARSE_FRAME;
    }
    return WS_PARSE_NONE;
}
