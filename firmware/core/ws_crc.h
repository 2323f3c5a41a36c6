#ifndef WS_CRC_H
#define WS_CRC_H
#include <stdint.h>
#define WS_CRC_INIT 0xFFFFu
/* CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, MSB first, no final xor ("123456789" -> 0x29B1). */
uint16_t ws_crc16_update(uint16_t crc, uint8_t byte);
uint16_t ws_crc16(uint16_t crc, const uint8_t *data, uint16_t len);
#endif
