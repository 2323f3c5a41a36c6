/* Host program: the firmware's own pulses for sequences read from stdin, frame by frame.
 *
 * Every sequence goes the chip's path through the real core (ws_app, ws_store, ws_player): UPLOAD
 * frames through the parser, a one-keyframe sequence played first so that the pose held at PLAY is
 * the requested start pose, then PLAY, then ws_app_frame for each requested frame. tests/test_frames.py
 * compares the output with watschel_core.frames, frame by frame and servo by servo.
 *
 * Input, whitespace-separated, any number of blocks:
 *   seq N REPEAT S0 S1 S2 S3        N keyframes, PLAY's repeat (0: forever), the start pose (µs)
 *   T P0 P1 P2 P3                   N times: time since t = 0 (ms, as on the wire) and 4 pulses (µs)
 *   frames FROM TO                  any number, ascending: offsets FROM..TO-1 from PLAY's start_frame
 *   end
 * Output per block: `ack START_FRAME DURATION_MS` (or `nak REQUEST CODE DETAIL EXTRA` and no frames),
 * one line `OFFSET P0 P1 P2 P3` per frame, then `end`. Exit 2 on malformed input. */
#include <stdio.h>
#include <stdlib.h>
#include "host_hal.h"
#include "ws_app.h"
#include "ws_crc.h"

static ws_app_t app;
static uint8_t tag;

static void wr16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }
static void wr32(uint8_t *p, uint32_t v) { wr16(p, (uint16_t)v); wr16(p + 2, (uint16_t)(v >> 16)); }
static uint16_t rd16(const uint8_t *p) { return (uint16_t)(p[0] | p[1] << 8); }
static uint32_t rd32(const uint8_t *p) { return rd16(p) | (uint32_t)rd16(p + 2) << 16; }

static void die(const char *what)
{
    fprintf(stderr, "play_frames: %s\n", what);
    exit(2);
}

/* One request through the parser; the reply's type (0: none), its payload in host_tx + 6. */
static uint8_t request(uint8_t type, const uint8_t *pl, uint8_t len)
{
    uint8_t f[WS_FRAME_OVERHEAD + WS_MAX_PAYLOAD];
    f[0] = WS_SYNC0; f[1] = WS_SYNC1; f[2] = WS_PROTOCOL_VERSION; f[3] = type; f[4] = ++tag; f[5] = len;
    memcpy(f + 6, pl, len);
    uint16_t crc = ws_crc16(WS_CRC_INIT, f + 2, 4 + len);
    f[6 + len] = (uint8_t)crc; f[7 + len] = (uint8_t)(crc >> 8);
    host_tx_len = 0;
    for (unsigned i = 0; i < WS_FRAME_OVERHEAD + (unsigned)len; i++)
        ws_app_rx(&app, f[i], 0);
    return host_tx_len >= WS_FRAME_OVERHEAD ? host_tx[3] : 0;
}

static int print_nak(uint8_t type)
{
    if (type == WS_MSG_ACK)
        return 0;
    const uint8_t *r = host_tx + 6;
    if (type == WS_MSG_NAK)
        printf("nak %u %u %u %u\n", r[0], r[1], rd16(r + 2), r[4]);
    else
        printf("nak 0 0 0 0\n");   /* no reply at all */
    return 1;
}

/* Upload n keyframes (wire records) as sequence `id`; 0 when committed, else the NAK is printed. */
static int upload(uint16_t id, const uint8_t *wire, uint16_t n)
{
    uint16_t crc = ws_crc16(WS_CRC_INIT, wire, (uint16_t)(WS_KEYFRAME_WIRE_LEN * n));
    for (uint16_t first = 0; first < n; first += WS_MAX_CHUNK) {
        uint8_t pl[WS_MAX_PAYLOAD], c = (uint8_t)(n - first < WS_MAX_CHUNK ? n - first : WS_MAX_CHUNK);
        wr16(pl, id); wr16(pl + 2, n); wr16(pl + 4, first); pl[6] = c; wr16(pl + 7, crc);
        memcpy(pl + 9, wire + WS_KEYFRAME_WIRE_LEN * first, WS_KEYFRAME_WIRE_LEN * c);
        uint8_t type = request(WS_MSG_UPLOAD, pl, (uint8_t)(WS_UPLOAD_HEADER_LEN + WS_KEYFRAME_WIRE_LEN * c));
        if (print_nak(type))
            return 1;
    }
    return 0;
}

static uint8_t play(uint16_t id, uint16_t repeat)
{
    uint8_t pl[4];
    wr16(pl, id); wr16(pl + 2, repeat);
    return request(WS_MSG_PLAY, pl, 4);
}

static unsigned long read_ul(const char *what)
{
    unsigned long v;
    if (scanf("%lu", &v) != 1)
        die(what);
    return v;
}

/* Hold `start`: a one-keyframe sequence at t = 0 played and computed, as the chip would have. */
static int hold_pose(const unsigned long start[WS_SERVO_COUNT])
{
    uint8_t rec[WS_KEYFRAME_WIRE_LEN];
    wr32(rec, 0);
    for (int j = 0; j < WS_SERVO_COUNT; j++)
        wr16(rec + 4 + 2 * j, (uint16_t)start[j]);
    if (upload(1, rec, 1) || print_nak(play(1, 1)))
        return 1;
    uint16_t out[WS_SERVO_COUNT];
    ws_app_frame(&app, app.computed_for + 1, out);
    return 0;
}

static void run_block(void)
{
    static uint8_t wire[WS_CAPACITY * WS_KEYFRAME_WIRE_LEN];
    unsigned long n = read_ul("seq: keyframe count"), repeat = read_ul("seq: repeat"), start[WS_SERVO_COUNT];
    if (n < 1 || n > WS_CAPACITY || repeat > 0xFFFF)
        die("seq: keyframe count 1..capacity, repeat 0..65535");
    for (int j = 0; j < WS_SERVO_COUNT; j++)
        start[j] = read_ul("seq: start pose");
    for (unsigned long k = 0; k < n; k++) {
        wr32(wire + WS_KEYFRAME_WIRE_LEN * k, (uint32_t)read_ul("keyframe time"));
        for (int j = 0; j < WS_SERVO_COUNT; j++)
            wr16(wire + WS_KEYFRAME_WIRE_LEN * k + 4 + 2 * j, (uint16_t)read_ul("keyframe pulse"));
    }
    memset(&app, 0, sizeof app);
    memset(host_eeprom, 0xFF, sizeof host_eeprom);
    ws_app_init(&app);
    int refused = hold_pose(start) || upload(2, wire, (uint16_t)n) || print_nak(play(2, (uint16_t)repeat));
    uint32_t start_frame = refused ? 0 : rd32(host_tx + 7);
    unsigned long next = 0;
    if (!refused)
        printf("ack %lu %lu\n", (unsigned long)start_frame, (unsigned long)rd32(host_tx + 11));
    char word[16];
    while (scanf("%15s", word) == 1 && strcmp(word, "end")) {
        if (strcmp(word, "frames"))
            die("expected `frames FROM TO` or `end`");
        unsigned long from = read_ul("frames: from"), to = read_ul("frames: to");
        if (from < next || to < from)
            die("frames must ascend");
        for (unsigned long o = from; o < to && !refused; o++) {
            uint16_t out[WS_SERVO_COUNT];
            ws_app_frame(&app, start_frame + (uint32_t)o, out);
            printf("%lu %u %u %u %u\n", o, out[0], out[1], out[2], out[3]);
        }
        next = to;
    }
    printf("end\n");
}

int main(void)
{
    char word[16];
    while (scanf("%15s", word) == 1) {
        if (strcmp(word, "seq"))
            die("expected `seq`");
        run_block();
    }
    return 0;
}
