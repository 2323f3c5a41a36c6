/* USART0, 115200 baud 8N1, interrupt-driven receive and transmit ring buffers. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>
#include "board.h"

/* Sizes are powers of two. The main loop takes a received byte within a few ms whatever it does (a
 * servo frame, an UPLOAD chunk): 32 bytes are 2.8 ms of line. The transmit ring holds any one reply
 * but STATUS (68 bytes with protocol 4), which goes in two parts (ws_app.c); nothing ever waits for it:
 * a reply that does not fit is dropped (STATUS tx_dropped). */
#define RX_SIZE 32
#define TX_SIZE 64
static volatile uint8_t rx_buf[RX_SIZE], tx_buf[TX_SIZE];
static volatile uint8_t rx_head, rx_tail, tx_head, tx_tail;
static volatile uint16_t overruns;

void uart_init(void)
{
    /* U2X: UBRR = F_CPU / (8 * baud) - 1 = 16 (117647 baud, +2.1 %, as the Arduino core does). */
    UCSR0A = _BV(U2X0);
    UBRR0 = (uint16_t)(F_CPU / (8 * WS_BAUD) - 1);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

ISR(USART_RX_vect)
{
    uint8_t b = UDR0;
    uint8_t next = (uint8_t)((rx_head + 1) & (RX_SIZE - 1));
    if (next == rx_tail) {
        overruns++;
        return;
    }
    rx_buf[rx_head] = b;
    rx_head = next;
}

ISR(USART_UDRE_vect)
{
    if (tx_head == tx_tail) {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);
        return;
    }
    UDR0 = tx_buf[tx_tail];
    tx_tail = (uint8_t)((tx_tail + 1) & (TX_SIZE - 1));
}

uint8_t uart_getc(uint8_t *byte)
{
    if (rx_head == rx_tail)
        return 0;
    *byte = rx_buf[rx_tail];
    rx_tail = (uint8_t)((rx_tail + 1) & (RX_SIZE - 1));
    return 1;
}

uint8_t uart_rx_ready(void)
{
    return rx_head != rx_tail;
}

uint8_t uart_tx_free(void)
{
    return (uint8_t)((tx_tail - tx_head - 1) & (TX_SIZE - 1));
}

void uart_tx_put(uint8_t byte)
{
    uint8_t next = (uint8_t)((tx_head + 1) & (TX_SIZE - 1));
    if (next == tx_tail)
        return;   /* full: never waited for (the caller checked uart_tx_free() first) */
    tx_buf[tx_head] = byte;
    tx_head = next;
    UCSR0B |= _BV(UDRIE0);
}

uint16_t uart_overruns(void)
{
    uint16_t v;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { v = overruns; }
    return v;
}
