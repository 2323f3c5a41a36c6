#include "ws_crc.h"

#ifdef __AVR__
#include <avr/pgmspace.h>
#define NIBBLE(i) pgm_read_word(&nibble[i])
#else
#define PROGMEM
#define NIBBLE(i) nibble[i]
#endif

/* CRC of each 4-bit value for polynomial 0x1021: two table steps per byte. */
static const uint16_t nibble[16] PROGMEM = {
    0x0000, 0x1021, 0x2042, 0x3063, 0x4084, 0x50A5, 0x60C6, 0x70E7,
    0x8108, 0x9129, 0xA14A, 0xB16B, 0xC18C, 0xD1AD, 0xE1CE, 0xF1EF,
};

uint16_t ws_crc16_update(uint16_t crc, uint8_t byte)
{
    crc = (uint16_t)(crc << 4) ^ NIBBLE((uint8_t)(crc >> 12) ^ (byte >> 4));
    crc = (uint16_t)(crc << 4) ^ NIBBLE((uint8_t)(crc >> 12) ^ (byte & 0x0F));
    return crc;
}

uint16_t ws_crc16(uint16_t crc, const uint8_t *data, uint16_t len)
{
    while (len--)
        crc = ws_crc16_update(crc, *data++);
    return crc;
}
