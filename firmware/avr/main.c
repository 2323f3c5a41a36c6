/* Watschel servo firmware: the portable core (core/) on the ATmega328P. */
#include <avr/eeprom.h>
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <util/atomic.h>
#include "board.h"
#include "ws_app.h"
#include "ws_adapt.h"
#include "ws_hal.h"

static ws_app_t app;
static volatile uint32_t ms;

void clock_init(void)
{
    /* Timer0 CTC, clk/64, OCR0A 249: exactly 1 ms at 16 MHz. */
    TCCR0A = _BV(WGM01);
    OCR0A = (uint8_t)(F_CPU / 64 / 1000 - 1);
    TIMSK0 = _BV(OCIE0A);
    TCCR0B = _BV(CS01) | _BV(CS00);
}

ISR(TIMER0_COMPA_vect)
{
    ms++;
    twi_tick();
}

uint32_t clock_ms(void)
{
    uint32_t v;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { v = ms; }
    return v;
}

uint8_t ws_hal_tx_free(void) { return uart_tx_free(); }
void ws_hal_tx_put(uint8_t byte) { uart_tx_put(byte); }
void ws_hal_eeprom_read(uint16_t addr, uint8_t *dst, uint16_t len)
{
    eeprom_read_block(dst, (const void *)(uintptr_t)addr, len);
}
void ws_hal_eeprom_write(uint16_t addr, const uint8_t *src, uint16_t len)
{
    eeprom_update_block(src, (void *)(uintptr_t)addr, len);
}

/* Stack headroom: paint the free RAM at reset, count the paint still there (STATUS). */
extern uint8_t _end, __stack;
#define PAINT 0xC5
__attribute__((naked, used, section(".init3"))) static void paint_stack(void)
{
    for (uint8_t *p = &_end; p <= &__stack; p++)
        *p = PAINT;
}

uint16_t ws_hal_stack_free(void)
{
    const uint8_t *p = &_end;
    while (p <= &__stack && *p == PAINT)
        p++;
    return (uint16_t)(p - &_end);
}

uint16_t ws_hal_late_edges(void) { return servo_late_edges(); }
uint16_t ws_hal_rx_overruns(void) { return uart_overruns(); }
uint16_t ws_hal_imu_errors(void) { return twi_errors(); }

/* The reset flags at boot (MCUSR: power-on, reset pin, brown-out, watchdog = WS_RESET_* bits). */
static uint8_t reset_cause;
uint8_t ws_hal_reset_cause(void) { return reset_cause; }

/* Sleep until the next interrupt (1 ms clock, byte, servo edge), unless a byte came in meanwhile. */
static void idle(void)
{
    cli();
    if (!uart_rx_ready() && !twi_ready()) {
        set_sleep_mode(SLEEP_MODE_IDLE);
        sleep_enable();
        sei();
        sleep_cpu();   /* sei lets exactly this instruction run before any interrupt */
        sleep_disable();
    }
    sei();
}

/* The servo frame comes first: each pass computes and arms the next frame as soon as the current
 * one has begun (20 ms ahead), and otherwise does one small piece of work: one received byte (and
 * the request it completes), or the timeout of a stalled partial frame. Replies never wait for the
 * transmitter, so no amount of host traffic delays a frame. */
int main(void)
{
    reset_cause = MCUSR & (WS_RESET_POWER_ON | WS_RESET_EXTERNAL | WS_RESET_BROWN_OUT | WS_RESET_WATCHDOG);
    MCUSR = 0;
    ws_app_init(&app);
    clock_init();
    servo_init(app.pulses);   /* frame 0: home pose (or the held pose of an autoplay) */
    uart_init();
    sei();
    twi_init(app.imu.bytes);
    for (;;) {
        uint8_t b;
        uint32_t now = servo_frame();
        if (now != 0xFFFFFFFFUL && app.computed_for != now + 1) {
            ws_app_frame(&app, now + 1, app.pulses);   /* (into app.pulses, which keeps them anyway: no
                                                           copy on the stack under every other path) */
            if (!servo_set(now + 1, app.pulses))
                ws_app_frame_missed(&app);   /* it had begun: counted late, the next is computed now */
        } else if (twi_taken()) {   /* an IMU sample: the roll estimate (ws_adapt.c) */
            ws_app_imu(&app);
        } else if (uart_getc(&b)) {
            ws_app_rx(&app, b, clock_ms());
        } else if (!ws_app_poll(&app, clock_ms())) {
            idle();
        }
    }
}
