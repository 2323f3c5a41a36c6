/* Host unit tests of the portable core: CRC, frame parser, store, player, request handling. */
#include <stdio.h>
#include <stdlib.h>
#include "host_hal.h"
#include "ws_app.h"
#include "ws_crc.h"

static int failures, checks;
#define CHECK(c) do { checks++; if (!(c)) { failures++; printf("FAIL %s:%d: %s\n", __FILE__, __LINE__, #c); } } while (0)

static ws_app_t app;
static uint32_t now_ms;
static uint8_t tag;

static unsigned frame(uint8_t *out, uint8_t type, const uint8_t *pl, uint8_t len)
{
    out[0] = WS_SYNC0; out[1] = WS_SYNC1; out[2] = WS_PROTOCOL_VERSION; out[3] = type; out[4] = ++tag; out[5] = len;
    if (len)
        memcpy(out + 6, pl, len);
    uint16_t crc = ws_crc16(WS_CRC_INIT, out + 2, 4 + len);
    out[6 + len] = (uint8_t)crc; out[7 + len] = (uint8_t)(crc >> 8);
    return 8u + len;
}

static void feed(const uint8_t *b, unsigned n)
{
    for (unsigned i = 0; i < n; i++)
        ws_app_rx(&app, b[i], now_ms);
}

/* Send a request, return the reply type (0: none) and its payload. */
static uint8_t request(uint8_t type, const uint8_t *pl, uint8_t len, uint8_t *reply, uint8_t *rlen)
{
    uint8_t f[300];
    host_tx_reset();
    feed(f, frame(f, type, pl, len));
    if (host_tx_len < 8)
        return 0;
    CHECK(host_tx[0] == WS_SYNC0 && host_tx[1] == WS_SYNC1 && host_tx[4] == tag);
    CHECK(ws_crc16(WS_CRC_INIT, host_tx + 2, 4 + host_tx[5]) == (host_tx[6 + host_tx[5]] | host_tx[7 + host_tx[5]] << 8));
    if (reply)
        memcpy(reply, host_tx + 6, host_tx[5]);
    if (rlen)
        *rlen = host_tx[5];
    return host_tx[3];
}

static void wr16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }
static void wr32(uint8_t *p, uint32_t v) { wr16(p, (uint16_t)v); wr16(p + 2, (uint16_t)(v >> 16)); }
static uint16_t rd16(const uint8_t *p) { return (uint16_t)(p[0] | p[1] << 8); }
static uint32_t rd32(const uint8_t *p) { return rd16(p) | (uint32_t)rd16(p + 2) << 16; }

typedef struct { uint32_t t; uint16_t p[4]; } kf_t;

/* Upload n keyframes in chunks; returns the reply of the last chunk (ACK or the first NAK). */
static uint8_t upload(uint16_t id, const kf_t *k, uint16_t n, uint8_t *reply)
{
    static uint8_t wire[200 * 12];
    for (uint16_t i = 0; i < n; i++) {
        wr32(wire + 12 * i, k[i].t);
        for (int j = 0; j < 4; j++)
            wr16(wire + 12 * i + 4 + 2 * j, k[i].p[j]);
    }
    uint16_t crc = ws_crc16(WS_CRC_INIT, wire, 12 * n);
    uint8_t type = 0, len;
    for (uint16_t first = 0; first < n; first += WS_MAX_CHUNK) {
        uint8_t pl[WS_MAX_PAYLOAD], c = (uint8_t)(n - first < WS_MAX_CHUNK ? n - first : WS_MAX_CHUNK);
        wr16(pl, id); wr16(pl + 2, n); wr16(pl + 4, first); pl[6] = c; wr16(pl + 7, crc);
        memcpy(pl + 9, wire + 12 * first, 12 * c);
        type = request(WS_MSG_UPLOAD, pl, (uint8_t)(9 + 12 * c), reply, &len);
        if (type != WS_MSG_ACK)
            return type;
    }
    return type;
}

static uint8_t play(uint16_t id, uint16_t repeat, uint8_t *reply)
{
    uint8_t pl[4];
    wr16(pl, id); wr16(pl + 2, repeat);
    return request(WS_MSG_PLAY, pl, 4, reply, NULL);
}

static void reset_app(void)
{
    memset(&app, 0, sizeof app);
    ws_app_init(&app);
}

static kf_t seq[200];
static void make_seq(uint16_t n, uint32_t t0, uint32_t dt)
{
    for (uint16_t i = 0; i < n; i++) {
        seq[i].t = t0 + dt * i;
        for (int j = 0; j < 4; j++)
            seq[i].p[j] = (uint16_t)(ws_pulse_min[j] + ((i * 37u + j * 101u) % (ws_pulse_max[j] - ws_pulse_min[j] + 1u)));
    }
}

/* Reference: the pulse at time t (ms) by exact rational interpolation, rounded half away from 0. */
static uint16_t ref(const kf_t *k, uint16_t n, const uint16_t *start, uint32_t t, int j)
{
    double a, b, ta, tb;
    if (t <= k[0].t) {
        if (k[0].t == 0) return k[0].p[j];
        a = start[j]; b = k[0].p[j]; ta = 0; tb = k[0].t;
    } else if (t >= k[n - 1].t) {
        return k[n - 1].p[j];
    } else {
        uint16_t i = 1;
        while (t > k[i].t) i++;
        a = k[i - 1].p[j]; b = k[i].p[j]; ta = k[i - 1].t; tb = k[i].t;
    }
    double v = a + (b - a) * (t - ta) / (tb - ta);
    return (uint16_t)(v < 0 ? -((long)(-v + 0.5)) : (long)(v + 0.5));
}

static void test_crc(void)
{
    CHECK(ws_crc16(WS_CRC_INIT, (const uint8_t *)"123456789", 9) == 0x29B1);
}

static void test_pack(void)
{
    uint8_t b[WS_KF_BYTES];
    for (uint16_t o = 0; o <= 1023; o += 7) {
        uint16_t p[4], q[4], dt;
        for (int j = 0; j < 4; j++)
            p[j] = (uint16_t)(ws_pulse_min[j] + (o + 211u * j) % (ws_pulse_max[j] - ws_pulse_min[j] + 1u));
        ws_kf_pack(b, (uint16_t)(o * 64), p);
        ws_kf_unpack(b, &dt, q);
        CHECK(dt == (uint16_t)(o * 64));
        CHECK(!memcmp(p, q, sizeof p));
    }
}

/* Feed bytes at now_ms, parsing again what a failed frame held; returns the number of good frames. */
static int parse(ws_parser_t *p, const uint8_t *b, unsigned n, uint32_t ms)
{
    int frames = 0;
    for (unsigned i = 0; i < n; i++) {
        frames += ws_parser_feed(p, b[i], ms) == WS_PARSE_FRAME;
        uint8_t r;
        while ((r = ws_parser_replay(p, ms)) != 0)
            frames += r == 1 + WS_PARSE_FRAME;
    }
    return frames;
}

static void test_parser(void)
{
    ws_parser_t p;
    uint8_t f[300], n;
    ws_parser_init(&p);
    n = (uint8_t)frame(f, WS_MSG_HELLO, NULL, 0);
    CHECK(parse(&p, f, n, 0) == 1 && ws_parser_type(&p) == WS_MSG_HELLO && ws_parser_len(&p) == 0);
    /* each flipped bit of a frame is caught */
    uint8_t pl[4] = {1, 2, 3, 4};
    n = (uint8_t)frame(f, WS_MSG_PLAY, pl, 4);
    for (int bit = 16; bit < n * 8; bit++) {   /* after the sync bytes */
        ws_parser_init(&p);
        f[bit / 8] ^= (uint8_t)(1 << (bit % 8));
        int got = parse(&p, f, n, 0);
        f[bit / 8] ^= (uint8_t)(1 << (bit % 8));
        CHECK(!got && p.crc_errors + p.dropped <= 1);   /* a longer LEN: still waiting */
    }
    /* garbage between frames is skipped and counted */
    ws_parser_init(&p);
    const uint8_t junk[5] = {0x00, 0xA5, 0x13, 0xFF, 0x5A};
    CHECK(parse(&p, junk, 5, 0) == 0);
    CHECK(parse(&p, f, n, 0) == 1 && p.garbage == 4 && p.frames == 1);
    /* a truncated frame is dropped after the timeout; the next one is read */
    ws_parser_init(&p);
    parse(&p, f, n - 3u, 100);
    CHECK(parse(&p, f, n, 100 + WS_RX_TIMEOUT_MS + 1) == 1 && p.dropped == 1);
    /* ... and by ws_parser_expire() while nothing arrives */
    ws_parser_init(&p);
    parse(&p, f, n - 3u, 100);
    CHECK(!ws_parser_expire(&p, 100 + WS_RX_TIMEOUT_MS) && ws_parser_expire(&p, 100 + WS_RX_TIMEOUT_MS + 1));
    CHECK(p.dropped == 1 && parse(&p, f, n, 200) == 1);
    /* a length over the buffer is refused at once */
    ws_parser_init(&p);
    const uint8_t big[6] = {WS_SYNC0, WS_SYNC1, 1, 2, 0, WS_MAX_PAYLOAD + 1};
    CHECK(parse(&p, big, 6, 0) == 0 && p.dropped == 1);
    CHECK(parse(&p, f, n, 0) == 1);
}

/* A frame cut after k bytes, then other requests right behind it (within the receive timeout):
 * none of them is swallowed (issue 12, item 3). */
static void test_resync(void)
{
    uint8_t up[WS_MAX_PAYLOAD], cut[300], st[16], hello[16];
    for (int i = 0; i < WS_MAX_PAYLOAD; i++)
        up[i] = (uint8_t)(i * 7 + 3);
    for (int what = 0; what < 2; what++) {
        unsigned n = what ? frame(cut, WS_MSG_UPLOAD, up, WS_MAX_PAYLOAD) : frame(cut, WS_MSG_PLAY, up, 4);
        int bad = 0;
        for (unsigned k = 1; k < n; k++) {
            reset_app();
            now_ms = 1000;
            unsigned ns = frame(st, WS_MSG_STATUS, NULL, 0);
            uint8_t tag_st = tag;
            unsigned nh = frame(hello, WS_MSG_HELLO, NULL, 0);
            uint8_t tag_hello = tag;
            host_tx_reset();
            feed(cut, k);
            now_ms += 5;                      /* 5 ms later: well within the 20 ms */
            feed(st, ns);
            feed(hello, nh);
            now_ms += WS_RX_TIMEOUT_MS + 1;   /* nothing more comes: the main loop polls */
            ws_app_poll(&app, now_ms);
            /* both replies, in order, each echoing its tag */
            unsigned i = 0, got = 0;
            while (i + WS_FRAME_OVERHEAD <= host_tx_len) {
                uint8_t t = host_tx[i + 3], g = host_tx[i + 4];
                got += (got == 0 && t == WS_MSG_STATUS_REPLY && g == tag_st) ||
                       (got == 1 && t == WS_MSG_INFO && g == tag_hello);
                i += WS_FRAME_OVERHEAD + host_tx[i + 5];
            }
            bad += got != 2 || app.parser.frames != 2 || app.parser.crc_errors + app.parser.dropped > 1;
        }
        CHECK(bad == 0);
    }
}

static void test_requests(void)
{
    uint8_t rep[64], len;
    reset_app();
    CHECK(request(WS_MSG_HELLO, NULL, 0, rep, &len) == WS_MSG_INFO && len == WS_INFO_LEN);
    CHECK(rep[3] == 4 && rd16(rep + 4) == WS_CAPACITY && rd16(rep + 4) == WS_CONFIG_MAX_KEYFRAMES);
    CHECK(rd16(rep + 6) == 2 * WS_CAPACITY && rd16(rep + 8) >= WS_CAPACITY && WS_CAPACITY >= 100);
    CHECK(rd16(rep + 14) == ws_pulse_min[0] && rd16(rep + 28) == ws_pulse_max[3]);
    CHECK(request(0x33, NULL, 0, rep, NULL) == WS_MSG_NAK && rep[1] == WS_ERR_UNKNOWN_TYPE);
    CHECK(request(WS_MSG_PLAY, rep, 3, rep, NULL) == WS_MSG_NAK && rep[1] == WS_ERR_BAD_LENGTH);
    CHECK(play(1, 1, rep) == WS_MSG_NAK && rep[1] == WS_ERR_NO_SEQUENCE);
    CHECK(request(WS_MSG_STATUS, NULL, 0, rep, &len) == WS_MSG_STATUS_REPLY && len == WS_STATUS_LEN);
    CHECK(rep[0] == WS_STATE_HOLDING && rd16(rep + 22) == ws_home_pulse[0]);
}

static void run_frames(uint32_t from, uint32_t to, uint16_t out[][4])
{
    for (uint32_t f = from; f <= to; f++)
        ws_app_frame(&app, f, out[f - from]);
}

static uint16_t outbuf[4000][4];

/* Replies never wait for the transmitter: one that does not fit is dropped and counted, and the
 * request is carried out all the same (issue 12, item 1). */
static void test_tx_full(void)
{
    uint8_t f[32], rep[64], len;
    reset_app();
    host_tx_reset();
    host_tx_room = WS_FRAME_OVERHEAD + WS_STATUS_LEN - 1;   /* one byte short of a STATUS reply */
    feed(f, frame(f, WS_MSG_STATUS, NULL, 0));
    CHECK(host_tx_len == 0 && app.tx_dropped == 1);
    feed(f, frame(f, WS_MSG_HELLO, NULL, 0));               /* INFO is shorter: it fits */
    CHECK(host_tx_len == WS_FRAME_OVERHEAD + WS_INFO_LEN && app.tx_dropped == 1);
    make_seq(4, 100, 100);
    CHECK(upload(3, seq, 4, rep) == WS_MSG_ACK && play(3, 0, rep) == WS_MSG_ACK);
    host_tx_reset();
    host_tx_room = 0;
    feed(f, frame(f, WS_MSG_STOP, NULL, 0));                /* its ACK is dropped, it stops */
    CHECK(host_tx_len == 0 && app.tx_dropped == 2 && app.player.state == WS_STATE_HOLDING);
    CHECK(request(WS_MSG_STATUS, NULL, 0, rep, &len) == WS_MSG_STATUS_REPLY && len == WS_STATUS_LEN);
    CHECK(rd16(rep + 48) == 2 && rep[50] == host_reset_cause);
}

/* Every frame of a playback that was not armed on time is counted late, once. */
static void test_late_frames(void)
{
    uint8_t rep[64];
    reset_app();
    make_seq(10, 100, 200);
    CHECK(upload(4, seq, 10, rep) == WS_MSG_ACK);
    run_frames(1, 5, outbuf);
    CHECK(app.late_frames == 0);   /* holding: nothing counted */
    ws_app_frame(&app, 9, outbuf[0]);
    CHECK(app.late_frames == 0);
    CHECK(play(4, 1, rep) == WS_MSG_ACK);
    run_frames(10, 20, outbuf);
    CHECK(app.late_frames == 0);
    ws_app_frame(&app, 71, outbuf[0]);   /* 50 frames skipped (the main loop held up for 1 s) */
    CHECK(app.late_frames == 50);
    ws_app_frame_missed(&app);           /* ... and frame 71 came too late to be armed */
    CHECK(app.late_frames == 51);
    ws_app_frame(&app, 72, outbuf[0]);
    CHECK(app.late_frames == 51);
}

static void test_playback(void)
{
    uint8_t rep[64];
    reset_app();
    make_seq(12, 130, 97);   /* keyframes off the 20 ms grid */
    CHECK(upload(7, seq, 12, rep) == WS_MSG_ACK && rep[5] == 1);
    ws_app_frame(&app, 1, outbuf[0]);
    ws_app_frame(&app, 2, outbuf[0]);
    uint16_t start[4];
    memcpy(start, app.pulses, sizeof start);
    CHECK(play(9, 1, rep) == WS_MSG_NAK && rep[1] == WS_ERR_UNKNOWN_SEQUENCE);
    CHECK(play(7, 2, rep) == WS_MSG_ACK && rd32(rep + 1) == 3 && rd32(rep + 5) == seq[11].t);
    uint32_t d = seq[11].t, nframes = (2 * d) / 20 + 10;
    run_frames(3, 3 + nframes, outbuf);
    int bad = 0;
    for (uint32_t f = 0; f <= nframes; f++) {
        uint32_t t = f * 20;
        for (int j = 0; j < 4; j++) {
            uint16_t want;
            if (t >= 2 * d) want = seq[11].p[j];
            else if (t >= d) want = ref(seq, 12, seq[11].p, t - d, j);
            else want = ref(seq, 12, start, t, j);
            bad += outbuf[f][j] != want;
        }
    }
    CHECK(bad == 0);
    CHECK(app.player.state == WS_STATE_HOLDING);
    /* STOP holds the current pose mid-movement */
    CHECK(play(7, 0, rep) == WS_MSG_ACK);
    uint32_t s = rd32(rep + 1);
    run_frames(s, s + 20, outbuf);
    CHECK(request(WS_MSG_STOP, NULL, 0, rep, NULL) == WS_MSG_ACK);
    run_frames(s + 21, s + 60, outbuf + 21);
    CHECK(!memcmp(outbuf[20], outbuf[60], sizeof outbuf[0]) && !memcmp(outbuf[20], outbuf[40], sizeof outbuf[0]));
    /* t0 = 0: keyframe 0 at once */
    make_seq(3, 0, 100);
    CHECK(upload(8, seq, 3, rep) == WS_MSG_ACK);
    CHECK(play(8, 1, rep) == WS_MSG_ACK);
    s = rd32(rep + 1);
    run_frames(s, s + 20, outbuf);
    CHECK(!memcmp(outbuf[0], seq[0].p, 8) && !memcmp(outbuf[20], seq[2].p, 8) && outbuf[5][1] == ref(seq, 3, NULL, 100, 1));
}

static void test_validation(void)
{
    uint8_t rep[64];
    reset_app();
    make_seq(20, 100, 50);
    CHECK(upload(1, seq, 20, rep) == WS_MSG_ACK && rep[5] == 1);
    kf_t bad[20];
    memcpy(bad, seq, sizeof bad);
    bad[13].p[2] = ws_pulse_max[2] + 1;
    CHECK(upload(2, bad, 20, rep) == WS_MSG_NAK && rep[1] == WS_ERR_PULSE_LIMIT && rd16(rep + 2) == 13 && rep[4] == 2);
    memcpy(bad, seq, sizeof bad);
    bad[0].p[0] = ws_pulse_min[0] - 1;
    CHECK(upload(2, bad, 20, rep) == WS_MSG_NAK && rep[1] == WS_ERR_PULSE_LIMIT && rd16(rep + 2) == 0);
    memcpy(bad, seq, sizeof bad);
    bad[9].t = bad[8].t;
    CHECK(upload(2, bad, 20, rep) == WS_MSG_NAK && rep[1] == WS_ERR_BAD_TIME && rd16(rep + 2) == 9);
    memcpy(bad, seq, sizeof bad);
    bad[5].t = bad[4].t + 70000;
    CHECK(upload(2, bad, 20, rep) == WS_MSG_NAK && rep[1] == WS_ERR_BAD_TIME);
    make_seq(WS_CAPACITY + 1, 0, 10);
    CHECK(upload(3, seq, WS_CAPACITY + 1, rep) == WS_MSG_NAK && rep[1] == WS_ERR_TOO_MANY);
    /* none of that touched the stored sequence */
    CHECK(app.store.active.valid && app.store.active.id == 1 && app.store.active.n == 20);
    CHECK(play(1, 1, rep) == WS_MSG_ACK);
    /* chunks out of order, a wrong whole-sequence CRC */
    make_seq(20, 100, 50);
    uint8_t pl[WS_MAX_PAYLOAD];
    wr16(pl, 5); wr16(pl + 2, 20); wr16(pl + 4, 8); pl[6] = 8; wr16(pl + 7, 0);
    memset(pl + 9, 0, 96);
    CHECK(request(WS_MSG_UPLOAD, pl, 9 + 96, rep, NULL) == WS_MSG_NAK && rep[1] == WS_ERR_BAD_INDEX);
    wr16(pl + 4, 0); pl[6] = 1;
    wr32(pl + 9, 100);
    for (int j = 0; j < 4; j++) wr16(pl + 13 + 2 * j, ws_pulse_min[j]);
    wr16(pl + 2, 1);
    CHECK(request(WS_MSG_UPLOAD, pl, 9 + 12, rep, NULL) == WS_MSG_NAK && rep[1] == WS_ERR_SEQ_CRC);
    CHECK(app.store.active.id == 1 && app.store.active.valid);
}

static void test_double_buffer(void)
{
    uint8_t rep[64];
    reset_app();
    make_seq(WS_CAPACITY, 0, 20);
    CHECK(upload(1, seq, WS_CAPACITY, rep) == WS_MSG_ACK);
    CHECK(play(1, 0, rep) == WS_MSG_ACK);
    /* while 1 plays, 2 is staged beside it; committed, 1 keeps playing from its region */
    make_seq(70, 0, 30);
    CHECK(upload(2, seq, 70, rep) == WS_MSG_ACK && rep[5] == 1);
    CHECK(app.store.active.id == 2 && app.player.slot.id == 1);
    /* a third sequence can overwrite neither the one playing nor the stored one: BUSY */
    make_seq(WS_CAPACITY, 0, 30);
    CHECK(upload(3, seq, WS_CAPACITY, rep) == WS_MSG_NAK && rep[1] == WS_ERR_BUSY);
    CHECK(app.store.active.id == 2 && app.store.active.valid && app.store.active.n == 70);
    CHECK(request(WS_MSG_STOP, NULL, 0, rep, NULL) == WS_MSG_ACK);
    CHECK(upload(3, seq, WS_CAPACITY, rep) == WS_MSG_ACK && rep[5] == 1);
    CHECK(app.store.active.id == 3 && app.store.active.n == WS_CAPACITY);
    uint16_t dt, p[4];
    ws_store_get(&app.store, &app.store.active, WS_CAPACITY - 1, &dt, p);
    CHECK(!memcmp(p, seq[WS_CAPACITY - 1].p, 8) && dt == 30);
}

/* Send chunks [from, to) of an upload of n keyframes; returns the last reply type. */
static uint8_t upload_part(uint16_t id, const kf_t *k, uint16_t n, uint16_t from, uint16_t to, uint8_t *reply)
{
    static uint8_t wire[200 * 12];
    for (uint16_t i = 0; i < n; i++) {
        wr32(wire + 12 * i, k[i].t);
        for (int j = 0; j < 4; j++)
            wr16(wire + 12 * i + 4 + 2 * j, k[i].p[j]);
    }
    uint16_t crc = ws_crc16(WS_CRC_INIT, wire, 12 * n);
    uint8_t type = 0;
    for (uint16_t first = from; first < to; first += WS_MAX_CHUNK) {
        uint8_t pl[WS_MAX_PAYLOAD], c = (uint8_t)(to - first < WS_MAX_CHUNK ? to - first : WS_MAX_CHUNK);
        wr16(pl, id); wr16(pl + 2, n); wr16(pl + 4, first); pl[6] = c; wr16(pl + 7, crc);
        memcpy(pl + 9, wire + 12 * first, 12 * c);
        type = request(WS_MSG_UPLOAD, pl, (uint8_t)(9 + 12 * c), reply, NULL);
        if (type != WS_MSG_ACK)
            return type;
    }
    return type;
}

/* The stored sequence, and the pulses it plays, are those of `k` (n keyframes, id). */
static int stored_is(uint16_t id, const kf_t *k, uint16_t n)
{
    const ws_slot_t *a = &app.store.active;
    if (!a->valid || a->id != id || a->n != n)
        return 0;
    uint32_t t = 0;
    for (uint16_t i = 0; i < n; i++) {
        uint16_t dt, p[4];
        ws_store_get(&app.store, a, i, &dt, p);
        t += dt;
        if (t != k[i].t || memcmp(p, k[i].p, sizeof p))
            return 0;
    }
    return 1;
}

/* Strict replacement at the largest size: a stored WS_CAPACITY-keyframe sequence survives every
 * failed or aborted WS_CAPACITY-keyframe upload, playing or not, and only the completed upload
 * replaces it. */
static void test_strict_replace_max(void)
{
    static kf_t a[WS_CAPACITY], b[WS_CAPACITY];
    uint8_t rep[64];
    const uint16_t n = WS_CAPACITY, half = (uint16_t)(WS_CAPACITY / 2 / WS_MAX_CHUNK * WS_MAX_CHUNK);
    for (int playing = 0; playing < 2; playing++) {
        reset_app();
        make_seq(n, 40, 20);
        memcpy(a, seq, sizeof a);
        make_seq(n, 10, 33);
        for (uint16_t i = 0; i < n; i++)
            for (int j = 0; j < 4; j++)   /* other pulses than a's */
                seq[i].p[j] = (uint16_t)(ws_pulse_max[j] - (seq[i].p[j] - ws_pulse_min[j]));
        memcpy(b, seq, sizeof b);
        CHECK(upload(1, a, n, rep) == WS_MSG_ACK && rep[5] == 1);
        if (playing)
            CHECK(play(1, 0, rep) == WS_MSG_ACK);
        uint32_t f = app.computed_for;
        run_frames(f + 1, f + 3, outbuf);
        /* 1. aborted half way (the host went away): a stays, and plays */
        CHECK(upload_part(2, b, n, 0, half, rep) == WS_MSG_ACK && rep[5] == 0 && rd16(rep + 3) == half);
        CHECK(app.store.staging.valid && app.store.staging.n == half);
        CHECK(stored_is(1, a, n));
        /* 2. a restart of the upload that ends on bad content (a pulse past its limit) */
        memcpy(seq, b, sizeof b);
        seq[n - 2].p[1] = ws_pulse_max[1] + 1;
        CHECK(upload(2, seq, n, rep) == WS_MSG_NAK && rep[1] == WS_ERR_PULSE_LIMIT && rd16(rep + 2) == n - 2);
        CHECK(!app.store.staging.valid && stored_is(1, a, n));
        /* 3. times not increasing in the last chunk */
        memcpy(seq, b, sizeof b);
        seq[n - 1].t = seq[n - 2].t;
        CHECK(upload(2, seq, n, rep) == WS_MSG_NAK && rep[1] == WS_ERR_BAD_TIME && rd16(rep + 2) == n - 1);
        CHECK(stored_is(1, a, n));
        /* 4. all chunks good, the whole-sequence CRC wrong (a chunk of another upload mixed in) */
        memcpy(seq, b, sizeof b);
        seq[3].p[0] ^= 1;
        CHECK(upload_part(2, b, n, 0, WS_MAX_CHUNK, rep) == WS_MSG_ACK);
        CHECK(upload_part(2, seq, n, WS_MAX_CHUNK, n, rep) == WS_MSG_NAK);   /* its seq_crc differs */
        CHECK(rep[1] == WS_ERR_BAD_INDEX && rd16(rep + 2) == 0 && stored_is(1, a, n));
        /* b's records with a wrong seq_crc in every header: all chunks taken, refused at the end */
        {
            uint8_t pl[WS_MAX_PAYLOAD];
            static uint8_t wire[WS_CAPACITY * 12];
            for (uint16_t i = 0; i < n; i++) {
                wr32(wire + 12 * i, b[i].t);
                for (int j = 0; j < 4; j++) wr16(wire + 12 * i + 4 + 2 * j, b[i].p[j]);
            }
            uint16_t crc = ws_crc16(WS_CRC_INIT, wire, 12 * n);
            uint8_t type = 0;
            for (uint16_t first = 0; first < n; first += WS_MAX_CHUNK) {
                uint8_t c = (uint8_t)(n - first < WS_MAX_CHUNK ? n - first : WS_MAX_CHUNK);
                wr16(pl, 2); wr16(pl + 2, n); wr16(pl + 4, first); pl[6] = c; wr16(pl + 7, (uint16_t)(crc ^ 0x0100));
                memcpy(pl + 9, wire + 12 * first, 12 * c);
                type = request(WS_MSG_UPLOAD, pl, (uint8_t)(9 + 12 * c), rep, NULL);
                if (type != WS_MSG_ACK)
                    break;
            }
            CHECK(type == WS_MSG_NAK && rep[1] == WS_ERR_SEQ_CRC && stored_is(1, a, n));
        }
        /* 5. PLAY of the half-uploaded id is refused; the stored one still plays */
        CHECK(upload_part(2, b, n, 0, n - 1, rep) == WS_MSG_ACK && rep[5] == 0);
        CHECK(play(2, 1, rep) == WS_MSG_NAK && rep[1] == WS_ERR_UNKNOWN_SEQUENCE && rd16(rep + 2) == 1);
        CHECK(stored_is(1, a, n) && app.store.staging.n == n - 1);
        if (playing) {   /* it has been playing a all along */
            CHECK(app.player.state == WS_STATE_PLAYING && app.player.slot.id == 1);
        } else {
            CHECK(play(1, 1, rep) == WS_MSG_ACK);
            uint32_t s0 = rd32(rep + 1);
            run_frames(s0, s0 + 4, outbuf);
            CHECK(outbuf[4][2] == ref(a, n, app.player.start, 80, 2));
        }
        f = app.computed_for;
        run_frames(f + 1, f + 3, outbuf);
        /* 6. the last chunk completes it: now (and only now) b replaces a */
        CHECK(upload_part(2, b, n, n - 1, n, rep) == WS_MSG_ACK && rep[5] == 1);
        CHECK(stored_is(2, b, n) && !app.store.staging.valid);
        CHECK(request(WS_MSG_STOP, NULL, 0, rep, NULL) == WS_MSG_ACK);
        CHECK(play(2, 1, rep) == WS_MSG_ACK && rd32(rep + 5) == b[n - 1].t);
    }
}

/* The "last chunk again" shortcut ACKs a commit only for the stored sequence itself: same id, count,
 * whole-sequence CRC and records (issue 12, item 2). */
static void test_no_false_commit(void)
{
    static kf_t a[16], b[16];
    uint8_t rep[64];
    reset_app();
    make_seq(16, 100, 100);
    memcpy(a, seq, sizeof a);
    for (int i = 0; i < 16; i++)
        for (int j = 0; j < 4; j++)
            b[i].p[j] = (uint16_t)(ws_pulse_max[j] - (a[i].p[j] - ws_pulse_min[j]));
    for (int i = 0; i < 16; i++)
        b[i].t = a[i].t + 10;
    CHECK(upload(7, a, 16, rep) == WS_MSG_ACK && rep[5] == 1);
    /* another sequence with the same id and count: its chunk 0 lost, its last chunk is no commit */
    CHECK(upload_part(7, b, 16, 8, 16, rep) == WS_MSG_NAK && rep[1] == WS_ERR_BAD_INDEX && rd16(rep + 2) == 0);
    CHECK(stored_is(7, a, 16));
    /* ... not even with a's seq_crc in its header (records differ) */
    {
        uint8_t pl[WS_MAX_PAYLOAD];
        static uint8_t wire[16 * 12];
        for (uint16_t i = 0; i < 16; i++) {
            wr32(wire + 12 * i, a[i].t);
            for (int j = 0; j < 4; j++) wr16(wire + 12 * i + 4 + 2 * j, a[i].p[j]);
        }
        wr16(pl, 7); wr16(pl + 2, 16); wr16(pl + 4, 8); pl[6] = 8;
        wr16(pl + 7, ws_crc16(WS_CRC_INIT, wire, sizeof wire));
        memcpy(pl + 9, wire + 12 * 8, 12 * 8);
        pl[9 + 12 * 7 + 4] ^= 1;   /* one pulse of the last record off by 1 us */
        CHECK(request(WS_MSG_UPLOAD, pl, 9 + 96, rep, NULL) == WS_MSG_NAK && rep[1] == WS_ERR_BAD_INDEX);
        pl[9 + 12 * 7 + 4] ^= 1;   /* a's own last chunk again (its ACK was lost): ACKed as committed */
        CHECK(request(WS_MSG_UPLOAD, pl, 9 + 96, rep, NULL) == WS_MSG_ACK && rep[5] == 1 && rd16(rep + 3) == 16);
    }
    /* the whole of b replaces a */
    CHECK(upload(7, b, 16, rep) == WS_MSG_ACK && rep[5] == 1 && stored_is(7, b, 16));
    CHECK(app.store.active_crc == ws_store_wire_crc(&app.store, &app.store.active));
    /* after a boot from the EEPROM the stored sequence's CRC is known as well */
    memset(host_eeprom, 0xFF, sizeof host_eeprom);
    uint8_t save[3] = {0, 1, 0};
    CHECK(request(WS_MSG_SAVE, save, 3, rep, NULL) == WS_MSG_ACK);
    uint16_t crc = app.store.active_crc;
    reset_app();
    CHECK(stored_is(7, b, 16) && app.store.active_crc == crc);
    CHECK(upload_part(7, b, 16, 8, 16, rep) == WS_MSG_ACK && rep[5] == 1);
    CHECK(upload_part(7, a, 16, 8, 16, rep) == WS_MSG_NAK && stored_is(7, b, 16));
}

static void test_eeprom(void)
{
    uint8_t rep[64];
    memset(host_eeprom, 0xFF, sizeof host_eeprom);
    reset_app();
    CHECK(!(app.flags & WS_FLAG_EEPROM));
    make_seq(WS_CONFIG_MAX_KEYFRAMES, 40, 25);
    CHECK(upload(42, seq, WS_CONFIG_MAX_KEYFRAMES, rep) == WS_MSG_ACK);
    uint8_t save[3] = {1, 3, 0};
    CHECK(request(WS_MSG_SAVE, save, 3, rep, NULL) == WS_MSG_ACK);
    reset_app();   /* power cycle: plays at boot, 3 times */
    CHECK(app.store.active.valid && app.store.active.id == 42 && app.player.state == WS_STATE_PLAYING);
    CHECK(app.player.repeat == 3 && app.player.start_frame == 1);
    ws_app_frame(&app, 3, outbuf[0]);
    CHECK(outbuf[0][2] == ref(seq, WS_CONFIG_MAX_KEYFRAMES, ws_home_pulse, 40, 2));
    host_eeprom[100] ^= 1;   /* a corrupted EEPROM is not played */
    reset_app();
    CHECK(!app.store.active.valid && app.player.state == WS_STATE_HOLDING);
    save[0] = 4;
    CHECK(request(WS_MSG_SAVE, save, 3, rep, NULL) == WS_MSG_NAK && rep[1] == WS_ERR_BAD_ARGUMENT);
}

/* A calibration record: per servo pulse_min, pulse_max, home, pulse_a, pulse_b, angle_a, angle_b. */
static void cal_servo(uint8_t *r, uint16_t lo, uint16_t hi, uint16_t home, uint16_t pa, uint16_t pb,
                      int32_t aa, int32_t ab)
{
    wr16(r, lo); wr16(r + 2, hi); wr16(r + 4, home); wr16(r + 6, pa); wr16(r + 8, pb);
    wr32(r + 10, (uint32_t)aa); wr32(r + 14, (uint32_t)ab);
}

static void cal_record(uint8_t *pl, uint8_t flags)
{
    pl[0] = flags;
    cal_servo(pl + 1, 1000, 1700, 1700, 1700, 1000, 0, -785398);
    cal_servo(pl + 19, 1400, 2100, 1400, 1400, 2100, 0, 785398);
    cal_servo(pl + 37, 1300, 2300, 1300, 1300, 2300, 0, -785398);
    cal_servo(pl + 55, 900, 1500, 1500, 1500, 900, 0, 785398);
}

static uint8_t info_source(void)
{
    uint8_t rep[64], len;
    CHECK(request(WS_MSG_HELLO, NULL, 0, rep, &len) == WS_MSG_INFO && len == WS_INFO_LEN);
    return rep[30];
}

static uint8_t cal_jog(uint8_t servo, uint16_t pulse, uint8_t *rep)
{
    uint8_t pl[3] = {servo, (uint8_t)pulse, (uint8_t)(pulse >> 8)};
    return request(WS_MSG_CAL_JOG, pl, 3, rep, NULL);
}

static void test_calibration(void)
{
    uint8_t rep[64], len, pl[WS_CAL_STORE_LEN];
    uint16_t out[4];
    memset(host_eeprom, 0xFF, sizeof host_eeprom);
    reset_app();
    CHECK(info_source() == WS_CAL_DEFAULT && !(app.flags & (WS_FLAG_CAL_EEPROM | WS_FLAG_CAL_CORRUPT)));
    CHECK(WS_EEPROM_HEADER + WS_EEPROM_CAPACITY * WS_KF_BYTES <= WS_CAL_ADDR);   /* below the record */
    /* jogging needs calibration mode */
    CHECK(cal_jog(1, 2400, rep) == WS_MSG_NAK && rep[1] == WS_ERR_NOT_CALIBRATING);
    make_seq(4, 100, 100);
    CHECK(upload(3, seq, 4, rep) == WS_MSG_ACK);
    CHECK(request(WS_MSG_CAL_ENTER, NULL, 0, rep, &len) == WS_MSG_ACK && len == WS_ACK_CAL_LEN);
    CHECK(rep[0] == WS_MSG_CAL_ENTER && rep[1] == 1 && rd32(rep + 2) == app.computed_for + 1);
    CHECK(request(WS_MSG_STATUS, NULL, 0, rep, NULL) == WS_MSG_STATUS_REPLY && (rep[1] & WS_FLAG_CALIBRATING));
    /* one servo at a raw pulse outside its limits, inside 500-2500; the others hold */
    CHECK(cal_jog(1, 2400, rep) == WS_MSG_ACK && rep[0] == WS_MSG_CAL_JOG && rep[1] == 1);
    ws_app_frame(&app, 1, out);
    CHECK(out[1] == 2400 && out[0] == ws_home_pulse[0] && out[2] == ws_home_pulse[2] && out[3] == ws_home_pulse[3]);
    CHECK(cal_jog(1, 2501, rep) == WS_MSG_NAK && rep[1] == WS_ERR_PULSE_LIMIT && rd16(rep + 2) == 2501 && rep[4] == 1);
    CHECK(cal_jog(2, 499, rep) == WS_MSG_NAK && rep[1] == WS_ERR_PULSE_LIMIT && rep[4] == 2);
    CHECK(cal_jog(4, 1500, rep) == WS_MSG_NAK && rep[1] == WS_ERR_BAD_ARGUMENT && rd16(rep + 2) == 4);
    CHECK(request(WS_MSG_CAL_JOG, pl, 2, rep, NULL) == WS_MSG_NAK && rep[1] == WS_ERR_BAD_LENGTH);
    ws_app_frame(&app, 2, out);
    CHECK(out[1] == 2400);   /* refused jogs changed nothing */
    CHECK(cal_jog(0, 500, rep) == WS_MSG_ACK);
    ws_app_frame(&app, 3, out);
    CHECK(out[0] == 500 && out[1] == ws_home_pulse[1]);   /* servo 1 back: one servo at a time */
    /* playback is refused while calibrating */
    CHECK(play(3, 1, rep) == WS_MSG_NAK && rep[1] == WS_ERR_CALIBRATING);
    CHECK(app.player.state == WS_STATE_HOLDING);
    /* leaving: the normal limits again */
    CHECK(request(WS_MSG_CAL_EXIT, NULL, 0, rep, &len) == WS_MSG_ACK && len == WS_ACK_CAL_LEN && rep[1] == 0);
    ws_app_frame(&app, 4, out);
    CHECK(out[0] == ws_home_pulse[0] && out[0] >= ws_pulse_min[0] && !(app.flags & WS_FLAG_CALIBRATING));
    CHECK(cal_jog(0, 600, rep) == WS_MSG_NAK && rep[1] == WS_ERR_NOT_CALIBRATING);
    /* the timeout: WS_CAL_TIMEOUT_MS after the last ENTER/JOG */
    CHECK(request(WS_MSG_CAL_ENTER, NULL, 0, rep, NULL) == WS_MSG_ACK);
    CHECK(cal_jog(3, 2500, rep) == WS_MSG_ACK);
    uint32_t until = app.computed_for + 1 + WS_CAL_TIMEOUT_MS / WS_FRAME_MS;
    for (uint32_t f = app.computed_for + 1; f < until; f++) {
        ws_app_frame(&app, f, out);
        if (out[3] != 2500)
            break;
    }
    CHECK(app.computed_for == until - 1 && out[3] == 2500 && (app.flags & WS_FLAG_CALIBRATING));
    ws_app_frame(&app, until, out);
    CHECK(out[3] == ws_home_pulse[3] && !(app.flags & WS_FLAG_CALIBRATING));
    /* a jog renews the timeout; CAL_ENTER while playing is BUSY */
    CHECK(request(WS_MSG_CAL_ENTER, NULL, 0, rep, NULL) == WS_MSG_ACK && cal_jog(3, 2000, rep) == WS_MSG_ACK);
    run_frames(app.computed_for + 1, app.computed_for + 200, outbuf);
    CHECK(cal_jog(3, 2001, rep) == WS_MSG_ACK);
    run_frames(app.computed_for + 1, app.computed_for + 200, outbuf);
    CHECK((app.flags & WS_FLAG_CALIBRATING) && outbuf[199][3] == 2001);
    /* a reset leaves it */
    reset_app();
    CHECK(!(app.flags & WS_FLAG_CALIBRATING));
    ws_app_frame(&app, 1, out);
    CHECK(out[3] == ws_home_pulse[3]);
    CHECK(upload(3, seq, 4, rep) == WS_MSG_ACK && play(3, 0, rep) == WS_MSG_ACK);
    CHECK(request(WS_MSG_CAL_ENTER, NULL, 0, rep, NULL) == WS_MSG_NAK && rep[1] == WS_ERR_BUSY);
    cal_record(pl, 0);
    CHECK(request(WS_MSG_CAL_STORE, pl, WS_CAL_STORE_LEN, rep, NULL) == WS_MSG_NAK && rep[1] == WS_ERR_BUSY);
    CHECK(request(WS_MSG_STOP, NULL, 0, rep, NULL) == WS_MSG_ACK);

    /* CAL_READ of the compiled default */
    CHECK(request(WS_MSG_CAL_READ, (const uint8_t *)"\x01", 1, rep, &len) == WS_MSG_CAL_REPLY && len == WS_CAL_REPLY_LEN);
    CHECK(rep[0] == 1 && rep[1] == WS_CAL_DEFAULT && rd16(rep + 2) == ws_default_pulse_min[1]);
    CHECK(rd16(rep + 4) == ws_default_pulse_max[1] && rd16(rep + 6) == ws_home_pulse[1]);
    CHECK(request(WS_MSG_CAL_READ, (const uint8_t *)"\x04", 1, rep, NULL) == WS_MSG_NAK && rep[1] == WS_ERR_BAD_ARGUMENT);

    /* records the chip refuses, field by field; the EEPROM is not touched */
    static const struct { uint8_t at, field; uint16_t v; } bad[] = {
        {0, WS_CALF_PULSE_MIN, 499}, {2, WS_CALF_PULSE_MAX, 2501}, {2, WS_CALF_PULSE_MAX, 1000},
        {0, WS_CALF_RANGE, 600}, {4, WS_CALF_HOME, 1701}, {6, WS_CALF_PULSE_A, 2600}, {8, WS_CALF_PULSE_B, 400},
        {8, WS_CALF_POINTS, 1700},
    };
    uint8_t ee_before[WS_CAL_EE_LEN];
    memcpy(ee_before, host_eeprom + WS_CAL_ADDR, sizeof ee_before);
    for (unsigned i = 0; i < sizeof bad / sizeof bad[0]; i++)
        for (uint8_t s = 0; s < 4; s++) {
            cal_record(pl, 0);
            if (bad[i].field == WS_CALF_RANGE) {   /* a range of 1024 us */
                wr16(pl + 1 + 18 * s, 500);
                wr16(pl + 1 + 18 * s + 2, 1524);
            } else if (bad[i].field == WS_CALF_PULSE_MAX && bad[i].v == 1000) {   /* max = min */
                wr16(pl + 1 + 18 * s + 2, rd16(pl + 1 + 18 * s));
            } else
                wr16(pl + 1 + 18 * s + bad[i].at, bad[i].v);
            if (bad[i].field == WS_CALF_HOME && s)
                wr16(pl + 1 + 18 * s + 4, rd16(pl + 1 + 18 * s + 2) + 1);
            if (bad[i].field == WS_CALF_POINTS)
                wr16(pl + 1 + 18 * s + 8, rd16(pl + 1 + 18 * s + 6));
            CHECK(request(WS_MSG_CAL_STORE, pl, WS_CAL_STORE_LEN, rep, NULL) == WS_MSG_NAK);
            CHECK(rep[1] == WS_ERR_BAD_CALIBRATION && rd16(rep + 2) == bad[i].field && rep[4] == s);
        }
    cal_record(pl, 0);
    wr32(pl + 1 + 18 * 2 + 14, 0);   /* angle_b = angle_a */
    CHECK(request(WS_MSG_CAL_STORE, pl, WS_CAL_STORE_LEN, rep, NULL) == WS_MSG_NAK && rd16(rep + 2) == WS_CALF_POINTS);
    cal_record(pl, 0);
    wr32(pl + 1 + 18 * 3 + 10, (uint32_t)-3141594);
    CHECK(request(WS_MSG_CAL_STORE, pl, WS_CAL_STORE_LEN, rep, NULL) == WS_MSG_NAK && rd16(rep + 2) == WS_CALF_ANGLE && rep[4] == 3);
    cal_record(pl, 2);
    CHECK(request(WS_MSG_CAL_STORE, pl, WS_CAL_STORE_LEN, rep, NULL) == WS_MSG_NAK && rep[1] == WS_ERR_BAD_ARGUMENT);
    CHECK(!memcmp(ee_before, host_eeprom + WS_CAL_ADDR, sizeof ee_before));
    CHECK(ws_pulse_min[0] == ws_default_pulse_min[0] && app.store.active.valid);

    /* a valid record: stored, read back, in force at once; the RAM sequence (other limits) dropped */
    uint8_t save[3] = {1, 1, 0};
    CHECK(request(WS_MSG_SAVE, save, 3, rep, NULL) == WS_MSG_ACK);   /* saved under the default */
    cal_record(pl, 0);
    CHECK(request(WS_MSG_CAL_STORE, pl, WS_CAL_STORE_LEN, rep, &len) == WS_MSG_ACK && len == WS_ACK_CAL_STORE_LEN);
    CHECK(rep[0] == WS_MSG_CAL_STORE && rep[1] == WS_CAL_EEPROM);
    CHECK(ws_pulse_min[0] == 1000 && ws_pulse_max[2] == 2300 && ws_pulse_min[3] == 900);
    CHECK(!app.store.active.valid && !(app.flags & WS_FLAG_EEPROM));
    CHECK(info_source() == WS_CAL_EEPROM);
    CHECK(request(WS_MSG_HELLO, NULL, 0, rep, NULL) == WS_MSG_INFO && rd16(rep + 14) == 1000 && rd16(rep + 26) == 2300);
    CHECK(request(WS_MSG_CAL_READ, (const uint8_t *)"\x02", 1, rep, NULL) == WS_MSG_CAL_REPLY);
    CHECK(rep[0] == 2 && rep[1] == WS_CAL_EEPROM && !memcmp(rep + 2, pl + 1 + 36, WS_CAL_SERVO_LEN));
    /* uploads are checked against the new limits, playback clamps to them */
    kf_t k[2] = {{100, {1000, 2100, 2300, 900}}, {200, {1700, 1400, 1300, 1500}}};
    CHECK(upload(5, k, 2, rep) == WS_MSG_ACK && play(5, 1, rep) == WS_MSG_ACK);
    uint32_t f0 = rd32(rep + 1);
    uint32_t from = app.computed_for + 1;
    run_frames(from, f0 + 20, outbuf);
    CHECK(!memcmp(outbuf[f0 + 5 - from], k[0].p, 8));   /* t = 100 ms: keyframe 0, outside the old limits */
    ws_app_frame(&app, f0 + 21, out);
    CHECK(out[0] == 1700 && out[1] == 1400 && out[2] == 1300 && out[3] == 1500);
    k[0].p[2] = 2301;
    CHECK(upload(6, k, 2, rep) == WS_MSG_NAK && rep[1] == WS_ERR_PULSE_LIMIT && rep[4] == 2);
    k[0].p[2] = 2300;
    /* a reset (power cycle): the stored calibration is used, its home pose first; the sequence saved
     * under the default limits is not read with the new ones */
    reset_app();
    CHECK(info_source() == WS_CAL_EEPROM && (app.flags & WS_FLAG_CAL_EEPROM) && !app.store.active.valid);
    CHECK(ws_pulse_min[0] == 1000 && ws_pulse_max[3] == 1500);
    ws_app_frame(&app, 1, out);
    CHECK(out[0] == 1700 && out[1] == 1400 && out[2] == 1300 && out[3] == 1500);
    CHECK(upload(5, k, 2, rep) == WS_MSG_ACK && request(WS_MSG_SAVE, save, 3, rep, NULL) == WS_MSG_ACK);
    reset_app();   /* saved under the calibration in force: it plays at boot, at the new pulses */
    CHECK(app.store.active.valid && app.player.state == WS_STATE_PLAYING);
    run_frames(1, 12, outbuf);
    CHECK(outbuf[11][0] == 1700 && outbuf[5][0] == 1000 && outbuf[5][2] == 2300);   /* frame 6: t = 100 ms */
    /* a corrupt record: the compiled default, and INFO says so */
    host_eeprom[WS_CAL_ADDR + 20] ^= 0x10;
    reset_app();
    CHECK(info_source() == WS_CAL_DEFAULT_CORRUPT && (app.flags & WS_FLAG_CAL_CORRUPT));
    CHECK(ws_pulse_min[0] == ws_default_pulse_min[0] && ws_pulse_max[3] == ws_default_pulse_max[3]);
    CHECK(!app.store.active.valid);   /* (the sequence saved under the EEPROM's limits stays unread) */
    CHECK(request(WS_MSG_CAL_READ, (const uint8_t *)"\x00", 1, rep, NULL) == WS_MSG_CAL_REPLY);
    CHECK(rep[1] == WS_CAL_DEFAULT_CORRUPT && rd16(rep + 2) == ws_default_pulse_min[0]);
    host_eeprom[WS_CAL_ADDR + 20] ^= 0x10;
    host_eeprom[WS_CAL_ADDR + 4 + WS_CAL_RECORD_LEN] ^= 1;   /* the CRC itself */
    reset_app();
    CHECK(info_source() == WS_CAL_DEFAULT_CORRUPT);
    host_eeprom[WS_CAL_ADDR + 4 + WS_CAL_RECORD_LEN] ^= 1;
    reset_app();
    CHECK(info_source() == WS_CAL_EEPROM && app.store.active.valid);
    /* storing a valid one again clears "corrupt"; CAL_STORE_DEFAULT goes back to the compiled default */
    pl[0] = WS_CAL_STORE_DEFAULT;
    CHECK(request(WS_MSG_STOP, NULL, 0, rep, NULL) == WS_MSG_ACK);
    CHECK(request(WS_MSG_CAL_STORE, pl, WS_CAL_STORE_LEN, rep, NULL) == WS_MSG_ACK && rep[1] == WS_CAL_DEFAULT);
    CHECK(ws_pulse_min[0] == ws_default_pulse_min[0] && !app.store.active.valid);
    reset_app();
    CHECK(info_source() == WS_CAL_DEFAULT && ws_pulse_max[2] == ws_default_pulse_max[2]);
    memset(host_eeprom, 0xFF, sizeof host_eeprom);
    reset_app();
}

int main(void)
{
    test_crc();
    test_pack();
    test_parser();
    test_resync();
    test_requests();
    test_tx_full();
    test_late_frames();
    test_playback();
    test_validation();
    test_double_buffer();
    test_strict_replace_max();
    test_no_false_commit();
    test_eeprom();
    test_calibration();
    printf("%d checks, %d failures\n", checks, failures);
    return failures != 0;
}
