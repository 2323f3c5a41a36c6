/* Host platform for the core: replies captured in a buffer, EEPROM in an array. */
#ifndef HOST_HAL_H
#define HOST_HAL_H
#include <stdint.h>
#include <string.h>
#include "ws_hal.h"

/* Everything sent lands in host_tx. host_tx_room is what the transmit buffer takes (-1: as much as
 * host_tx holds; a real one drains at the line rate: the fuzzer models that); a byte put past it is
 * a bug of the core. */
static uint8_t host_tx[4096];
static unsigned host_tx_len;
static long host_tx_room = -1;
static uint8_t host_reset_cause = 0x01;   /* power-on */
static uint8_t host_eeprom[1024];
static void (*host_tx_hook)(void);        /* called after every byte put (the fuzzer's reply oracle) */

static inline void host_tx_reset(void)
{
    host_tx_len = 0;
    host_tx_room = -1;
}
uint8_t ws_hal_tx_free(void)
{
    long room = host_tx_room >= 0 ? host_tx_room : (long)(sizeof host_tx - host_tx_len);
    return (uint8_t)(room > 255 ? 255 : room);
}
void ws_hal_tx_put(uint8_t b)
{
    if (host_tx_room == 0 || host_tx_len >= sizeof host_tx)
        __builtin_trap();   /* a reply put without room: it would have waited for the transmitter */
    host_tx[host_tx_len++] = b;
    if (host_tx_room > 0)
        host_tx_room--;
    if (host_tx_hook)
        host_tx_hook();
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
uint8_t ws_hal_reset_cause(void) { return host_reset_cause; }
uint16_t ws_hal_imu_errors(void) { return 0; }
#endif
