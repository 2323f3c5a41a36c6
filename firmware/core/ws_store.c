#include "ws_store.h"
#include "ws_crc.h"

const WS_FLASH uint16_t ws_default_pulse_min[WS_SERVO_COUNT] = WS_PULSE_MIN_INIT;
const WS_FLASH uint16_t ws_default_pulse_max[WS_SERVO_COUNT] = WS_PULSE_MAX_INIT;
uint16_t ws_pulse_min[WS_SERVO_COUNT] = WS_PULSE_MIN_INIT;
uint16_t ws_pulse_max[WS_SERVO_COUNT] = WS_PULSE_MAX_INIT;

typedef char ws_assert_offsets_fit[(WS_PULSE_RANGE_MAX <= 1023) ? 1 : -1];   /* 10-bit offsets */
typedef char ws_assert_four_servos[(WS_SERVO_COUNT == 4) ? 1 : -1];         /* packing below */

static uint16_t rd16(const uint8_t *p) { return (uint16_t)(p[0] | ((uint16_t)p[1] << 8)); }
static uint32_t rd32(const uint8_t *p) { return rd16(p) | ((uint32_t)rd16(p + 2) << 16); }

void ws_store_init(ws_store_t *s)
{
    s->active.valid = 0;
    s->staging.valid = 0;
}

/* The four 10-bit offsets o0..o3 into bytes 2-6. */
static void pack_offsets(uint8_t *d, uint16_t dt, uint16_t o0, uint16_t o1, uint16_t o2, uint16_t o3)
{
    d[0] = (uint8_t)dt;
    d[1] = (uint8_t)(dt >> 8);
    d[2] = (uint8_t)o0;
    d[3] = (uint8_t)((o0 >> 8) | (o1 << 2));
    d[4] = (uint8_t)((o1 >> 6) | (o2 << 4));
    d[5] = (uint8_t)((o2 >> 4) | (o3 << 6));
    d[6] = (uint8_t)(o3 >> 2);
}

#define OFS(p, i) ((uint16_t)((p) - ws_pulse_min[i]) & 0x3FF)

void ws_kf_pack(uint8_t *d, uint16_t dt, const uint16_t pulse[WS_SERVO_COUNT])
{
    pack_offsets(d, dt, OFS(pulse[0], 0), OFS(pulse[1], 1), OFS(pulse[2], 2), OFS(pulse[3], 3));
}

/* A wire record's pulses (u16 LE x 4 at w), straight from the payload: no copy on the stack. */
static void pack_wire(uint8_t *d, uint16_t dt, const uint8_t *w)
{
    pack_offsets(d, dt, OFS(rd16(w), 0), OFS(rd16(w + 2), 1), OFS(rd16(w + 4), 2), OFS(rd16(w + 6), 3));
}

void ws_kf_unpack(const uint8_t *d, uint16_t *dt, uint16_t pulse[WS_SERVO_COUNT])
{
    *dt = rd16(d);
    pulse[0] = ws_pulse_min[0] + (uint16_t)(d[2] | ((uint16_t)(d[3] & 0x03) << 8));
    pulse[1] = ws_pulse_min[1] + (uint16_t)((d[3] >> 2) | ((uint16_t)(d[4] & 0x0F) << 6));
    pulse[2] = ws_pulse_min[2] + (uint16_t)((d[4] >> 4) | ((uint16_t)(d[5] & 0x3F) << 4));
    pulse[3] = ws_pulse_min[3] + (uint16_t)((d[5] >> 6) | ((uint16_t)d[6] << 2));
}

void ws_store_get(const ws_store_t *s, const ws_slot_t *slot, uint16_t k, uint16_t *dt,
                  uint16_t pulse[WS_SERVO_COUNT])
{
    ws_kf_unpack(&s->arena[(uint16_t)(slot->base + k) * WS_KF_BYTES], dt, pulse);
}

/* Keyframe k of a slot as its 12-byte wire record (time since t = 0, then the pulses). */
static void wire_record(const ws_store_t *s, const ws_slot_t *slot, uint16_t k, uint32_t t, uint8_t *w)
{
    uint16_t dt, p[WS_SERVO_COUNT];
    ws_store_get(s, slot, k, &dt, p);
    t += dt;
    for (uint8_t i = 0; i < 4; i++)
        w[i] = (uint8_t)(t >> (8 * i));
    for (uint8_t i = 0; i < WS_SERVO_COUNT; i++) {
        w[4 + 2 * i] = (uint8_t)p[i];
        w[5 + 2 * i] = (uint8_t)(p[i] >> 8);
    }
}

uint16_t ws_store_wire_crc(const ws_store_t *s, const ws_slot_t *slot)
{
    uint16_t crc = WS_CRC_INIT;
    uint32_t t = 0;
    for (uint16_t k = 0; k < slot->n; k++) {
        uint8_t w[WS_KEYFRAME_WIRE_LEN];
        wire_record(s, slot, k, t, w);
        t = rd32(w);
        crc = ws_crc16(crc, w, WS_KEYFRAME_WIRE_LEN);
    }
    return crc;
}

uint8_t ws_store_is_last_chunk(const ws_store_t *s, const uint8_t *pl, uint8_t len)
{
    const ws_slot_t *a = &s->active;
    uint16_t first = rd16(pl + 4);
    if (len < WS_UPLOAD_HEADER_LEN || !pl[6] || pl[6] > WS_MAX_CHUNK ||
        len != WS_UPLOAD_HEADER_LEN + pl[6] * WS_KEYFRAME_WIRE_LEN || !first || s->staging.valid)
        return 0;
    if (!a->valid || a->id != rd16(pl) || a->n != rd16(pl + 2) || s->active_crc != rd16(pl + 7) ||
        first + pl[6] != a->n)
        return 0;
    uint32_t t = 0;
    const uint8_t *w = pl + WS_UPLOAD_HEADER_LEN;
    for (uint16_t k = 0; k < a->n; k++) {
        uint16_t dt, p[WS_SERVO_COUNT];
        ws_store_get(s, a, k, &dt, p);
        t += dt;
        if (k < first)
            continue;
        if (rd32(w) != t)
            return 0;
        for (uint8_t i = 0; i < WS_SERVO_COUNT; i++)
            if (rd16(w + 4 + 2 * i) != p[i])
                return 0;
        w += WS_KEYFRAME_WIRE_LEN;
    }
    return 1;
}

static uint8_t overlaps(uint16_t base, uint16_t n, const ws_slot_t *o)
{
    return o && o->valid && o->n && base < o->base + o->n && o->base < base + n;
}

/* Where a new sequence of n <= WS_CAPACITY keyframes goes: the end of the arena away from the
 * stored one. The arena is 2 x WS_CAPACITY, so it always fits beside the stored sequence, which
 * stays intact and playable until the new one is complete. The stored sequence is never dropped:
 * the only refusal (BUSY) is when the player still reads an older sequence that is no longer the
 * stored one and the new one fits beside neither (STOP, or wait for the end, and upload again). */
static uint8_t place(const ws_store_t *s, uint16_t n, const ws_slot_t *busy, uint16_t *base)
{
    const uint16_t cand[2] = {0, (uint16_t)(WS_ARENA_KEYFRAMES - n)};
    uint8_t first = (s->active.valid && s->active.base == 0) ? 1 : 0;
    for (uint8_t i = 0; i < 2; i++) {
        uint16_t b = cand[(first + i) & 1];
        if (!overlaps(b, n, &s->active) && !overlaps(b, n, busy)) {
            *base = b;
            return WS_ERR_NONE;
        }
    }
    return WS_ERR_BUSY;
}

uint8_t ws_store_upload(ws_store_t *s, const uint8_t *pl, uint8_t len, const ws_slot_t *busy,
                        uint16_t *detail, uint8_t *extra, uint8_t *committed)
{
    *committed = 0;
    *extra = 0;
    *detail = 0;
    if (len < WS_UPLOAD_HEADER_LEN)
        return WS_ERR_BAD_LENGTH;
    uint16_t id = rd16(pl), total = rd16(pl + 2), first = rd16(pl + 4), crc = rd16(pl + 7);
    uint8_t count = pl[6];
    if (count == 0 || count > WS_MAX_CHUNK || len != WS_UPLOAD_HEADER_LEN + count * WS_KEYFRAME_WIRE_LEN) {
        *detail = count;
        return WS_ERR_BAD_LENGTH;
    }
    if (total == 0 || total > WS_CAPACITY) {
        *detail = total;
        return WS_ERR_TOO_MANY;
    }
    if ((uint32_t)first + count > total) {
        *detail = first;
        return WS_ERR_BAD_INDEX;
    }
    ws_slot_t *st = &s->staging;
    if (first != 0) {
        if (!st->valid || id != st->id || total != s->st_total || crc != s->st_crc) {
            *detail = 0;   /* start again from keyframe 0 */
            return WS_ERR_BAD_INDEX;
        }
        if (first + count <= st->n) {   /* a chunk already taken (its ACK was lost): ack again */
            *detail = st->n;
            return WS_ERR_NONE;
        }
        if (first != st->n) {
            *detail = st->n;
            return WS_ERR_BAD_INDEX;
        }
    }
    /* Validate the whole chunk before anything is written. */
    uint32_t prev = first ? s->st_last_t : 0;
    const uint8_t *kf = pl + WS_UPLOAD_HEADER_LEN;
    for (uint8_t k = 0; k < count; k++, kf += WS_KEYFRAME_WIRE_LEN) {
        uint32_t t = rd32(kf);
        uint16_t idx = first + k;
        if ((idx > 0 && t <= prev) || t - prev > 0xFFFFu) {
            *detail = idx;
            st->valid = 0;   /* bad content ends the upload */
            return WS_ERR_BAD_TIME;
        }
        for (uint8_t i = 0; i < WS_SERVO_COUNT; i++) {
            uint16_t p = rd16(kf + 4 + 2 * i);
            if (p < ws_pulse_min[i] || p > ws_pulse_max[i]) {
                *detail = idx;
                *extra = i;
                st->valid = 0;
                return WS_ERR_PULSE_LIMIT;
            }
        }
        prev = t;
    }
    if (first == 0) {
        uint16_t base;
        st->valid = 0;
        uint8_t err = place(s, total, busy, &base);
        if (err) {
            *detail = total;
            return err;
        }
        st->id = id;
        st->n = 0;
        st->base = base;
        st->valid = 1;
        s->st_total = total;
        s->st_crc = crc;
        s->st_run_crc = WS_CRC_INIT;
        s->st_last_t = 0;
    }
    kf = pl + WS_UPLOAD_HEADER_LEN;
    prev = s->st_last_t;
    for (uint8_t k = 0; k < count; k++, kf += WS_KEYFRAME_WIRE_LEN) {
        uint32_t t = rd32(kf);
        pack_wire(&s->arena[(uint16_t)(st->base + st->n + k) * WS_KF_BYTES], (uint16_t)(t - prev), kf + 4);
        prev = t;
    }
    s->st_run_crc = ws_crc16(s->st_run_crc, pl + WS_UPLOAD_HEADER_LEN, (uint16_t)count * WS_KEYFRAME_WIRE_LEN);
    s->st_last_t = prev;
    st->n += count;
    *detail = st->n;
    if (st->n == total) {
        st->valid = 0;
        if (s->st_run_crc != s->st_crc)
            return WS_ERR_SEQ_CRC;
        s->active = *st;
        s->active.valid = 1;
        s->active_crc = s->st_crc;
        *committed = 1;
    }
    return WS_ERR_NONE;
}
