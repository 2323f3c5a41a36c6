#include "ws_app.h"
#include "ws_crc.h"
#include "ws_hal.h"

const WS_FLASH uint16_t ws_home_pulse[WS_SERVO_COUNT] = WS_HOME_PULSE_INIT;
static const WS_FLASH uint16_t cal_default_pulse_a[WS_SERVO_COUNT] = WS_CAL_PULSE_A_INIT;
static const WS_FLASH uint16_t cal_default_pulse_b[WS_SERVO_COUNT] = WS_CAL_PULSE_B_INIT;
static const WS_FLASH int32_t cal_default_angle_a[WS_SERVO_COUNT] = WS_CAL_ANGLE_A_INIT;
static const WS_FLASH int32_t cal_default_angle_b[WS_SERVO_COUNT] = WS_CAL_ANGLE_B_INIT;

#define EE_MAGIC0 0x57   /* 'W' */
#define EE_MAGIC1 0x53   /* 'S' */
#define EE_FORMAT 2      /* 2: header bytes 12-13 hold the limits tag the keyframes were packed with */
#define CAL_MAGIC1 0x43  /* 'C': the calibration record, 'W' 'C' */
#define CAL_FORMAT 1
#define CAL_TIMEOUT_FRAMES ((uint32_t)WS_CAL_TIMEOUT_MS / WS_FRAME_MS)
#define EE_AUTOPLAY 0x01
#define EE_CRC_SPAN 10   /* the header CRC covers header bytes 0-9, then the keyframes */

static uint16_t rd16(const uint8_t *p) { return (uint16_t)(p[0] | ((uint16_t)p[1] << 8)); }
static void wr16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }
static int32_t rd32s(const uint8_t *p) { return (int32_t)(rd16(p) | ((uint32_t)rd16(p + 2) << 16)); }

static void inc(uint16_t *c)
{
    if (*c != 0xFFFFu)
        (*c)++;
}

/* Replies go straight into the transmit buffer, their CRC computed on the way, and only when the
 * whole frame fits: a reply is never waited for (the servo frames come first); one that does not
 * fit is dropped and counted, and the host resends after its timeout. */
static void put8(ws_app_t *a, uint8_t v)
{
    a->tx_crc = ws_crc16_update(a->tx_crc, v);
    ws_hal_tx_put(v);
}

static void put16(ws_app_t *a, uint16_t v)
{
    put8(a, (uint8_t)v);
    put8(a, (uint8_t)(v >> 8));
}

static void put32(ws_app_t *a, uint32_t v)
{
    put16(a, (uint16_t)v);
    put16(a, (uint16_t)(v >> 16));
}

static uint8_t reply(ws_app_t *a, uint8_t type, uint8_t len)
{
    if (ws_hal_tx_free() < WS_FRAME_OVERHEAD + len) {
        inc(&a->tx_dropped);
        return 0;
    }
    ws_hal_tx_put(WS_SYNC0);
    ws_hal_tx_put(WS_SYNC1);
    a->tx_crc = WS_CRC_INIT;
    put8(a, WS_PROTOCOL_VERSION);
    put8(a, type);
    put8(a, ws_parser_tag(&a->parser));
    put8(a, len);
    return 1;
}

static void reply_end(ws_app_t *a)
{
    uint16_t crc = a->tx_crc;
    ws_hal_tx_put((uint8_t)crc);
    ws_hal_tx_put((uint8_t)(crc >> 8));
}

static void nak(ws_app_t *a, uint8_t req, uint8_t err, uint16_t detail, uint8_t extra)
{
    a->last_error = err;
    inc(&a->naks);
    if (!reply(a, WS_MSG_NAK, WS_NAK_LEN))
        return;
    put8(a, req);
    put8(a, err);
    put16(a, detail);
    put8(a, extra);
    reply_end(a);
}

/* ---- calibration (docs/protocol.md, Calibration) ---- */

/* One servo's part of a calibration record: 0 if the firmware takes it, else the WS_CALF_* field. */
static uint8_t cal_check(const uint8_t *r)
{
    uint16_t lo = rd16(r), hi = rd16(r + 2), home = rd16(r + 4), pa = rd16(r + 6), pb = rd16(r + 8);
    int32_t aa = rd32s(r + 10), ab = rd32s(r + 14);
    if (lo < WS_CAL_PULSE_LOW)
        return WS_CALF_PULSE_MIN;
    if (hi > WS_CAL_PULSE_HIGH || hi <= lo)
        return WS_CALF_PULSE_MAX;
    if (hi - lo > WS_CAL_RANGE_MAX)
        return WS_CALF_RANGE;
    if (home < lo || home > hi)
        return WS_CALF_HOME;
    if (pa < WS_CAL_PULSE_LOW || pa > WS_CAL_PULSE_HIGH)
        return WS_CALF_PULSE_A;
    if (pb < WS_CAL_PULSE_LOW || pb > WS_CAL_PULSE_HIGH)
        return WS_CALF_PULSE_B;
    if (aa < -WS_CAL_ANGLE_MAX || aa > WS_CAL_ANGLE_MAX || ab < -WS_CAL_ANGLE_MAX || ab > WS_CAL_ANGLE_MAX)
        return WS_CALF_ANGLE;
    if (pa == pb || aa == ab)
        return WS_CALF_POINTS;
    return 0;
}

/* CRC-16 of the limits in force: keyframes are packed as offsets from pulse_min, so a saved sequence
 * is only read back under the limits it was packed with. */
static uint16_t limits_tag(void)
{
    uint16_t crc = WS_CRC_INIT;
    for (uint8_t i = 0; i < WS_SERVO_COUNT; i++) {
        crc = ws_crc16_update(ws_crc16_update(crc, (uint8_t)ws_pulse_min[i]), (uint8_t)(ws_pulse_min[i] >> 8));
        crc = ws_crc16_update(ws_crc16_update(crc, (uint8_t)ws_pulse_max[i]), (uint8_t)(ws_pulse_max[i] >> 8));
    }
    return crc;
}

static void cal_defaults(uint16_t home[WS_SERVO_COUNT])
{
    for (uint8_t i = 0; i < WS_SERVO_COUNT; i++) {
        ws_pulse_min[i] = ws_default_pulse_min[i];
        ws_pulse_max[i] = ws_default_pulse_max[i];
        if (home)
            home[i] = ws_home_pulse[i];
    }
}

/* At boot: the EEPROM's calibration record if it is there, intact and valid (flag CAL_EEPROM), else
 * the compiled default (flag CAL_CORRUPT if a record is there but fails its CRC or checks). */
static void boot_calibration(ws_app_t *a, uint16_t home[WS_SERVO_COUNT])
{
    uint8_t r[WS_CAL_SERVO_LEN];
    cal_defaults(home);
    ws_hal_eeprom_read(WS_CAL_ADDR, r, 4);
    if (r[0] != EE_MAGIC0 || r[1] != CAL_MAGIC1)
        return;   /* none stored */
    uint8_t ok = r[2] == CAL_FORMAT;
    uint16_t crc = ws_crc16(WS_CRC_INIT, r, 4);
    for (uint8_t s = 0; s < WS_SERVO_COUNT; s++) {
        ws_hal_eeprom_read(WS_CAL_ADDR + 4 + s * WS_CAL_SERVO_LEN, r, WS_CAL_SERVO_LEN);
        crc = ws_crc16(crc, r, WS_CAL_SERVO_LEN);
        if (cal_check(r))
            ok = 0;
    }
    ws_hal_eeprom_read(WS_CAL_ADDR + 4 + WS_CAL_RECORD_LEN, r, 2);
    if (!ok || crc != rd16(r)) {
        a->flags |= WS_FLAG_CAL_CORRUPT;
        return;
    }
    for (uint8_t s = 0; s < WS_SERVO_COUNT; s++) {
        ws_hal_eeprom_read(WS_CAL_ADDR + 4 + s * WS_CAL_SERVO_LEN, r, 6);
        ws_pulse_min[s] = rd16(r);
        ws_pulse_max[s] = rd16(r + 2);
        home[s] = rd16(r + 4);
    }
    a->flags |= WS_FLAG_CAL_EEPROM;
}

static uint8_t cal_source(const ws_app_t *a)
{
    if (a->flags & WS_FLAG_CAL_EEPROM)
        return WS_CAL_EEPROM;
    return (a->flags & WS_FLAG_CAL_CORRUPT) ? WS_CAL_DEFAULT_CORRUPT : WS_CAL_DEFAULT;
}

/* EEPROM: magic 'WS', format, flags, id u16, n u16, repeat u16, crc u16 (over bytes 0-9 and the
 * keyframes), limits tag u16, 2 reserved, then n packed keyframes. */
static uint16_t ee_crc(const uint8_t *hdr, const uint8_t *data, uint16_t len)
{
    return ws_crc16(ws_crc16(WS_CRC_INIT, hdr, EE_CRC_SPAN), data, len);
}

static void boot_from_eeprom(ws_app_t *a)
{
    uint8_t h[WS_EEPROM_HEADER];
    ws_hal_eeprom_read(0, h, WS_EEPROM_HEADER);
    uint16_t n = rd16(h + 6);
    if (h[0] != EE_MAGIC0 || h[1] != EE_MAGIC1 || h[2] != EE_FORMAT || n == 0 || n > WS_CAPACITY ||
        rd16(h + 12) != limits_tag())   /* (saved under other limits: its offsets mean other pulses) */
        return;
    ws_hal_eeprom_read(WS_EEPROM_HEADER, a->store.arena, n * WS_KF_BYTES);
    if (ee_crc(h, a->store.arena, n * WS_KF_BYTES) != rd16(h + 10))
        return;
    ws_slot_t *s = &a->store.active;
    s->id = rd16(h + 4);
    s->n = n;
    s->base = 0;
    s->valid = 1;
    a->store.active_crc = ws_store_wire_crc(&a->store, s);
    a->flags |= WS_FLAG_EEPROM | WS_FLAG_BOOTED_EEPROM;
    if (h[3] & EE_AUTOPLAY) {
        a->flags |= WS_FLAG_AUTOPLAY;
        ws_player_play(&a->player, &a->store, s, rd16(h + 8), a->computed_for + 1, a->pulses);
    }
}

void ws_app_init(ws_app_t *a)
{
    uint16_t home[WS_SERVO_COUNT];
    a->flags = a->moving = 0;   /* (a reset also ends calibration mode) */
    boot_calibration(a, home);
    for (uint8_t i = 0; i < WS_SERVO_COUNT; i++)
        a->pulses[i] = home[i];
    ws_parser_init(&a->parser);
    ws_store_init(&a->store);
    ws_player_init(&a->player, home);
    a->computed_for = 0;
    a->naks = a->late_frames = a->tx_dropped = 0;
    a->last_error = WS_ERR_NONE;
    a->cal_servo = WS_SERVO_COUNT;
    boot_from_eeprom(a);
}

static void on_info(ws_app_t *a)
{
    if (!reply(a, WS_MSG_INFO, WS_INFO_LEN))
        return;
    put8(a, WS_FW_VERSION_MAJOR);
    put8(a, WS_FW_VERSION_MINOR);
    put8(a, WS_PROTOCOL_VERSION);
    put8(a, WS_SERVO_COUNT);
    put16(a, WS_CAPACITY);
    put16(a, WS_ARENA_KEYFRAMES);
    put16(a, WS_EEPROM_CAPACITY);
    put8(a, WS_MAX_CHUNK);
    put8(a, WS_RX_TIMEOUT_MS);
    put16(a, WS_FRAME_PERIOD_US);
    for (uint8_t i = 0; i < WS_SERVO_COUNT; i++)
        put16(a, ws_pulse_min[i]);
    for (uint8_t i = 0; i < WS_SERVO_COUNT; i++)
        put16(a, ws_pulse_max[i]);
    put8(a, cal_source(a));
    reply_end(a);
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
    if (!reply(a, WS_MSG_STATUS_REPLY, WS_STATUS_LEN))
        return;
    uint16_t late = ws_hal_late_edges();
    put8(a, pl->state);
    put8(a, status_flags(a));
    put8(a, a->last_error);
    put8(a, late > 0xFF ? 0xFF : (uint8_t)late);
    put16(a, a->store.active.valid ? a->store.active.id : 0);
    put16(a, a->store.active.valid ? a->store.active.n : 0);
    put16(a, pl->slot.id);
    put16(a, pl->k);
    put16(a, pl->cycle);
    put32(a, pl->t_ms);
    put32(a, a->computed_for);
    for (uint8_t i = 0; i < WS_SERVO_COUNT; i++)
        put16(a, a->pulses[i]);
    put16(a, ps->frames);
    put16(a, ps->crc_errors);
    put16(a, ps->dropped);
    put16(a, ps->garbage);
    put16(a, a->naks);
    put16(a, a->late_frames);
    put16(a, a->store.staging.valid ? a->store.staging.n : 0);
    put16(a, ws_hal_stack_free());
    put16(a, ws_hal_rx_overruns());
    put16(a, a->tx_dropped);
    put8(a, ws_hal_reset_cause());
    reply_end(a);
}

static const ws_slot_t *busy_slot(const ws_app_t *a)
{
    return a->player.state == WS_STATE_PLAYING ? &a->player.slot : 0;   /* 0: none */
}

static void on_upload(ws_app_t *a, const uint8_t *pl, uint8_t len)
{
    uint16_t detail = a->store.active.n;
    uint8_t extra = 0, committed = 1, err = WS_ERR_NONE;
    if (!ws_store_is_last_chunk(&a->store, pl, len))   /* (else: its ACK was lost, say it again) */
        err = ws_store_upload(&a->store, pl, len, busy_slot(a), &detail, &extra, &committed);
    if (err) {
        nak(a, WS_MSG_UPLOAD, err, detail, extra);
        return;
    }
    if (!reply(a, WS_MSG_ACK, WS_ACK_UPLOAD_LEN))
        return;
    put8(a, WS_MSG_UPLOAD);
    put16(a, rd16(pl));
    put16(a, detail);
    put8(a, committed);
    reply_end(a);
}

static void on_play(ws_app_t *a, const uint8_t *pl)
{
    uint16_t id = rd16(pl), repeat = rd16(pl + 2);
    const ws_slot_t *s = &a->store.active;
    if (a->flags & WS_FLAG_CALIBRATING) {   /* raw pulses now: CAL_EXIT first */
        nak(a, WS_MSG_PLAY, WS_ERR_CALIBRATING, 0, 0);
        return;
    }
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
    if (!reply(a, WS_MSG_ACK, WS_ACK_PLAY_LEN))
        return;
    put8(a, WS_MSG_PLAY);
    put32(a, start);
    put32(a, d);
    reply_end(a);
}

static void on_stop(ws_app_t *a)
{
    if (a->player.state == WS_STATE_PLAYING)
        ws_player_stop(&a->player, a->pulses);
    if (!reply(a, WS_MSG_ACK, WS_ACK_STOP_LEN))
        return;
    put8(a, WS_MSG_STOP);
    put32(a, a->computed_for);
    reply_end(a);
}

static void ack_save(ws_app_t *a, uint16_t written)
{
    if (!reply(a, WS_MSG_ACK, WS_ACK_SAVE_LEN))
        return;
    put8(a, WS_MSG_SAVE);
    put16(a, written);
    reply_end(a);
}

/* Read back: the EEPROM holds header h and its keyframes (a failed write is reported, not assumed). */
static uint8_t ee_verify(const uint8_t *h, uint16_t len)
{
    uint16_t crc = WS_CRC_INIT;
    for (uint16_t i = 0; i < WS_EEPROM_HEADER + len; i++) {
        uint8_t b;
        ws_hal_eeprom_read(i, &b, 1);
        if (i < WS_EEPROM_HEADER && b != h[i])
            return 0;
        if (i < EE_CRC_SPAN || i >= WS_EEPROM_HEADER)
            crc = ws_crc16_update(crc, b);
    }
    return crc == rd16(h + 10);
}

static void on_save(ws_app_t *a, const uint8_t *pl)
{
    uint8_t flags = pl[0];
    uint16_t repeat = rd16(pl + 1);
    uint8_t h[WS_EEPROM_HEADER] = {0};
    if (flags & ~(WS_SAVE_AUTOPLAY | WS_SAVE_ERASE)) {
        nak(a, WS_MSG_SAVE, WS_ERR_BAD_ARGUMENT, flags, 0);
        return;
    }
    if (a->player.state == WS_STATE_PLAYING) {  /* EEPROM writes would stall the frames */
        nak(a, WS_MSG_SAVE, WS_ERR_BUSY, 0, 0);
        return;
    }
    if (flags & WS_SAVE_ERASE) {
        ws_hal_eeprom_write(0, h, WS_EEPROM_HEADER);
        a->flags &= (uint8_t)~(WS_FLAG_EEPROM | WS_FLAG_AUTOPLAY);
        ack_save(a, WS_EEPROM_HEADER);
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
    h[3] = (flags & WS_SAVE_AUTOPLAY) ? EE_AUTOPLAY : 0;
    wr16(h + 4, s->id);
    wr16(h + 6, s->n);
    wr16(h + 8, repeat);
    wr16(h + 10, ee_crc(h, data, len));
    wr16(h + 12, limits_tag());
    ws_hal_eeprom_write(WS_EEPROM_HEADER, data, len);
    ws_hal_eeprom_write(0, h, WS_EEPROM_HEADER);
    if (!ee_verify(h, len)) {
        nak(a, WS_MSG_SAVE, WS_ERR_EEPROM, 0, 0);
        return;
    }
    a->flags |= WS_FLAG_EEPROM;
    if (flags & WS_SAVE_AUTOPLAY)
        a->flags |= WS_FLAG_AUTOPLAY;
    else
        a->flags &= (uint8_t)~WS_FLAG_AUTOPLAY;
    ack_save(a, (uint16_t)(len + WS_EEPROM_HEADER));
}

static void ack_cal(ws_app_t *a, uint8_t req)
{
    if (!reply(a, WS_MSG_ACK, WS_ACK_CAL_LEN))
        return;
    put8(a, req);
    put8(a, (a->flags & WS_FLAG_CALIBRATING) ? 1 : 0);
    put32(a, a->computed_for + 1);   /* the first frame that shows it */
    reply_end(a);
}

/* CAL_ENTER (again: the timeout starts over), CAL_JOG, CAL_EXIT. */
static void on_cal(ws_app_t *a, uint8_t type, const uint8_t *pl)
{
    if (type == WS_MSG_CAL_EXIT) {
        a->flags &= (uint8_t)~WS_FLAG_CALIBRATING;
    } else if (type == WS_MSG_CAL_ENTER) {
        if (a->player.state == WS_STATE_PLAYING) {
            nak(a, type, WS_ERR_BUSY, 0, 0);
            return;
        }
        if (!(a->flags & WS_FLAG_CALIBRATING))
            a->cal_servo = WS_SERVO_COUNT;   /* every servo holds until one is jogged */
        a->flags |= WS_FLAG_CALIBRATING;
    } else {
        uint8_t servo = pl[0];
        uint16_t p = rd16(pl + 1);
        if (!(a->flags & WS_FLAG_CALIBRATING)) {
            nak(a, type, WS_ERR_NOT_CALIBRATING, 0, servo);
            return;
        }
        if (servo >= WS_SERVO_COUNT) {
            nak(a, type, WS_ERR_BAD_ARGUMENT, servo, 0);
            return;
        }
        if (p < WS_CAL_PULSE_LOW || p > WS_CAL_PULSE_HIGH) {
            nak(a, type, WS_ERR_PULSE_LIMIT, p, servo);
            return;
        }
        a->cal_servo = servo;
        a->cal_pulse = p;
    }
    a->cal_until = (uint16_t)(a->computed_for + 1 + CAL_TIMEOUT_FRAMES);
    ack_cal(a, type);
}

/* CAL_STORE: check the whole record, write it (or erase it: the compiled default) and read it back;
 * the new limits hold from the next frame on. Keyframes held in RAM were packed against the old
 * limits: they are dropped when the limits change (upload again). */
static void on_cal_store(ws_app_t *a, const uint8_t *pl)
{
    uint8_t flags = pl[0];
    const uint8_t *rec = pl + 1;
    if (flags & ~WS_CAL_STORE_DEFAULT) {
        nak(a, WS_MSG_CAL_STORE, WS_ERR_BAD_ARGUMENT, flags, 0);
        return;
    }
    if (a->player.state == WS_STATE_PLAYING) {   /* EEPROM writes would stall the frames */
        nak(a, WS_MSG_CAL_STORE, WS_ERR_BUSY, 0, 0);
        return;
    }
    uint16_t tag = limits_tag();
    uint8_t h[4] = {0, 0, 0, 0};
    if (flags & WS_CAL_STORE_DEFAULT) {
        ws_hal_eeprom_write(WS_CAL_ADDR, h, 4);
        cal_defaults(0);
        a->flags &= (uint8_t)~(WS_FLAG_CAL_EEPROM | WS_FLAG_CAL_CORRUPT);
    } else {
        for (uint8_t s = 0; s < WS_SERVO_COUNT; s++) {
            uint8_t err = cal_check(rec + s * WS_CAL_SERVO_LEN);
            if (err) {
                nak(a, WS_MSG_CAL_STORE, WS_ERR_BAD_CALIBRATION, err, s);
                return;
            }
        }
        h[0] = EE_MAGIC0;
        h[1] = CAL_MAGIC1;
        h[2] = CAL_FORMAT;
        uint16_t crc = ws_crc16(ws_crc16(WS_CRC_INIT, h, 4), rec, WS_CAL_RECORD_LEN);
        uint8_t c[2] = {(uint8_t)crc, (uint8_t)(crc >> 8)};
        ws_hal_eeprom_write(WS_CAL_ADDR + 4, rec, WS_CAL_RECORD_LEN);
        ws_hal_eeprom_write(WS_CAL_ADDR + 4 + WS_CAL_RECORD_LEN, c, 2);
        ws_hal_eeprom_write(WS_CAL_ADDR, h, 4);
        for (uint8_t i = 0; i < WS_CAL_EE_LEN; i++) {   /* read back */
            uint8_t b;
            ws_hal_eeprom_read(WS_CAL_ADDR + i, &b, 1);
            if (b != (i < 4 ? h[i] : i < 4 + WS_CAL_RECORD_LEN ? rec[i - 4] : c[i - 4 - WS_CAL_RECORD_LEN])) {
                nak(a, WS_MSG_CAL_STORE, WS_ERR_EEPROM, i, 0);
                return;
            }
        }
        for (uint8_t s = 0; s < WS_SERVO_COUNT; s++) {
            ws_pulse_min[s] = rd16(rec + s * WS_CAL_SERVO_LEN);
            ws_pulse_max[s] = rd16(rec + s * WS_CAL_SERVO_LEN + 2);
        }
        a->flags = (uint8_t)((a->flags & ~WS_FLAG_CAL_CORRUPT) | WS_FLAG_CAL_EEPROM);
    }
    if (limits_tag() != tag) {
        a->store.active.valid = a->store.staging.valid = 0;
        a->flags &= (uint8_t)~(WS_FLAG_EEPROM | WS_FLAG_AUTOPLAY | WS_FLAG_BOOTED_EEPROM);
    }
    if (!reply(a, WS_MSG_ACK, WS_ACK_CAL_STORE_LEN))
        return;
    put8(a, WS_MSG_CAL_STORE);
    put8(a, cal_source(a));
    reply_end(a);
}

/* CAL_READ: one servo's part of the calibration in force (from the EEPROM, or the compiled default). */
static void on_cal_read(ws_app_t *a, uint8_t servo)
{
    if (servo >= WS_SERVO_COUNT) {
        nak(a, WS_MSG_CAL_READ, WS_ERR_BAD_ARGUMENT, servo, 0);
        return;
    }
    uint8_t src = cal_source(a);
    if (!reply(a, WS_MSG_CAL_REPLY, WS_CAL_REPLY_LEN))
        return;
    put8(a, servo);
    put8(a, src);
    if (src == WS_CAL_EEPROM) {
        for (uint8_t i = 0; i < WS_CAL_SERVO_LEN; i++) {
            uint8_t b;
            ws_hal_eeprom_read(WS_CAL_ADDR + 4 + servo * WS_CAL_SERVO_LEN + i, &b, 1);
            put8(a, b);
        }
    } else {
        for (uint8_t i = 0; i < 5; i++)   /* pulse_min, pulse_max, home, pulse_a, pulse_b */
            put16(a, (i == 0 ? ws_default_pulse_min : i == 1 ? ws_default_pulse_max : i == 2 ? ws_home_pulse
                      : i == 3 ? cal_default_pulse_a : cal_default_pulse_b)[servo]);
        put32(a, (uint32_t)cal_default_angle_a[servo]);
        put32(a, (uint32_t)cal_default_angle_b[servo]);
    }
    reply_end(a);
}

/* Payload length of a request (UPLOAD: checked per chunk); conditionals, not a table in RAM (a switch
 * here becomes one). */
static uint8_t request_len(uint8_t type)
{
    return type == WS_MSG_PLAY ? WS_PLAY_LEN : type == WS_MSG_SAVE ? WS_SAVE_LEN
         : type == WS_MSG_CAL_JOG ? WS_CAL_JOG_LEN : type == WS_MSG_CAL_STORE ? WS_CAL_STORE_LEN
         : type == WS_MSG_CAL_READ ? WS_CAL_READ_LEN : 0;
}

static void dispatch(ws_app_t *a)
{
    ws_parser_t *ps = &a->parser;
    uint8_t type = ws_parser_type(ps), len = ws_parser_len(ps);
    if (ws_parser_version(ps) != WS_PROTOCOL_VERSION) {
        nak(a, type, WS_ERR_BAD_VERSION, ws_parser_version(ps), WS_PROTOCOL_VERSION);
        return;
    }
    if (type < WS_MSG_HELLO || type > WS_MSG_CAL_READ) {
        nak(a, type, WS_ERR_UNKNOWN_TYPE, type, 0);
        return;
    }
    uint8_t want = request_len(type);
    if (type != WS_MSG_UPLOAD && len != want) {
        nak(a, type, WS_ERR_BAD_LENGTH, len, want);
        return;
    }
    switch (type) {
    case WS_MSG_HELLO: on_info(a); break;
    case WS_MSG_UPLOAD: on_upload(a, ws_parser_payload(ps), len); break;
    case WS_MSG_PLAY: on_play(a, ws_parser_payload(ps)); break;
    case WS_MSG_STOP: on_stop(a); break;
    case WS_MSG_STATUS: on_status(a); break;
    case WS_MSG_SAVE: on_save(a, ws_parser_payload(ps)); break;
    case WS_MSG_CAL_STORE: on_cal_store(a, ws_parser_payload(ps)); break;
    case WS_MSG_CAL_READ: on_cal_read(a, ws_parser_payload(ps)[0]); break;
    default: on_cal(a, type, ws_parser_payload(ps)); break;
    }
}

/* The bytes of a failed frame, parsed again from the next SYNC pair inside it (and the requests they
 * complete). Replies never touch the parser's buffer, so the rest waits there intact. */
static void replay(ws_app_t *a, uint32_t now_ms)
{
    uint8_t r;
    while ((r = ws_parser_replay(&a->parser, now_ms)) != 0)
        if (r == 1 + WS_PARSE_FRAME)
            dispatch(a);
}

void ws_app_rx(ws_app_t *a, uint8_t byte, uint32_t now_ms)
{
    if (ws_parser_feed(&a->parser, byte, now_ms) == WS_PARSE_FRAME)
        dispatch(a);
    replay(a, now_ms);
}

uint8_t ws_app_poll(ws_app_t *a, uint32_t now_ms)
{
    if (!ws_parser_expire(&a->parser, now_ms))
        return 0;
    replay(a, now_ms);
    return 1;
}

static void count_late(ws_app_t *a, uint32_t n)
{
    uint32_t v = a->late_frames + n;
    a->late_frames = v > 0xFFFFu ? 0xFFFFu : (uint16_t)v;
}

void ws_app_frame(ws_app_t *a, uint32_t frame, uint16_t out[WS_SERVO_COUNT])
{
    /* Frames of a playback skipped since the last one computed: each one is late (while holding,
     * e.g. during SAVE, the pose does not change and the timer repeats it). */
    a->moving = a->player.state == WS_STATE_PLAYING;
    if (a->moving && frame > a->computed_for + 1)
        count_late(a, frame - a->computed_for - 1);
    ws_player_frame(&a->player, &a->store, frame, out);
    for (uint8_t i = 0; i < WS_SERVO_COUNT; i++) {   /* whatever arrives, never past a limit */
        if (out[i] < ws_pulse_min[i])
            out[i] = ws_pulse_min[i];
        if (out[i] > ws_pulse_max[i])
            out[i] = ws_pulse_max[i];
        a->pulses[i] = out[i];
    }
    if (a->flags & WS_FLAG_CALIBRATING) {   /* one servo at its raw pulse, checked 500-2500 us */
        if ((int16_t)((uint16_t)frame - a->cal_until) >= 0)   /* (every frame is computed: no wrap) */
            a->flags &= (uint8_t)~WS_FLAG_CALIBRATING;   /* timed out: the normal limits again */
        else if (a->cal_servo < WS_SERVO_COUNT)
            out[a->cal_servo] = a->pulses[a->cal_servo] = a->cal_pulse;
    }
    a->computed_for = frame;
}

void ws_app_frame_missed(ws_app_t *a)
{
    if (a->moving)
        count_late(a, 1);
}
