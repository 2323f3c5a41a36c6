/* libFuzzer target: arbitrary bytes into the frame parser and request handling, with servo frames
 * computed in between and a transmit buffer that drains at the line rate.
 *
 * Input: an optional EEPROM image ('E' then 1024 bytes, loaded at boot), then byte pairs (ctl, data):
 * ctl & 0x1F ms pass before data arrives (over 20: the receive timeout), ctl & 0x80 computes the
 * servo frames of that time first, ctl & 0x40 lets the main loop poll (stalled partial frames) first,
 * ctl & 0x20 replaces data and the next byte by the CRC of the bytes since the last SYNC pair (so
 * that mutated frames still reach the request handling). The replies go into a 64-byte ring drained
 * at 115200 baud (11.52 bytes per ms).
 *
 * Oracles: ASan/UBSan; every reply a well-formed frame; no reply byte put without room (nothing
 * ever waits for the transmitter); no pulse past its limits (in calibration mode the jogged servo's
 * within 500-2500 us), no limits in force outside what CAL_STORE takes, no playback while calibrating; the stored sequence changes only to a
 * complete upload whose records match its CRC, and the keyframes being played never change; an ACK
 * that says "committed" only for a stored sequence with the request's id, count and seq_crc; and the
 * frames accepted are exactly those of the reference rule (a frame starts at a SYNC pair, its bytes
 * at most 20 ms apart; after a failed frame the search goes on right after its SYNC pair), so no
 * truncated frame swallows the next one. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include "../test/host_hal.h"
#include "ws_app.h"
#include "ws_crc.h"

#define TX_RING 63            /* bytes the AVR's 64-byte transmit ring holds */
#define LINE_BYTES_X100 1152  /* bytes per ms at 115200 baud 8N1, times 100 */
#define MAX_STREAM (1 << 16)

static ws_app_t app;
static uint8_t shadow[sizeof app.store.arena];
static uint8_t stream[MAX_STREAM];
static uint32_t when[MAX_STREAM];
static size_t n_stream;
static unsigned tx_pending, tx_credit, hook_scan;

static uint16_t rd16(const uint8_t *p) { return (uint16_t)(p[0] | p[1] << 8); }

static int same_region(const ws_slot_t *s)
{
    return !s->valid || !s->n ||
           !memcmp(shadow + s->base * WS_KF_BYTES, app.store.arena + s->base * WS_KF_BYTES, s->n * WS_KF_BYTES);
}

static int same_slot(const ws_slot_t *a, const ws_slot_t *b)
{
    return a->valid == b->valid && (!a->valid || (a->id == b->id && a->n == b->n && a->base == b->base));
}

/* An ACK "committed" is true: the stored sequence is the one of the UPLOAD request being answered. */
static void check_commit(const uint8_t *r)
{
    const uint8_t *pl = ws_parser_payload(&app.parser);
    const ws_slot_t *a = &app.store.active;
    if (!a->valid || a->id != rd16(pl) || a->id != rd16(r + 7) || a->n != rd16(pl + 2) ||
        ws_store_wire_crc(&app.store, a) != rd16(pl + 7))
        abort();
}

static void on_put(void)
{
    while (host_tx_len - hook_scan >= WS_FRAME_OVERHEAD &&
           host_tx_len - hook_scan >= WS_FRAME_OVERHEAD + (unsigned)host_tx[hook_scan + 5]) {
        const uint8_t *r = host_tx + hook_scan;
        if (r[3] == WS_MSG_ACK && r[5] == WS_ACK_UPLOAD_LEN && r[6] == WS_MSG_UPLOAD && r[11] == 1)
            check_commit(r);
        hook_scan += WS_FRAME_OVERHEAD + r[5];
    }
}

static void check_replies(void)
{
    unsigned i = 0;
    while (i < host_tx_len) {
        if (host_tx_len - i < WS_FRAME_OVERHEAD || host_tx[i] != WS_SYNC0 || host_tx[i + 1] != WS_SYNC1)
            abort();
        uint8_t len = host_tx[i + 5];
        if (host_tx_len - i < (unsigned)WS_FRAME_OVERHEAD + len)
            abort();
        uint16_t crc = ws_crc16(WS_CRC_INIT, host_tx + i + 2, 4 + len);
        if (crc != (host_tx[i + 6 + len] | host_tx[i + 7 + len] << 8))
            abort();
        i += WS_FRAME_OVERHEAD + len;
    }
    tx_pending += host_tx_len;
    host_tx_len = 0;
    hook_scan = 0;
}

/* The transmit ring drains while dms pass. */
static void tx_drain(unsigned dms)
{
    tx_credit += LINE_BYTES_X100 * dms;
    unsigned out = tx_credit / 100;
    tx_credit %= 100;
    tx_pending = out >= tx_pending ? 0 : tx_pending - out;
    if (!tx_pending)
        tx_credit = 0;
    host_tx_room = (long)(TX_RING - tx_pending);
}

static void frames_until(uint32_t ms, uint32_t *frame)
{
    for (; *frame * WS_FRAME_MS <= ms; (*frame)++) {
        uint16_t out[WS_SERVO_COUNT];
        ws_app_frame(&app, *frame, out);
        uint8_t cal = (app.flags & WS_FLAG_CALIBRATING) ? app.cal_servo : WS_SERVO_COUNT;
        for (int j = 0; j < WS_SERVO_COUNT; j++) {
            if (j == cal ? out[j] < WS_CAL_PULSE_LOW || out[j] > WS_CAL_PULSE_HIGH   /* the jogged one */
                         : out[j] < ws_pulse_min[j] || out[j] > ws_pulse_max[j])
                abort();
            if (ws_pulse_min[j] < WS_CAL_PULSE_LOW || ws_pulse_max[j] > WS_CAL_PULSE_HIGH ||
                ws_pulse_max[j] - ws_pulse_min[j] > WS_CAL_RANGE_MAX)
                abort();   /* limits in force the firmware would never take */
        }
        if (app.player.state == WS_STATE_PLAYING && (app.flags & WS_FLAG_CALIBRATING))
            abort();   /* playback while calibrating */
    }
}

/* After a call that dispatched frames: the stored sequence changed only to a complete, valid upload
 * (never in place), and the keyframes being played did not change. */
static void check_store(const ws_slot_t *active, const ws_slot_t *playing, uint8_t was_playing)
{
    if (!same_slot(active, &app.store.active)) {
        if (app.store.active.valid &&
            ws_store_wire_crc(&app.store, &app.store.active) != app.store.active_crc)
            abort();
    } else if (!same_region(active)) {
        abort();
    }
    if (was_playing && !same_region(playing))
        abort();
    memcpy(shadow, app.store.arena, sizeof shadow);
}

static int gaps_ok(size_t a, size_t b)
{
    for (size_t k = a; k < b; k++)
        if (when[k + 1] - when[k] > WS_RX_TIMEOUT_MS)
            return 0;
    return 1;
}

/* The frames the protocol's receive rule accepts in the whole stream (docs/protocol.md, Frame). */
static unsigned reference_frames(void)
{
    unsigned count = 0;
    size_t pos = 0;
    while (pos + 1 < n_stream) {
        if (stream[pos] != WS_SYNC0 || stream[pos + 1] != WS_SYNC1 || !gaps_ok(pos, pos + 1)) {
            pos++;
            continue;
        }
        size_t s = pos, e = s + WS_FRAME_OVERHEAD - 1 + (s + 5 < n_stream ? stream[s + 5] : 0);
        int ok = s + 5 < n_stream && stream[s + 5] <= WS_MAX_PAYLOAD && e < n_stream && gaps_ok(s, e) &&
                 ws_crc16(WS_CRC_INIT, stream + s + 2, (uint16_t)(4 + stream[s + 5])) == rd16(stream + e - 1);
        if (ok) {
            count++;
            pos = e + 1;
        } else {
            pos = s + 2;
        }
    }
    return count;
}

static void step(uint8_t ctl, uint8_t byte, uint32_t *ms, uint32_t *frame)
{
    unsigned dms = ctl & 0x1F;
    *ms += dms;
    tx_drain(dms);
    if (ctl & 0x80)
        frames_until(*ms, frame);
    ws_slot_t active = app.store.active, playing = app.player.slot;
    uint8_t was_playing = app.player.state == WS_STATE_PLAYING;
    uint16_t frames = app.parser.frames;
    if (ctl & 0x40)
        ws_app_poll(&app, *ms);
    ws_app_rx(&app, byte, *ms);
    const ws_parser_t *p = &app.parser;
    if (p->n > WS_BODY_MAX || p->replay > p->replay_end || p->replay_end > WS_BODY_MAX || p->replay_end)
        abort();   /* out of its buffer, or bytes left unparsed after a call */
    if (app.parser.frames != frames)
        check_store(&active, &playing, was_playing);
    check_replies();
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    memset(host_eeprom, 0xFF, sizeof host_eeprom);
    if (size > 0 && data[0] == 'E' && size >= 1 + sizeof host_eeprom) {
        memcpy(host_eeprom, data + 1, sizeof host_eeprom);
        data += 1 + sizeof host_eeprom;
        size -= 1 + sizeof host_eeprom;
    }
    memset(&app, 0, sizeof app);
    host_tx_len = hook_scan = tx_pending = tx_credit = 0;
    host_tx_room = TX_RING;   /* >= 0: the modelled ring, never "unlimited" */
    host_tx_hook = on_put;
    ws_app_init(&app);
    memcpy(shadow, app.store.arena, sizeof shadow);
    uint32_t ms = 0, frame = 1;
    size_t body = 0;            /* stream index after the last SYNC pair */
    int crc_hi = -1;            /* the CRC's high byte, next */
    n_stream = 0;
    for (size_t i = 0; i + 1 < size && n_stream < MAX_STREAM; i += 2) {
        uint8_t b = data[i + 1];
        if (crc_hi >= 0) {
            b = (uint8_t)crc_hi;
            crc_hi = -1;
        } else if ((data[i] & 0x20) && body && n_stream >= body) {
            uint16_t crc = ws_crc16(WS_CRC_INIT, stream + body, (uint16_t)(n_stream - body));
            b = (uint8_t)crc;
            crc_hi = crc >> 8;
        }
        step(data[i], b, &ms, &frame);
        stream[n_stream] = b;
        when[n_stream++] = ms;
        if (n_stream >= 2 && stream[n_stream - 2] == WS_SYNC0 && b == WS_SYNC1)
            body = n_stream;
    }
    for (int k = 0; k < 256; k++) {   /* nothing more arrives: stalled partial frames time out */
        ms += WS_RX_TIMEOUT_MS + 1;
        tx_drain(WS_RX_TIMEOUT_MS + 1);
        uint16_t frames = app.parser.frames;
        ws_slot_t active = app.store.active, playing = app.player.slot;
        uint8_t was_playing = app.player.state == WS_STATE_PLAYING;
        int more = ws_app_poll(&app, ms);
        if (app.parser.frames != frames)
            check_store(&active, &playing, was_playing);
        check_replies();
        if (!more)
            break;
    }
    if (memcmp(shadow, app.store.arena, sizeof shadow))
        abort();   /* the keyframes changed outside any request */
    if (app.parser.frames != 0xFFFFu && app.parser.frames != reference_frames())
        abort();   /* a frame was swallowed (or one accepted that the rule does not give) */
    return 0;
}
