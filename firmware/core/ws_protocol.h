/* Watschel serial protocol: the constants of docs/protocol.md (one spec for both sides).
 * watschel_core/protocol.py holds the same numbers; tests/test_bridge_protocol.py
 * parses this header and fails if the two differ. */
#ifndef WS_PROTOCOL_H
#define WS_PROTOCOL_H

#define WS_SYNC0 0xA5
#define WS_SYNC1 0x5A
#define WS_PROTOCOL_VERSION 3
#define WS_FW_VERSION_MAJOR 3
#define WS_FW_VERSION_MINOR 0

/* The line: 8N1 at this rate (the 16 MHz chip: UBRR 16 with U2X, 117647 baud, +2.1 %). */
#define WS_BAUD 115200

/* Frame: SYNC0 SYNC1 VER TYPE TAG LEN PAYLOAD[LEN] CRC_LO CRC_HI.
 * CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor) over VER..PAYLOAD. */
#define WS_HEADER_LEN 6
#define WS_CRC_LEN 2
#define WS_FRAME_OVERHEAD (WS_HEADER_LEN + WS_CRC_LEN)

/* UPLOAD payload: seq_id u16, total u16, first u16, count u8, seq_crc u16, count x keyframe.
 * Keyframe on the wire: time_ms u32, pulse_us u16 x WS_SERVO_COUNT (all little-endian). */
#define WS_UPLOAD_HEADER_LEN 9
#define WS_KEYFRAME_WIRE_LEN 12
#define WS_MAX_CHUNK 8
#define WS_MAX_PAYLOAD (WS_UPLOAD_HEADER_LEN + WS_MAX_CHUNK * WS_KEYFRAME_WIRE_LEN)

/* A frame whose bytes stop arriving for this long is dropped (truncated-frame recovery). */
#define WS_RX_TIMEOUT_MS 20

/* Requests (host -> firmware). */
#define WS_MSG_HELLO 0x01
#define WS_MSG_UPLOAD 0x02
#define WS_MSG_PLAY 0x03
#define WS_MSG_STOP 0x04
#define WS_MSG_STATUS 0x05
#define WS_MSG_SAVE 0x06
#define WS_MSG_CAL_ENTER 0x07    /* calibration mode: raw pulses in [WS_CAL_PULSE_LOW, WS_CAL_PULSE_HIGH] */
#define WS_MSG_CAL_JOG 0x08      /* servo u8, pulse u16: that servo to a raw pulse, the others hold */
#define WS_MSG_CAL_EXIT 0x09     /* back to the normal limits */
#define WS_MSG_CAL_STORE 0x0A    /* flags u8, calibration record: into the EEPROM, active at once */
#define WS_MSG_CAL_READ 0x0B     /* servo u8: that servo's part of the active calibration */
/* Replies (firmware -> host); each echoes the request's TAG. */
#define WS_MSG_ACK 0x80
#define WS_MSG_INFO 0x81
#define WS_MSG_NAK 0x82
#define WS_MSG_STATUS_REPLY 0x85
#define WS_MSG_CAL_REPLY 0x8B

/* NAK error codes (also STATUS last_error). */
#define WS_ERR_NONE 0
#define WS_ERR_BAD_VERSION 1
#define WS_ERR_UNKNOWN_TYPE 2
#define WS_ERR_BAD_LENGTH 3
#define WS_ERR_TOO_MANY 4
#define WS_ERR_BAD_INDEX 5
#define WS_ERR_BAD_TIME 6
#define WS_ERR_PULSE_LIMIT 7
#define WS_ERR_BUSY 8
#define WS_ERR_UNKNOWN_SEQUENCE 9
#define WS_ERR_NO_SEQUENCE 10
#define WS_ERR_SEQ_CRC 11
#define WS_ERR_EEPROM 12
#define WS_ERR_BAD_ARGUMENT 13
#define WS_ERR_CALIBRATING 14      /* PLAY, SAVE while calibration mode is active (CAL_EXIT first) */
#define WS_ERR_NOT_CALIBRATING 15  /* CAL_JOG outside calibration mode (CAL_ENTER; or it timed out) */
#define WS_ERR_BAD_CALIBRATION 16  /* CAL_STORE record refused: detail = WS_CALF_* field, extra = servo */

/* Player states (STATUS state). */
#define WS_STATE_HOLDING 0
#define WS_STATE_PLAYING 1

/* STATUS flags. */
#define WS_FLAG_SEQUENCE 0x01   /* a sequence is stored */
#define WS_FLAG_STAGING 0x02    /* an upload is in progress */
#define WS_FLAG_EEPROM 0x04     /* EEPROM holds a valid saved sequence */
#define WS_FLAG_AUTOPLAY 0x08   /* ... which plays at boot */
#define WS_FLAG_BOOTED_EEPROM 0x10 /* this boot loaded the sequence from EEPROM */
#define WS_FLAG_CALIBRATING 0x20   /* calibration mode is active */
#define WS_FLAG_CAL_EEPROM 0x40    /* the active calibration is the EEPROM's */
#define WS_FLAG_CAL_CORRUPT 0x80   /* the EEPROM's calibration failed its CRC or checks: the default is used */

/* Calibration (INFO calibration source; CAL_REPLY source). */
#define WS_CAL_DEFAULT 0           /* compiled default (gen/ws_config.h), no calibration in the EEPROM */
#define WS_CAL_EEPROM 1            /* the calibration stored in the EEPROM */
#define WS_CAL_DEFAULT_CORRUPT 2   /* compiled default: the EEPROM's record is corrupt */
#define WS_CAL_PULSE_LOW 500       /* us: the widest hardware range (CAL_JOG, every calibration pulse) */
#define WS_CAL_PULSE_HIGH 2500
#define WS_CAL_RANGE_MAX 1023      /* us: pulse_max - pulse_min (keyframes keep 10-bit offsets) */
#define WS_CAL_ANGLE_MAX 3141593   /* urad: |angle_a|, |angle_b| <= pi */
#define WS_CAL_TIMEOUT_MS 5000     /* calibration mode ends this long after the last CAL_ENTER/CAL_JOG */
/* Calibration record: per servo pulse_min u16, pulse_max u16, home u16 (the pulse at 0 rad),
 * pulse_a u16, pulse_b u16, angle_a i32 urad, angle_b i32 urad; 4 servos. */
#define WS_CAL_SERVO_LEN 18
#define WS_CAL_RECORD_LEN 72       /* 4 x WS_CAL_SERVO_LEN */
#define WS_CAL_STORE_DEFAULT 0x01  /* CAL_STORE flag: erase the EEPROM record, back to the compiled default */
/* CAL_STORE refusals: NAK BAD_CALIBRATION detail (the field), extra = servo. */
#define WS_CALF_PULSE_MIN 1        /* pulse_min below WS_CAL_PULSE_LOW */
#define WS_CALF_PULSE_MAX 2        /* pulse_max above WS_CAL_PULSE_HIGH, or not above pulse_min */
#define WS_CALF_RANGE 3            /* pulse_max - pulse_min over WS_CAL_RANGE_MAX */
#define WS_CALF_HOME 4             /* home outside [pulse_min, pulse_max] */
#define WS_CALF_PULSE_A 5          /* outside [WS_CAL_PULSE_LOW, WS_CAL_PULSE_HIGH] */
#define WS_CALF_PULSE_B 6
#define WS_CALF_POINTS 7           /* pulse_a = pulse_b or angle_a = angle_b: no slope */
#define WS_CALF_ANGLE 8            /* |angle_a| or |angle_b| over WS_CAL_ANGLE_MAX */

/* STATUS reset cause: the reset flags of the chip at boot (MCUSR bits on the ATmega328P). */
#define WS_RESET_POWER_ON 0x01
#define WS_RESET_EXTERNAL 0x02   /* reset pin: the DTR pulse of opening the USB port, the button */
#define WS_RESET_BROWN_OUT 0x04  /* supply dipped below the brown-out level (servos starting at once) */
#define WS_RESET_WATCHDOG 0x08

/* SAVE flags. */
#define WS_SAVE_AUTOPLAY 0x01   /* play the saved sequence at boot */
#define WS_SAVE_ERASE 0x02      /* invalidate the EEPROM copy instead */

/* Payload lengths (fixed): requests with a payload, then the replies. */
#define WS_PLAY_LEN 4          /* seq_id u16, repeat u16 */
#define WS_SAVE_LEN 3          /* flags u8, repeat u16 */
#define WS_CAL_JOG_LEN 3       /* servo u8, pulse u16 */
#define WS_CAL_STORE_LEN 73    /* flags u8, record (WS_CAL_RECORD_LEN) */
#define WS_CAL_READ_LEN 1      /* servo u8 */
#define WS_INFO_LEN 31
#define WS_STATUS_LEN 51
#define WS_NAK_LEN 5           /* request u8, code u8, detail u16, extra u8 */
#define WS_ACK_UPLOAD_LEN 6    /* request u8, seq_id u16, received u16, committed u8 */
#define WS_ACK_PLAY_LEN 9      /* request u8, start_frame u32, duration_ms u32 */
#define WS_ACK_STOP_LEN 5      /* request u8, frame u32 */
#define WS_ACK_SAVE_LEN 3      /* request u8, bytes written u16 */
#define WS_ACK_CAL_LEN 6       /* request u8 (CAL_ENTER/JOG/EXIT), calibrating u8, frame u32 (first to show it) */
#define WS_ACK_CAL_STORE_LEN 2 /* request u8, calibration source u8 (now active) */
#define WS_CAL_REPLY_LEN 20    /* servo u8, source u8, the servo's record (WS_CAL_SERVO_LEN) */

#endif
