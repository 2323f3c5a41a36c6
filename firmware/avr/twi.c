/* The MPU-6050 on the TWI (I2C, 400 kHz), interrupt-driven: every WS_IMU_PERIOD_MS (from the 1 ms
 * clock's interrupt) one burst read of the 8 data bytes the roll needs (0x3D-0x44: accel y, accel z,
 * temp, gyro x, big-endian), after the set-up writes of boot (wake, DLPF, full scales) and a WHO_AM_I check.
 *
 * The bus waits for the chip (the master holds SCL low while TWINT is set), so this handler may run
 * late and costs the servo edges nothing: it never runs with interrupts disabled for longer than its
 * few dozen cycles, much less than the servo driver's EARLY margin, and never busy-waits. A sample
 * not yet taken by the main loop is never overwritten: the next read waits for it. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>
#include "board.h"
#include "ws_adapt.h"

#define TWI_HZ 400000UL
#define MPU_ADDR 0x68
#define MPU_WHO_AM_I 0x75
#define MPU_DATA WS_IMU_FIRST_REG
#define GO (_BV(TWINT) | _BV(TWEN) | _BV(TWIE))

/* Set-up writes (register, value), then WHO_AM_I, then the periodic burst. */
static const __flash uint8_t setup[][2] = {
    {0x6B, 0x00},                  /* PWR_MGMT_1: wake (reset value 0x40 = SLEEP), internal clock */
    {0x1A, WS_IMU_DLPF},           /* CONFIG: digital low-pass filter */
    {0x1B, WS_IMU_FS_SEL << 3},    /* GYRO_CONFIG: +-500 deg/s */
    {0x1C, WS_IMU_AFS_SEL << 3},   /* ACCEL_CONFIG: +-2 g */
};
#define SETUP_OPS (sizeof setup / sizeof setup[0])
#define OP_WHO SETUP_OPS
#define OP_DATA (SETUP_OPS + 1)

static volatile uint8_t op;        /* setup index, OP_WHO, then OP_DATA */
static volatile uint8_t busy, ready, idx, phase, tick;
static volatile uint8_t *buf;   /* the app's ws_imu_t bytes */
static volatile uint16_t errors;

static void start(void)
{
    busy = 1;
    idx = phase = 0;
    TWCR = _BV(TWINT) | _BV(TWSTA) | _BV(TWEN) | _BV(TWIE);
}

void twi_init(volatile uint8_t *into)
{
    buf = into;
    TWSR = 0;                                           /* prescaler 1 */
    TWBR = (uint8_t)((F_CPU / TWI_HZ - 16) / 2);        /* 12 at 16 MHz */
    op = 0;
    start();
}

/* From the 1 ms clock interrupt: the next burst read every WS_IMU_PERIOD_MS. */
void twi_tick(void)
{
    if (++tick < WS_IMU_PERIOD_MS)
        return;
    tick = 0;
    if (!busy && (op != OP_DATA || !ready))   /* a sample, or the set-up again after a failure */
        start();
}

static void finish(uint8_t ok)
{
    TWCR = _BV(TWINT) | _BV(TWEN) | _BV(TWSTO);
    busy = 0;
    if (!ok) {
        if (errors != 0xFFFFu)
            errors++;
        if (op < OP_DATA)   /* set-up failed: again from its start at the next tick */
            op = 0;
        return;
    }
    if (op < SETUP_OPS) {
        op++;
        start();            /* the next set-up write at once (the STOP is sent first) */
    } else if (op == OP_WHO) {
        if (buf[0] == MPU_ADDR)
            op = OP_DATA;
        else {              /* not an MPU-6050: again at the next tick */
            op = 0;
            if (errors != 0xFFFFu)
                errors++;
        }
    } else {
        ready = 1;
    }
}

ISR(TWI_vect)
{
    uint8_t n = op == OP_DATA ? WS_IMU_RAW_LEN : 1;
    switch (TWSR & 0xF8) {
    case 0x08:   /* START sent: SLA+W */
        TWDR = MPU_ADDR << 1;
        TWCR = GO;
        break;
    case 0x10:   /* repeated START: SLA+R */
        TWDR = (MPU_ADDR << 1) | 1;
        TWCR = GO;
        break;
    case 0x18:   /* SLA+W ACKed */
    case 0x28:   /* byte ACKed. Both alike, by our own count (phase): simavr 1.6 reports SLA+W as 0x28 */
        n = phase++;   /* (before finish(), which may start the next transaction) */
        if (n == 0) {                /* the register */
            TWDR = op < SETUP_OPS ? setup[op][0] : op == OP_WHO ? MPU_WHO_AM_I : MPU_DATA;
            TWCR = GO;
        } else if (op >= SETUP_OPS) {   /* a read: repeated START */
            TWCR = _BV(TWINT) | _BV(TWSTA) | _BV(TWEN) | _BV(TWIE);
        } else if (n == 1) {         /* a set-up write's value */
            TWDR = setup[op][1];
            TWCR = GO;
        } else {
            finish(1);
        }
        break;
    case 0x40:   /* SLA+R ACKed: ACK every byte but the last */
        TWCR = n > 1 ? GO | _BV(TWEA) : GO;
        break;
    case 0x50:   /* byte in, ACK sent */
        buf[idx++] = TWDR;
        TWCR = idx + 1 < n ? GO | _BV(TWEA) : GO;
        break;
    case 0x58:   /* last byte in, NACK sent */
        buf[idx] = TWDR;
        finish(1);
        break;
    default:     /* NACK, arbitration lost, bus error */
        finish(0);
        break;
    }
}

uint8_t twi_ready(void) { return ready; }

/* A new sample is in buf: taken (1); buf keeps it until the next call, then the next read may start. */
uint8_t twi_taken(void)
{
    static uint8_t taken;
    if (taken) {   /* the previous one was processed: free the buffer */
        taken = 0;
        ready = 0;
    }
    if (!ready)
        return 0;
    taken = 1;
    return 1;
}

uint16_t twi_errors(void)
{
    uint16_t v;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { v = errors; }
    return v;
}
