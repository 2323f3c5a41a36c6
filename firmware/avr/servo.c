/* Four servo pulses per 20 ms frame, one after the other (servo i falls as servo i+1 rises), timed
 * by Timer1 at the full 16 MHz (62.5 ns per tick, finer than the 0.5 µs the protocol needs).
 *
 * Each edge is a scheduled event: the compare interrupt comes EARLY cycles before it, spins until
 * a few cycles before the edge, and a last loop reads TCNT1L, measures how late that read was
 * (0-4 cycles) and pads with the complementary number of NOPs, so the port write lands on the same
 * cycle after the scheduled tick every time: interrupt latency never moves an edge. The ~10 ms
 * without edges at the end of a frame is covered by idle events of at most MAX_IDLE cycles, as
 * TCNT1 wraps every 65536 cycles. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>
#include "board.h"

#define CYCLES_PER_US 16u
#define FRAME_CYCLES ((uint32_t)WS_FRAME_PERIOD_US * CYCLES_PER_US)   /* 320000 */
#define EARLY 400u          /* 25 µs: longer than any other interrupt handler runs */
#define FINE 64             /* the cycle-exact loop starts this close to the edge */
#define MAX_IDLE 48000u
#define FIRST_EVENT 4000u
#define EDGES (WS_SERVO_COUNT + 1)

static const __flash uint8_t pattern[EDGES] = WS_SERVO_PATTERN;
static volatile uint16_t next_cycles[WS_SERVO_COUNT];
static uint16_t cur[WS_SERVO_COUNT];
static volatile uint32_t frame_count = 0xFFFFFFFFUL;
static volatile uint16_t late_edges;
static uint16_t target;
static uint32_t idle_left;
static uint8_t step;        /* 0..WS_SERVO_COUNT: edges; EDGES: idle */

static uint16_t to_cycles(uint16_t us)
{
    if (us < 500)   /* the limits are clamped before; this guards the schedule */
        us = 500;
    if (us > 2500)
        us = 2500;
    return (uint16_t)(us * CYCLES_PER_US);
}

void servo_init(const uint16_t pulse_us[WS_SERVO_COUNT])
{
    for (uint8_t i = 0; i < WS_SERVO_COUNT; i++)
        next_cycles[i] = to_cycles(pulse_us[i]);
    WS_SERVO_PORT &= (uint8_t)~WS_SERVO_MASK;
    WS_SERVO_DDR |= WS_SERVO_MASK;
    TCCR1A = 0;
    TCNT1 = 0;
    step = 0;
    target = FIRST_EVENT;
    OCR1A = target - EARLY;
    TIFR1 = _BV(OCF1A);
    TIMSK1 = _BV(OCIE1A);
    TCCR1B = _BV(CS10);   /* normal mode, clk/1 */
}

/* A compare value a few counts after the wrap is moved before it (the interrupt comes a little
 * earlier; the spin absorbs it). simavr arms such a compare only if it handles the overflow within
 * those few cycles, and would otherwise skip it for a whole period; on the chip this costs nothing. */
static inline uint16_t avoid_wrap(uint16_t ocr)
{
    return ocr < 32 ? (uint16_t)(ocr - 32) : ocr;
}

/* Write v to the servo port a fixed number of cycles after TCNT1L passes tlo. */
static inline void edge_exact(uint8_t tlo, uint8_t v)
{
    uint8_t tmp;
    __asm__ __volatile__(
        "1: lds %[tmp], %[tcnt]      \n\t"   /* 2 cycles: the sample */
        "   sub %[tmp], %[tlo]       \n\t"   /* 1 */
        "   brmi 1b                  \n\t"   /* 2 taken: the loop is 5 cycles */
        "   cpi %[tmp], 5            \n\t"   /* tmp = how late the sample was, 0..4 */
        "   brsh 3f                  \n\t"
        "   ldi r30, lo8(pm(2f))     \n\t"
        "   ldi r31, hi8(pm(2f))     \n\t"
        "   add r30, %[tmp]          \n\t"
        "   adc r31, __zero_reg__    \n\t"
        "   ijmp                     \n\t"   /* skip tmp of the 4 NOPs */
        "2: nop                      \n\t"
        "   nop                      \n\t"
        "   nop                      \n\t"
        "   nop                      \n\t"
        "3: out %[port], %[v]        \n\t"
        : [tmp] "=&d"(tmp)
        : [tcnt] "i"(_SFR_MEM_ADDR(TCNT1L)), [tlo] "r"(tlo), [port] "I"(_SFR_IO_ADDR(WS_SERVO_PORT)),
          [v] "r"(v)
        : "r30", "r31");
}

ISR(TIMER1_COMPA_vect)
{
    uint16_t t = target;
    uint8_t s = step;
    uint8_t precise = 1;
    if (s < EDGES) {
        uint8_t v = (uint8_t)((WS_SERVO_PORT & ~WS_SERVO_MASK) | pattern[s]);
        int16_t d;
        while ((d = (int16_t)(TCNT1 - t)) < -FINE)
            ;
        if (d < -8) {
            edge_exact((uint8_t)t, v);
        } else {   /* entered too late for the exact loop: write now and count it */
            WS_SERVO_PORT = v;
            late_edges++;
        }
        if (s == 0) {
            for (uint8_t i = 0; i < WS_SERVO_COUNT; i++)
                cur[i] = next_cycles[i];
            frame_count++;
            idle_left = FRAME_CYCLES;
        }
        if (s < WS_SERVO_COUNT) {
            t += cur[s];
            idle_left -= cur[s];
            step = s + 1;
        } else {
            s = step = EDGES;
        }
    }
    if (s == EDGES) {
        if (idle_left > MAX_IDLE + 2 * EARLY) {   /* leaves > 2 EARLY: the last compare is never in the past */
            t += MAX_IDLE;
            idle_left -= MAX_IDLE;
            precise = 0;
        } else {
            t += (uint16_t)idle_left;
            step = 0;
        }
    }
    target = t;
    OCR1A = avoid_wrap(precise ? (uint16_t)(t - EARLY) : t);
}

uint32_t servo_frame(void)
{
    uint32_t f;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { f = frame_count; }
    return f;
}

uint16_t servo_late_edges(void)
{
    uint16_t v;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { v = late_edges; }
    return v;
}

uint8_t servo_set(uint32_t frame, const uint16_t pulse_us[WS_SERVO_COUNT])
{
    uint16_t c[WS_SERVO_COUNT];
    for (uint8_t i = 0; i < WS_SERVO_COUNT; i++)
        c[i] = to_cycles(pulse_us[i]);
    uint8_t ok = 0;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        if (frame_count + 1 == frame) {
            for (uint8_t i = 0; i < WS_SERVO_COUNT; i++)
                next_cycles[i] = c[i];
            ok = 1;
        }
    }
    return ok;
}
