/* ATmega328P at 16 MHz (Arduino Nano/Uno). Servos on D8-D11 = PB0-PB3 (not the INT0/INT1 pins). */
#ifndef WS_BOARD_H
#define WS_BOARD_H
#include <stdint.h>
#include "ws_config.h"
#include "ws_protocol.h"

#define WS_SERVO_PORT PORTB
#define WS_SERVO_DDR DDRB
#define WS_SERVO_BITS {_BV(PB0), _BV(PB1), _BV(PB2), _BV(PB3)}
#define WS_SERVO_PATTERN {_BV(PB0), _BV(PB1), _BV(PB2), _BV(PB3), 0}   /* port bits high during edge k */
#define WS_SERVO_MASK (_BV(PB0) | _BV(PB1) | _BV(PB2) | _BV(PB3))

void uart_init(void);
uint8_t uart_getc(uint8_t *byte);          /* 1 if a byte was waiting */
uint8_t uart_rx_ready(void);               /* a byte is waiting */
uint8_t uart_tx_free(void);                /* bytes the transmit ring takes now */
void uart_tx_put(uint8_t byte);            /* never waits: only after uart_tx_free() */
uint16_t uart_overruns(void);

void clock_init(void);
uint32_t clock_ms(void);

void servo_init(const uint16_t pulse_us[WS_SERVO_COUNT]);
uint32_t servo_frame(void);                /* frame being output now (0 = the first) */
/* Pulses for frame `frame`; 0 if that frame has already started (compute again for the next). */
uint8_t servo_set(uint32_t frame, const uint16_t pulse_us[WS_SERVO_COUNT]);
uint16_t servo_late_edges(void);          /* edges written late (never expected) */

/* The MPU-6050's set-up, then a burst read of its 8 data bytes 0x3D-0x44 into buf every WS_IMU_PERIOD_MS. */
void twi_init(volatile uint8_t *buf);
void twi_tick(void);                      /* from the 1 ms clock interrupt */
uint8_t twi_ready(void);                  /* a sample in buf waits for the main loop */
uint8_t twi_taken(void);                  /* 1 once per new sample: buf holds it until the next call */
uint16_t twi_errors(void);
#endif
