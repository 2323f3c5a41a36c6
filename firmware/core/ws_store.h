/* Sequence store: an arena of packed keyframes, twice the capacity of one sequence, holding the
 * active sequence at one end and the upload being staged at the other. Any upload of up to
 * WS_CAPACITY keyframes fits beside any stored sequence, so the stored sequence stays intact and
 * playable until the new one has arrived complete and validated, at every allowed size.
 * Portable (AVR and host). */
#ifndef WS_STORE_H
#define WS_STORE_H
#include <stdint.h>
#include "ws_config.h"
#include "ws_protocol.h"

/* Constant tables stay in flash on the chip (its 2 KB of SRAM are for the keyframes). */
#ifdef __AVR__
#define WS_FLASH __flash
#else
#define WS_FLASH
#endif

/* Hard pulse limits (µs) per servo in force: the calibration in the EEPROM, else the compiled
 * default of config/servos.yaml (ws_default_pulse_*); set by ws_app_init() and CAL_STORE. Uploads are
 * checked against them, every frame is clamped to them, keyframes are packed as offsets from min. */
extern uint16_t ws_pulse_min[WS_SERVO_COUNT];
extern uint16_t ws_pulse_max[WS_SERVO_COUNT];
extern const WS_FLASH uint16_t ws_default_pulse_min[WS_SERVO_COUNT];
extern const WS_FLASH uint16_t ws_default_pulse_max[WS_SERVO_COUNT];

/* Packed keyframe: dt_ms u16 (time since the previous keyframe; keyframe 0: since t=0), then the
 * four pulses as 10-bit offsets from WS_PULSE_MIN (40 bits). */
#define WS_KF_BYTES 7
#define WS_EEPROM_SIZE 1024
#define WS_EEPROM_HEADER 16
/* The calibration record (magic 'W' 'C', format, 0, WS_CAL_RECORD_LEN bytes, CRC-16) at the EEPROM's
 * end; the saved sequence (header + keyframes) below it. */
#define WS_CAL_ADDR 944
#define WS_CAL_EE_LEN (4 + WS_CAL_RECORD_LEN + 2)
#define WS_EEPROM_CAPACITY ((WS_CAL_ADDR - WS_EEPROM_HEADER) / WS_KF_BYTES)
/* Keyframes one sequence may hold: sequence.max_keyframes (config/watschel.yaml). The arena holds
 * two of them, the stored one and the upload being staged: strict replacement at every size. */
#define WS_CAPACITY WS_CONFIG_MAX_KEYFRAMES
#define WS_ARENA_KEYFRAMES (2 * WS_CAPACITY)

#if WS_CAPACITY < 100
#error "sequence.max_keyframes in config/watschel.yaml is below the 100 keyframes the firmware must store"
#endif
#if WS_CAPACITY > WS_EEPROM_CAPACITY
#error "sequence.max_keyframes in config/watschel.yaml is more than SAVE can put into the EEPROM"
#endif
#if WS_CAL_ADDR + WS_CAL_EE_LEN > WS_EEPROM_SIZE
#error "the calibration record does not fit the EEPROM"
#endif

typedef struct {
    uint16_t id, n, base;
    uint8_t valid;
} ws_slot_t;

typedef struct {
    uint8_t arena[WS_ARENA_KEYFRAMES * WS_KF_BYTES];
    ws_slot_t active;
    ws_slot_t staging;          /* valid = an upload is open */
    uint16_t active_crc;        /* seq_crc of the stored sequence (the CRC of its wire records) */
    uint16_t st_total, st_crc, st_run_crc;
    uint32_t st_last_t;
} ws_store_t;

void ws_store_init(ws_store_t *s);
void ws_kf_pack(uint8_t *dst, uint16_t dt_ms, const uint16_t pulse[WS_SERVO_COUNT]);
void ws_kf_unpack(const uint8_t *src, uint16_t *dt_ms, uint16_t pulse[WS_SERVO_COUNT]);
/* Keyframe k of a slot. */
void ws_store_get(const ws_store_t *s, const ws_slot_t *slot, uint16_t k, uint16_t *dt_ms,
                  uint16_t pulse[WS_SERVO_COUNT]);
/* CRC-16 of a slot's keyframes as wire records (what UPLOAD's seq_crc covers). */
uint16_t ws_store_wire_crc(const ws_store_t *s, const ws_slot_t *slot);
/* The UPLOAD chunk (payload pl, len bytes) is the last one of the stored sequence itself, no upload
 * being open: the same id, keyframe count and whole-sequence CRC, and the same records. Its ACK (the
 * commit) was lost: the host is told again that the sequence is stored. Any other chunk of that
 * id and count (other content) is no commit: ws_store_upload() refuses it (BAD_INDEX, from 0). */
uint8_t ws_store_is_last_chunk(const ws_store_t *s, const uint8_t *pl, uint8_t len);
/* Apply one UPLOAD payload. `busy` is the arena region the player is reading (NULL or n = 0: none); the
 * stored sequence is never dropped: an upload that fits beside neither it nor `busy` is BUSY.
 * Returns WS_ERR_*; *detail names the offending keyframe index (or the count / expected index),
 * *extra the servo for WS_ERR_PULSE_LIMIT; *committed is set when the sequence became active. */
uint8_t ws_store_upload(ws_store_t *s, const uint8_t *payload, uint8_t len, const ws_slot_t *busy,
                        uint16_t *detail, uint8_t *extra, uint8_t *committed);
#endif
