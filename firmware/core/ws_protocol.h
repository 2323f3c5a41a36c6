/* Watschel serial protocol: the constants of docs/protocol.md (one spec for both sides).
 * watschel_core/protocol.py holds the same numbers; tests/test_bridge_protocol.py
 * parses this header and fails if the two differ. */
#ifndef WS_PROTOCOL_H
#define WS_PROTOCOL_H

#define WS_SYNC0 0xA5
#define WS_SYNC1 0x5A
#define WS_PROTOCOL_VERSION 2
#define WS_FW_VERSION_MAJOR 2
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
/* Replies (firmware -> host); each echoes the request's TAG. */
#define WS_MSG_ACK 0x80
#define WS_MSG_INFO 0x81
#define WS_MSG_NAK 0x82
#define WS_MSG_STATUS_REPLY 0x85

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

/* Player states (STATUS state). */
#define WS_STATE_HOLDING 0
#define WS_STATE_PLAYING 1

/* STATUS flags. */
#define WS_FLAG_SEQUENCE 0x01   /* a sequence is stored */
#define WS_FLAG_STAGING 0x02    /* an upload is in progress */
#define WS_FLAG_EEPROM 0x04     /* EEPROM holds a valid saved sequence */
#define WS_FLAG_AUTOPLAY 0x08   /* ... which plays at boot */
#define WS_FLAG_BOOTED_EEPROM 0x10 /* this boot loaded the sequence from EEPROM */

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
#define WS_INFO_LEN 30
#define WS_STATUS_LEN 51
#define WS_NAK_LEN 5           /* request u8, code u8, detail u16, extra u8 */
#define WS_ACK_UPLOAD_LEN 6    /* request u8, seq_id u16, received u16, committed u8 */
#define WS_ACK_PLAY_LEN 9      /* request u8, start_frame u32, duration_ms u32 */
#define WS_ACK_STOP_LEN 5      /* request u8, frame u32 */
#define WS_ACK_SAVE_LEN 3      /* request u8, bytes written u16 */

#endif
