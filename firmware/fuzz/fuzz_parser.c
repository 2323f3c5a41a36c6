/* libFuzzer target: arbitrary bytes into the frame parser and request handling, with servo frames
 * computed in between. Oracles: ASan/UBSan, every reply is a well-formed frame, no pulse ever
 * leaves its limits, the stored sequence (slot and keyframe bytes) changes only with the ACK that
 * commits an upload, and the keyframes being played never change. Input: per byte pair (gap, data): gap&0x0F ms pass before data arrives, and
 * gap&0x80 computes the frames of that time; the first 1024 bytes are taken as the EEPROM (boot). */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include "../test/host_hal.h"
#include "ws_app.h"
#include "ws_crc.h"

static ws_app_t app;
static uint8_t shadow[sizeof app.store.arena];

static int same_region(const ws_slot_t *s)
{
    return !s->valid || !s->n ||
           !memcmp(shadow + s->base * WS_KF_BYTES, app.store.arena + s->base * WS_KF_BYTES, s->n * WS_KF_BYTES);
}

static int same_slot(const ws_slot_t *a, const ws_slot_t *b)
{
    return a->valid == b->valid && (!a->valid || (a->id == b->id && a->n == b->n && a->base == b->base));
}

/* The reply in host_tx commits an upload (ACK of UPLOAD, committed = 1). */
static int committed_reply(void)
{
    return host_tx_len >= WS_FRAME_OVERHEAD + 6 && host_tx[3] == WS_MSG_ACK && host_tx[5] == 6 &&
           host_tx[6] == WS_MSG_UPLOAD && host_tx[11] == 1;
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
    host_tx_len = 0;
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
    host_tx_len = 0;
    ws_app_init(&app);
    uint32_t ms = 0, frame = 1;
    for (size_t i = 0; i + 1 < size; i += 2) {
        ms += data[i] & 0x0F;
        if (data[i] & 0x80) {
            for (; frame * WS_FRAME_MS <= ms; frame++) {
                uint16_t out[WS_SERVO_COUNT];
                ws_app_frame(&app, frame, out);
                for (int j = 0; j < WS_SERVO_COUNT; j++)
                    if (out[j] < ws_pulse_min[j] || out[j] > ws_pulse_max[j])
                        abort();
            }
        }
        ws_slot_t active = app.store.active, playing = app.player.slot;
        uint8_t was_playing = app.player.state == WS_STATE_PLAYING;
        memcpy(shadow, app.store.arena, sizeof shadow);
        ws_app_rx(&app, data[i + 1], ms);
        if (!committed_reply() && (!same_slot(&active, &app.store.active) || !same_region(&active)))
            abort();   /* the stored sequence changed without a completed, valid upload */
        if (was_playing && !same_region(&playing))
            abort();   /* the keyframes being played were overwritten */
        check_replies();
    }
    return 0;
}
