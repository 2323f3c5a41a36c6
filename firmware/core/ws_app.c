#include "ws_app.h"
#include "ws_crc.h"
#include "ws_hal.h"

const uint16_t ws_home_pulse[WS_SERVO_COUNT] = WS_HOME_PULSE_INIT;

#define EE_MAGIC0 0x57   /* 'W' */
#define EE_MAGIC1 0x53   /* 'S' */
#define EE_FORMAT 1
#define EE_AUTOPLAY 0x01
#define SAVE_AUTOPLAY 0x01
#define SAVE_ERASE 0x02

static uint16_t rd16(const uint8_t *p) { return (uint16_t)(p[0] | ((uint16_t)p[1] << 8)); }
static void wr16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }
static void wr32(uint8_t *p, uint32_t v) { wr16(p, (uint16_t)v); wr16(p + 2, (uint16_t)(v >> 16)); }

static void send_frame(uint8_t type, uint8_t tag, const uint8_t *payload, uint8_t len)
{
    uint8_t h[WS_HEADER_LEN] = {WS_SYNC0, WS_SYNC1, WS_PROTOCOL_VERSION, type, tag, len};
    uint16_t crc = ws_crc16(WS_CRC_INIT, h + 2, WS_HEADER_LEN - 2);
    crc = ws_crc16(crc, payload, len);
    uint8_t c[WS_CRC_LEN] = {(uint8_t)crc, (uint8_t)(crc >> 8)};
    ws_hal_send(h, WS_HEADER_LEN);
    ws_hal_send(payload, len);
    ws_hal_send(c, WS_CRC_LEN);
}

/* Replies are built in the parser's payload buffer: the request in it has been read by then, and
 * the stack (what the 2 KB SRAM leaves beside the keyframe arena) stays small. */
static uint8_t *reply_buf(ws_app_t *a) { return a->parser.payload; }

static void nak(ws_app_t *a, uint8_t req, uint8_t err, uint16_t detail, uint8_t extra)
{
    uint8_t *p = reply_buf(a);
    p[0] = req;
    p[1] = err;
    wr16(p + 2, detail);
    p[4] = extra;
    a->last_error = err;
    if (a->naks != 0xFFFFu)
        a->naks++;
    send_frame(WS_MSG_NAK, a->parser.tag, p, WS_NAK_LEN);
}

static void ack(ws_app_t *a, const uint8_t *p, uint8_t len)
{
    send_frame(WS_MSG_ACK, a->parser.tag, p, len);
}

/* EEPROM: magic 'WS', format, flags, id u16, n u16, repeat u16, crc u16 (over bytes 0-9 and the
 * keyframes), 4 reserved, then n packed keyframes. */
static uint16_t ee_crc(const uint8_t *hdr, const uint8_t *data, uint16_t len)
{
    return ws_crc16(ws_crc16(WS_CRC_INIT, hdr, 10), data, len);
}

static void boot_from_eeprom(ws_app_t *a)
{
    uint8_t h[WS_EEPROM_HEADER];
    ws_hal_eeprom_read(0, h, WS_EEPROM_HEADER);
    uint16_t n = rd16(h + 6);
    if (h[0] != EE_MAGIC0 || h[1] != EE_MAGIC1 || h[2] != EE_FORMAT || n == 0 || n > WS_CAPACITY)
        return;
    ws_hal_eeprom_read(WS_EEPROM_HEADER, a->store.arena, n * WS_KF_BYTES);
    if (ee_crc(h, a->store.arena, n * WS_KF_BYTES) != rd16(h + 10))
        return;
    ws_slot_t *s = &a->store.active;
    s->id = rd16(h + 4);
    s->n = n;
    s->base = 0;
    s->valid = 1;
    a->flags |= WS_FLAG_EEPROM | WS_FLAG_BOOTED_EEPROM;
    if (h[3] & EE_AUTOPLAY) {
        a->flags |= WS_FLAG_AUTOPLAY;
        ws_player_play(&a->player, &a->store, s, rd16(h + 8), a->computed_for + 1, a->pulses);
    }
}

void ws_app_init(ws_app_t *a)
{
    ws_parser_init(&a->parser);
    ws_store_init(&a->store);
    ws_player_init(&a->player, ws_home_pulse);
    a->computed_for = 0;
    for (uint8_t i = 0; i < WS_SERVO_COUNT; i++)
        a->pulses[i] = ws_home_pulse[i];
    a->naks = a->late_frames = 0;
    a->last_error = WS_ERR_NONE;
    a->flags = 0;
    boot_from_eeprom(a);
}

static void on_info(ws_app_t *a)
{
    uint8_t *p = reply_buf(a);
    p[0] = WS_FW_VERSION_MAJOR;
    p[1] = WS_FW_VERSION_MINOR;
    p[2] = WS_PROTOCOL_VERSION;
    p[3] = WS_SERVO_COUNT;
    wr16(p + 4, WS_CAPACITY);
    wr16(p + 6, WS_ARENA_KEYFRAMES);
    wr16(p + 8, WS_EEPROM_CAPACITY);
    p[10] = WS_MAX_CHUNK;
    p[11] = WS_RX_TIMEOUT_MS;
    wr16(p + 12, WS_FRAME_PERIOD_US);
    for (uint8_t i = 0; i < WS_SERVO_COUNT; i++) {
        wr16(p + 14 + 2 * i, ws_pulse_min[i]);
        wr16(p + 22 + 2 * i, ws_pulse_max[i]);
    }
    send_frame(WS_MSG_INFO, a->parser.tag, p, WS_INFO_LEN);
}

static uint8_t status_flags(const ws_app_t *a)
{
    uint8_t f = a->flags;
    if (a->store.active.valid)
        f |= WS_FLAG_SEQUENCE;
    if (a->store.staging.valid)
        f |= WS_FLAG_STAGING;
    return f;
}

static void on_status(ws_app_t *a)
{
    const ws_player_t *pl = &a->player;
    const ws_parser_t *ps = &a->parser;
    uint8_t *p = reply_buf(a);
    uint32_t dropped = (uint32_t)ps->too_long + ps->timeouts;
    p[0] = pl->state;
    p[1] = status_flags(a);
    p[2] = a->last_error;
    uint16_t late = ws_hal_late_edges();
    p[3] = late > 0xFF ? 0xFF : (uint8_t)late;
    wr16(p + 4, a->store.active.valid ? a->store.active.id : 0);
    wr16(p + 6, a->store.active.valid ? a->store.active.n : 0);
    wr16(p + 8, pl->slot.id);
    wr16(p + 10, pl->k);
    wr16(p + 12, pl->cycle);
    wr32(p + 14, pl->t_ms);
    wr32(p + 18, a->computed_for);
    for (uint8_t i = 0; i < WS_SERVO_COUNT; i++)
        wr16(p + 22 + 2 * i, a->pulses[i]);
    wr16(p + 30, ps->frames);
    wr16(p + 32, ps->crc_errors);
    wr16(p + 34, dropped > 0xFFFFu ? 0xFFFFu : (uint16_t)dropped);
    wr16(p + 36, ps->garbage);
    wr16(p + 38, a->naks);
    wr16(p + 40, a->late_frames);
    wr16(p + 42, a->store.staging.valid ? a->store.staging.n : 0);
    wr16(p + 44, ws_hal_stack_free());
    wr16(p + 46, ws_hal_rx_overruns());
    send_frame(WS_MSG_STATUS_REPLY, ps->tag, p, WS_STATUS_LEN);
}

static const ws_slot_t *busy_slot(const ws_app_t *a)
{
    return a->player.state == WS_STATE_PLAYING ? &a->player.slot : 0;   /* 0: none */
}

static void on_upload(ws_app_t *a, const uint8_t *pl, uint8_t len)
{
    uint16_t detail;
    uint8_t extra, committed;
    uint8_t err = ws_store_upload(&a->store, pl, len, busy_slot(a), &detail, &extra, &committed);
    if (err) {
        nak(a, WS_MSG_UPLOAD, err, detail, extra);
        return;
    }
    uint16_t id = rd16(pl);
    uint8_t *p = reply_buf(a);   /* = pl: read before written */
    p[0] = WS_MSG_UPLOAD;
    wr16(p + 1, id);
    wr16(p + 3, detail);
    p[5] = committed;
    ack(a, p, 6);
}

static void on_play(ws_app_t *a, const uint8_t *pl)
{
    uint16_t id = rd16(pl), repeat = rd16(pl + 2);
    const ws_slot_t *s = &a->store.active;
    if (!s->valid) {
        nak(a, WS_MSG_PLAY, WS_ERR_NO_SEQUENCE, id, 0);
        return;
    }
    if (s->id != id) {
        nak(a, WS_MSG_PLAY, WS_ERR_UNKNOWN_SEQUENCE, s->id, 0);
        return;
    }
    /* t = 0 is the frame after the last one computed; the pose held is that frame's. */
    uint32_t start = a->computed_for + 1;
    uint32_t d = ws_player_play(&a->player, &a->store, s, repeat, start, a->pulses);
    uint8_t *p = reply_buf(a);
    p[0] = WS_MSG_PLAY;
    wr32(p + 1, start);
    wr32(p + 5, d);
    ack(a, p, 9);
}

static void on_stop(ws_app_t *a)
{
    if (a->player.state == WS_STATE_PLAYING)
        ws_player_stop(&a->player, a->pulses);
    uint8_t *p = reply_buf(a);
    p[0] = WS_MSG_STOP;
    wr32(p + 1, a->computed_for);
    ack(a, p, 5);
}

static void on_save(ws_app_t *a, const uint8_t *pl)
{
    uint8_t flags = pl[0];
    uint16_t repeat = rd16(pl + 1);
    /* header, its read-back and a read-back chunk in the (read) request buffer, not on the stack */
    uint8_t *h = reply_buf(a), *back = h + WS_EEPROM_HEADER, *chunk = back + WS_EEPROM_HEADER;
    typedef char fits[(3 * WS_EEPROM_HEADER <= WS_MAX_PAYLOAD) ? 1 : -1];
    (void)sizeof(fits);
    if (flags & ~(SAVE_AUTOPLAY | SAVE_ERASE)) {
        nak(a, WS_MSG_SAVE, WS_ERR_BAD_ARGUMENT, flags, 0);
        return;
    }
    if (a->player.state == WS_STATE_PLAYING) {  /* EEPROM writes would stall the frames */
        nak(a, WS_MSG_SAVE, WS_ERR_BUSY, 0, 0);
        return;
    }
    for (uint8_t i = 0; i < WS_EEPROM_HEADER; i++)
        h[i] = 0;
    if (flags & SAVE_ERASE) {
        ws_hal_eeprom_write(0, h, WS_EEPROM_HEADER);
        a->flags &= (uint8_t)~(WS_FLAG_EEPROM | WS_FLAG_AUTOPLAY);
        h[0] = WS_MSG_SAVE;
        wr16(h + 1, WS_EEPROM_HEADER);
        ack(a, h, 3);
        return;
    }
    const ws_slot_t *s = &a->store.active;
    if (!s->valid) {
        nak(a, WS_MSG_SAVE, WS_ERR_NO_SEQUENCE, 0, 0);
        return;
    }
    const uint8_t *data = &a->store.arena[s->base * WS_KF_BYTES];
    uint16_t len = s->n * WS_KF_BYTES;
    h[0] = EE_MAGIC0;
    h[1] = EE_MAGIC1;
    h[2] = EE_FORMAT;
    h[3] = (flags & SAVE_AUTOPLAY) ? EE_AUTOPLAY : 0;
    wr16(h + 4, s->id);
    wr16(h + 6, s->n);
    wr16(h + 8, repeat);
    wr16(h + 10, ee_crc(h, data, len));
    ws_hal_eeprom_write(WS_EEPROM_HEADER, data, len);
    ws_hal_eeprom_write(0, h, WS_EEPROM_HEADER);
    /* Read back: a failed write is reported, not assumed. */
    ws_hal_eeprom_read(0, back, WS_EEPROM_HEADER);
    uint16_t crc = ws_crc16(WS_CRC_INIT, back, 10);
    for (uint16_t i = 0; i < len; i += WS_EEPROM_HEADER) {
        uint16_t m = (uint16_t)(len - i < WS_EEPROM_HEADER ? len - i : WS_EEPROM_HEADER);
        ws_hal_eeprom_read(WS_EEPROM_HEADER + i, chunk, m);
        crc = ws_crc16(crc, chunk, m);
    }
    if (crc != rd16(back + 10) || crc != rd16(h + 10)) {
        nak(a, WS_MSG_SAVE, WS_ERR_EEPROM, 0, 0);
        return;
    }
    a->flags |= WS_FLAG_EEPROM;
    if (flags & SAVE_AUTOPLAY)
        a->flags |= WS_FLAG_AUTOPLAY;
    else
        a->flags &= (uint8_t)~WS_FLAG_AUTOPLAY;
    h[0] = WS_MSG_SAVE;
    wr16(h + 1, (uint16_t)(len + WS_EEPROM_HEADER));
    ack(a, h, 3);
}

static void dispatch(ws_app_t *a)
{
    ws_parser_t *ps = &a->parser;
    if (ps->version != WS_PROTOCOL_VERSION) {
        nak(a, ps->type, WS_ERR_BAD_VERSION, ps->version, WS_PROTOCOL_VERSION);
        return;
    }
    if (ps->type < WS_MSG_HELLO || ps->type > WS_MSG_SAVE) {
        nak(a, ps->type, WS_ERR_UNKNOWN_TYPE, ps->type, 0);
        return;
    }
    /* payload length by request type (UPLOAD: checked per chunk); a switch, not a table in RAM */
    uint8_t want = ps->type == WS_MSG_PLAY ? 4 : ps->type == WS_MSG_SAVE ? 3 : 0;
    if (ps->type != WS_MSG_UPLOAD && ps->len != want) {
        nak(a, ps->type, WS_ERR_BAD_LENGTH, ps->len, want);
        return;
    }
    switch (ps->type) {
    case WS_MSG_HELLO: on_info(a); break;
    case WS_MSG_UPLOAD: on_upload(a, ps->payload, ps->len); break;
    case WS_MSG_PLAY: on_play(a, ps->payload); break;
    case WS_MSG_STOP: on_stop(a); break;
    case WS_MSG_STATUS: on_status(a); break;
    default: on_save(a, ps->payload); break;
    }
}

void ws_app_rx(ws_app_t *a, uint8_t byte, uint32_t now_ms)
{
    if (ws_parser_feed(&a->parser, byte, now_ms) == WS_PARSE_FRAME)
        dispatch(a);
}

void ws_app_frame(ws_app_t *a, uint32_t frame, uint16_t out[WS_SERVO_COUNT])
{
    /* frames skipped while playing (while holding, e.g. during SAVE, nothing moves anyway) */
    if (frame > a->computed_for + 1 && a->player.state == WS_STATE_PLAYING && a->late_frames != 0xFFFFu)
        a->late_frames++;
    ws_player_frame(&a->player, &a->store, frame, out);
    for (uint8_t i = 0; i < WS_SERVO_COUNT; i++) {   /* whatever arrives, never past a limit */
        if (out[i] < ws_pulse_min[i])
            out[i] = ws_pulse_min[i];
        if (out[i] > ws_pulse_max[i])
            out[i] = ws_pulse_max[i];
        a->pulses[i] = out[i];
    }
    a->computed_for = frame;
}
