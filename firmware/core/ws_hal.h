/* What the portable core needs from the platform (AVR: avr/main.c, host: test/ and fuzz/). */
#ifndef WS_HAL_H
#define WS_HAL_H
#include <stdint.h>
/* Transmit without waiting: bytes the transmit buffer takes now, and one byte into it (only while
 * ws_hal_tx_free() said there is room). A reply is queued whole or dropped whole. */
uint8_t ws_hal_tx_free(void);
void ws_hal_tx_put(uint8_t byte);
void ws_hal_eeprom_read(uint16_t addr, uint8_t *dst, uint16_t len);
void ws_hal_eeprom_write(uint16_t addr, const uint8_t *src, uint16_t len);
/* Bytes of stack never used since boot (0xFFFF where unknown). */
uint16_t ws_hal_stack_free(void);
/* Servo edges the timer driver had to write late (0 expected). */
uint16_t ws_hal_late_edges(void);
/* Bytes lost to a full receive buffer (0 expected: the main loop takes every byte within 3 ms). */
uint16_t ws_hal_rx_overruns(void);
/* Why the chip last started: WS_RESET_* bits (the reset flags at boot). */
uint8_t ws_hal_reset_cause(void);
/* Failed IMU bus transactions (NACK, bus error) since boot. */
uint16_t ws_hal_imu_errors(void);
#endif
