/* libwatschel_fil: the firmware ELF on an emulated ATmega328P (libsimavr, 16 MHz, cycle-exact), run in
 * lockstep with the MuJoCo twin from Python (ctypes; watschel_sim/firmware.py, docs/sim.md "Firmware in
 * the loop").
 *
 * The host runs the chip to an absolute cycle (fil_run_to: one physics step = 16000 cycles), feeds
 * protocol bytes into UART0 while the UART takes them (XON), drains its replies, and reads the servo
 * pulses measured on D8-D11 (PB0-PB3, JOINT_NAMES order): rising to falling edge in CPU cycles, the
 * latest completed pulse per pin, and a log of every completed pulse. Everything per cycle stays in C:
 * Python pays one call per physics step. A later peripheral (the MPU-6050 on TWI) attaches here as
 * simavr IRQs and is filled by the host between steps. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <avr_ioport.h>
#include <avr_uart.h>
#include <sim_avr.h>
#include <sim_elf.h>
#include <sim_irq.h>
#include <sim_regbit.h>

#define FREQ 16000000UL
#define PINS 4                 /* D8-D11 = PB0-PB3 */
#define LOG 4096               /* completed pulses kept per pin until the host drains them */
#define QUEUE 8192             /* UART bytes each way */
#define RECENT 8               /* the latest completed pulses per pin, for fil_step's hand-over */

struct fil;
typedef struct {
    struct fil *f;
    int pin;
} fil_pin_t;

typedef struct fil {
    avr_t *avr;
    fil_pin_t pin[PINS];
    avr_irq_t *uart_in;
    int xon, state;
    uint8_t in[QUEUE], out[QUEUE];
    size_t in_head, in_len, out_len, out_lost;
    int level[PINS];
    uint64_t rise_at[PINS];                   /* cycle of the last rising edge */
    uint64_t last_rise[PINS];                 /* rise cycle of the latest completed pulse */
    uint32_t last_width[PINS];                /* its width, cycles */
    uint64_t rises[PINS], pulses[PINS];       /* rising edges, completed pulses since power-on */
    uint64_t log_rise[PINS][LOG];
    uint32_t log_width[PINS][LOG];
    size_t log_head[PINS], log_len[PINS];
    uint64_t log_lost[PINS];
    uint64_t recent_rise[PINS][RECENT];
    uint32_t recent_width[PINS][RECENT];
    size_t recent_n[PINS];                    /* pulses in the ring (newest at recent_n - 1 mod RECENT) */
} fil_t;

static void uart_out(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    fil_t *f = param;
    if (f->out_len < QUEUE)
        f->out[f->out_len++] = (uint8_t)value;
    else
        f->out_lost++;
}

static void uart_xon(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq, (void)value;
    ((fil_t *)param)->xon = 1;
}

static void uart_xoff(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq, (void)value;
    ((fil_t *)param)->xon = 0;
}

static void pin_change(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    fil_t *f = ((fil_pin_t *)param)->f;
    int i = ((fil_pin_t *)param)->pin;
    int level = value ? 1 : 0;
    if (level == f->level[i])
        return;
    f->level[i] = level;
    uint64_t c = f->avr->cycle;
    if (level) {
        f->rise_at[i] = c;
        f->rises[i]++;
        return;
    }
    if (!f->rises[i])
        return;   /* a fall without its rise (not seen since power-on) */
    uint32_t w = (uint32_t)(c - f->rise_at[i]);
    f->last_rise[i] = f->rise_at[i];
    f->last_width[i] = w;
    f->pulses[i]++;
    size_t k = (f->log_head[i] + f->log_len[i]) % LOG;
    if (f->log_len[i] == LOG) {   /* full: the oldest goes */
        f->log_head[i] = (f->log_head[i] + 1) % LOG;
        f->log_lost[i]++;
    } else {
        f->log_len[i]++;
    }
    f->log_rise[i][k] = f->rise_at[i];
    f->log_width[i][k] = w;
    size_t r = f->recent_n[i]++ % RECENT;
    f->recent_rise[i][r] = f->rise_at[i];
    f->recent_width[i][r] = w;
}

static void logger(struct avr_t *a, const int level, const char *fmt, va_list ap)
{
    (void)a;
    if (level <= LOG_ERROR)   /* not the timer-mode notes of every boot */
        vfprintf(stderr, fmt, ap);
}

/* A sleeping CPU skips ahead to its next timer event (simavr would usleep for it). */
static void no_sleep(struct avr_t *a, avr_cycle_count_t how_long)
{
    (void)a, (void)how_long;
}

static void clear_host_side(fil_t *f)
{
    f->in_head = f->in_len = f->out_len = f->out_lost = 0;
    f->xon = 0;
    for (int i = 0; i < PINS; i++) {
        f->level[i] = 0;
        f->rise_at[i] = f->last_rise[i] = 0;
        f->last_width[i] = 0;
        f->rises[i] = f->pulses[i] = 0;
        f->log_head[i] = f->log_len[i] = 0;
        f->log_lost[i] = 0;
        f->recent_n[i] = 0;
    }
}

fil_t *fil_open(const char *elf, char *err, size_t errlen)
{
    static int logger_set;
    if (!logger_set) {
        avr_global_logger_set(logger);
        logger_set = 1;
    }
    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(elf, &fw) != 0) {
        snprintf(err, errlen, "cannot read the firmware ELF %s", elf);
        return NULL;
    }
    fil_t *f = calloc(1, sizeof *f);
    if (!f) {
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    f->avr = avr_make_mcu_by_name("atmega328p");
    if (!f->avr) {
        free(f);
        snprintf(err, errlen, "simavr has no atmega328p");
        return NULL;
    }
    avr_t *avr = f->avr;
    avr_init(avr);
    avr->frequency = FREQ;
    avr->log = 1;
    avr_load_firmware(avr, &fw);
    avr->frequency = FREQ;
    avr->sleep = no_sleep;
    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(AVR_UART_FLAG_POLL_SLEEP | AVR_UART_FLAG_STDIO);   /* else polling firmware runs 300x slower */
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    f->uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), uart_out, f);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON), uart_xon, f);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF), uart_xoff, f);
    for (int i = 0; i < PINS; i++) {
        f->pin[i].f = f;
        f->pin[i].pin = i;
        avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), i), pin_change, &f->pin[i]);
    }
    clear_host_side(f);
    f->state = cpu_Running;
    return f;
}

void fil_close(fil_t *f)
{
    if (!f)
        return;
    avr_terminate(f->avr);
    free(f->avr);
    free(f);
}

/* Power-on: the chip starts again (RAM lost, EEPROM kept), with the host's queues and pin records. */
void fil_power_on(fil_t *f)
{
    avr_reset(f->avr);
    avr_regbit_set(f->avr, f->avr->reset_flags.porf);
    clear_host_side(f);
    f->state = cpu_Running;
}

uint64_t fil_cycle(const fil_t *f) { return f->avr->cycle; }
uint32_t fil_frequency(void) { return FREQ; }
int fil_state(const fil_t *f) { return f->state; }

/* Queue bytes for UART0's receiver; they go in only while it takes them (never dropped here). */
size_t fil_write(fil_t *f, const uint8_t *buf, size_t n)
{
    if (f->in_head && f->in_len == 0)
        f->in_head = 0;
    if (f->in_head + f->in_len + n > QUEUE) {   /* compact, then take what fits */
        memmove(f->in, f->in + f->in_head, f->in_len);
        f->in_head = 0;
    }
    size_t room = QUEUE - f->in_head - f->in_len;
    if (n > room)
        n = room;
    memcpy(f->in + f->in_head + f->in_len, buf, n);
    f->in_len += n;
    return n;
}

size_t fil_pending_input(const fil_t *f) { return f->in_len; }

/* The chip's transmitted bytes since the last call (up to max); returns how many. */
size_t fil_read(fil_t *f, uint8_t *buf, size_t max)
{
    size_t n = f->out_len < max ? f->out_len : max;
    memcpy(buf, f->out, n);
    memmove(f->out, f->out + n, f->out_len - n);
    f->out_len -= n;
    return n;
}

static inline int run_one(fil_t *f)
{
    while (f->in_len && f->xon) {
        f->in_len--;
        avr_raise_irq(f->uart_in, f->in[f->in_head++]);
    }
    int s = avr_run(f->avr);
    if (s == cpu_Done || s == cpu_Crashed) {
        f->state = s;
        return -1;
    }
    return 0;
}

/* Run until the cycle counter reaches `cycle` (an instruction or a sleep may end a few cycles past it:
 * targets are absolute, so that never accumulates). 0, or -1 once the firmware crashed or stopped. */
int fil_run_to(fil_t *f, uint64_t cycle)
{
    if (f->state == cpu_Done || f->state == cpu_Crashed)
        return -1;
    while (f->avr->cycle < cycle)
        if (run_one(f))
            return -1;
    return 0;
}

/* Run until `pin` (0-3) has risen `count` times since power-on, at most until max_cycle:
 * 1 reached (the chip stops right after that edge's instruction), 0 not by max_cycle, -1 crashed. */
int fil_run_until_rise(fil_t *f, int pin, uint64_t count, uint64_t max_cycle)
{
    if (pin < 0 || pin >= PINS || f->state == cpu_Done || f->state == cpu_Crashed)
        return -1;
    while (f->rises[pin] < count) {
        if (f->avr->cycle >= max_cycle)
            return 0;
        if (run_one(f))
            return -1;
    }
    return 1;
}

uint64_t fil_rise_cycle(const fil_t *f, int pin) { return (pin >= 0 && pin < PINS) ? f->rise_at[pin] : 0; }

/* Per pin, the width (cycles) of the latest completed pulse that rose before cycle `before`
 * (0: none among the last RECENT). */
void fil_latest_before(const fil_t *f, uint64_t before, uint32_t width[PINS])
{
    for (int i = 0; i < PINS; i++) {
        width[i] = 0;
        size_t n = f->recent_n[i] < RECENT ? f->recent_n[i] : RECENT;
        for (size_t k = 0; k < n; k++) {
            size_t j = (f->recent_n[i] - 1 - k) % RECENT;
            if (f->recent_rise[i][j] < before) {
                width[i] = f->recent_width[i][j];
                break;
            }
        }
    }
}

/* The physics step: run to `cycle`, then per pin the latest completed pulse that rose before `before`
 * (UINT64_MAX: the latest of all) into width[4]. Returns fil_run_to's result. */
int fil_step(fil_t *f, uint64_t cycle, uint64_t before, uint32_t width[PINS])
{
    int r = fil_run_to(f, cycle);
    fil_latest_before(f, before, width);
    return r;
}

/* Latest completed pulse per pin: width (cycles), its rising-edge cycle, pulses completed. */
void fil_latest(const fil_t *f, uint32_t width[PINS], uint64_t rise[PINS], uint64_t count[PINS])
{
    for (int i = 0; i < PINS; i++) {
        width[i] = f->last_width[i];
        rise[i] = f->last_rise[i];
        count[i] = f->pulses[i];
    }
}

/* Drain up to max logged pulses of `pin` (oldest first): rising-edge cycle and width (cycles). */
size_t fil_pulses(fil_t *f, int pin, uint64_t *rise, uint32_t *width, size_t max)
{
    if (pin < 0 || pin >= PINS)
        return 0;
    size_t n = f->log_len[pin] < max ? f->log_len[pin] : max;
    for (size_t k = 0; k < n; k++) {
        size_t j = (f->log_head[pin] + k) % LOG;
        rise[k] = f->log_rise[pin][j];
        width[k] = f->log_width[pin][j];
    }
    f->log_head[pin] = (f->log_head[pin] + n) % LOG;
    f->log_len[pin] -= n;
    return n;
}

uint64_t fil_pulses_lost(const fil_t *f, int pin) { return (pin >= 0 && pin < PINS) ? f->log_lost[pin] : 0; }
size_t fil_output_lost(const fil_t *f) { return f->out_lost; }
