/* What the portable core needs from the platform (AVR: avr/main.c, host: test/ and fuzz/). */
#ifndef WS_HAL_H
#define WS_HAL_H
#include <stdint.h>
void ws_hal_send(const uint8_t *data, uint8_t len);
void ws_hal_eeprom_read(uint16_t addr, uint8_t *dst, uint16_t len);
void ws_hal_eeprom_write(uint16_t addr, const uint8_t *src, uint16_t len);
/* Bytes of stack never used since boot (0xFFFF where unknown). */
uint16_t ws_hal_stack_free(void);
/* Servo edges the timer driver had to write late (0 expected). */
uint16_t ws_hal_late_edges(void);
/* Bytes lost to a full receive buffer (0 expected: one request at a time, or up to 4 UPLOAD chunks). */
uint16_t ws_hal_rx_overruns(void);
#endif
