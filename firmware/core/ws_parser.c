#include "ws_parser.h"
#include "ws_crc.h"

enum { S_SYNC0, S_SYNC1, S_BODY };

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

static void start_body(ws_parser_t *p)
{
    p->state = S_BODY;
    p->n = 0;
    p->crc = WS_CRC_INIT;
}

/* A frame failed: its bytes after the SYNC pair (body[0..n)), and those still waiting to be parsed
 * again behind them, are searched for the next SYNC pair; parsing restarts right after it. The bytes
 * are moved down only (n <= replay: the frame being rebuilt trails the bytes it is rebuilt from).
 * With `late`, the last byte of that run came after a receive timeout: no SYNC pair, and no frame,
 * spans the gap before it, and it is kept whatever is found before it. */
static void resync(ws_parser_t *p)
{
    uint8_t m = p->n;
    for (uint8_t i = p->replay; i < p->replay_end; i++)
        p->body[m++] = p->body[i];
    p->replay = p->replay_end = 0;
    p->state = S_SYNC0;
    uint8_t early = (uint8_t)(m - p->late);
    for (uint8_t i = 0; i + 1 < early; i++) {
        if (p->body[i] == WS_SYNC0 && p->body[i + 1] == WS_SYNC1) {
            start_body(p);
            if (i + 2 < m) {
                p->replay = (uint8_t)(i + 2);
                p->replay_end = m;
            }
            return;
        }
    }
    if (p->late) {
        p->body[0] = p->body[m - 1];
        p->replay_end = 1;
    } else if (m && p->body[m - 1] == WS_SYNC0) {
        p->state = S_SYNC1;
    }
}

static uint8_t take(ws_parser_t *p, uint8_t byte)
{
    if (p->state == S_SYNC0) {
        if (byte == WS_SYNC0)
            p->state = S_SYNC1;
        else
            inc(&p->garbage);
        return WS_PARSE_NONE;
    }
    if (p->state == S_SYNC1) {
        if (byte == WS_SYNC1) {
            start_body(p);
        } else {
            inc(&p->garbage);
            if (byte != WS_SYNC0)
                p->state = S_SYNC0;
        }
        return WS_PARSE_NONE;
    }
    p->body[p->n++] = byte;
    if (p->n <= WS_BODY_PAYLOAD) {   /* VER TYPE TAG LEN */
        p->crc = ws_crc16_update(p->crc, byte);
        if (p->n == WS_BODY_PAYLOAD && byte > WS_MAX_PAYLOAD) {
            inc(&p->dropped);
            resync(p);
            return WS_PARSE_TOO_LONG;
        }
        return WS_PARSE_NONE;
    }
    uint8_t end = (uint8_t)(WS_BODY_PAYLOAD + p->body[WS_BODY_LEN]);
    if (p->n <= end) {
        p->crc = ws_crc16_update(p->crc, byte);
        return WS_PARSE_NONE;
    }
    if (p->n < end + WS_CRC_LEN)
        return WS_PARSE_NONE;
    p->state = S_SYNC0;
    if ((uint16_t)(p->body[end] | ((uint16_t)p->body[end + 1] << 8)) != p->crc) {
        inc(&p->crc_errors);   /* its TAG cannot be trusted: no reply */
        resync(p);
        return WS_PARSE_BAD_CRC;
    }
    inc(&p->frames);
    return WS_PARSE_FRAME;
}

static uint8_t replaying(const ws_parser_t *p) { return p->replay < p->replay_end; }

/* Queue a byte behind those being parsed again (order kept; the run never outgrows the body). */
static void queue(ws_parser_t *p, uint8_t byte)
{
    if (p->replay_end < WS_BODY_MAX)
        p->body[p->replay_end++] = byte;
    else
        inc(&p->garbage);
}

/* Bytes before the late one still to be parsed again. */
static uint8_t early_left(const ws_parser_t *p)
{
    return replaying(p) && (uint8_t)(p->replay_end - p->replay) > p->late;
}

/* The bytes stopped for longer than the receive timeout: the partial frame is dropped and searched
 * for the next SYNC pair; one found at its very end starts a frame that timed out as well. A SYNC0
 * waiting for its SYNC1 is garbage, whatever comes next. */
static void timeout(ws_parser_t *p)
{
    while (p->state == S_BODY && !early_left(p)) {
        inc(&p->dropped);
        resync(p);
    }
    if (p->state == S_SYNC1) {
        inc(&p->garbage);
        p->state = S_SYNC0;
    }
}

static uint8_t stale(const ws_parser_t *p, uint32_t now_ms)
{
    return p->state != S_SYNC0 && (uint32_t)(now_ms - p->last_ms) > WS_RX_TIMEOUT_MS;
}

uint8_t ws_parser_feed(ws_parser_t *p, uint8_t byte, uint32_t now_ms)
{
    if (!replaying(p) && stale(p, now_ms)) {
        timeout(p);
        p->late = replaying(p);   /* the byte queued behind the run came after the timeout */
    }
    if (replaying(p)) {
        queue(p, byte);   /* ws_parser_replay() takes it in turn */
        return WS_PARSE_NONE;
    }
    p->last_ms = now_ms;
    return take(p, byte);
}

/* Replayed bytes keep the time of the last byte received (all came at or before it); the late byte
 * brings its own. */
uint8_t ws_parser_replay(ws_parser_t *p, uint32_t now_ms)
{
    if (!replaying(p))
        return 0;
    if (p->late && p->replay + 1 == p->replay_end) {
        if (p->state != S_SYNC0) {   /* the frame replayed so far had stopped before the late byte */
            timeout(p);
            return 1 + WS_PARSE_NONE;
        }
        p->late = 0;
        p->last_ms = now_ms;
    }
    uint8_t b = p->body[p->replay++];
    if (p->replay == p->replay_end)
        p->replay = p->replay_end = 0;
    return (uint8_t)(1 + take(p, b));
}

uint8_t ws_parser_expire(ws_parser_t *p, uint32_t now_ms)
{
    if (replaying(p) || !stale(p, now_ms))
        return 0;
    timeout(p);
    return 1;
}
