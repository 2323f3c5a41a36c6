/* Host platform for the core: replies captured in a buffer, EEPROM in an array. */
#ifndef HOST_HAL_H
#define HOST_HAL_H
#include <stdint.h>
#include <string.h>
#include "ws_hal.h"

static uint8_t host_tx[4096];
static unsigned host_tx_len;
static uint8_t host_eeprom[1024];

void ws_hal_send(const uint8_t *d, uint8_t len)
{
    if (host_tx_len + len <= sizeof host_tx) {
        memcpy(host_tx + host_tx_len, d, len);
        host_tx_len += len;
    }
}
void ws_hal_eeprom_read(uint16_t a, uint8_t *d, uint16_t len)
{
    if ((unsigned)a + len > sizeof host_eeprom)
        __builtin_trap();
    memcpy(d, host_eeprom + a, len);
}
void ws_hal_eeprom_write(uint16_t a, const uint8_t *s, uint16_t len)
{
    if ((unsigned)a + len > sizeof host_eeprom)
        __builtin_trap();
    memcpy(host_eeprom + a, s, len);
}
uint16_t ws_hal_stack_free(void) { return 0xFFFF; }
uint16_t ws_hal_late_edges(void) { return 0; }
uint16_t ws_hal_rx_overruns(void) { return 0; }
#endif
