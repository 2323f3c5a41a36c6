/* avr_sim: the firmware ELF on an emulated ATmega328P (libsimavr, 16 MHz, cycle-exact).
 *
 * UART0 <-> a pseudo-terminal (raw), so pyserial talks to the emulated chip as to a Nano on USB.
 * Every level change of the servo pins D8-D11 (PB0-PB3) goes to a CSV file as `cycle,pin,level`
 * (cycle: CPU cycles since power-on at 16 MHz; pin: Arduino digital pin number).
 *
 *   avr_sim [--csv FILE] [--pty-link PATH] [--eeprom FILE] [--speed X] [--seconds S]
 *           [--bootloader HEX] [--reset-on-open] [ELF]
 *
 * Prints "PTY <path>" on stdout once the chip runs. SIGUSR1 resets the chip as a brown-out does
 * (RAM lost, EEPROM kept, BORF set in MCUSR); SIGTERM/SIGINT stop it, writing the EEPROM file back.
 * --speed 1 paces emulated time to the wall clock (upload timing), 0 (default) runs flat out.
 *
 * A Nano as it comes: --bootloader loads an Intel HEX bootloader (Optiboot at 0x7E00, the old
 * ATmegaBOOT at 0x7800) into the boot section and starts there at every reset (the BOOTRST fuse);
 * the application is the ELF if one is given, else blank flash (0xFF) that avrdude can program
 * through the bootloader (SPM). --reset-on-open resets the chip (EXTRF, the reset pin) each time a
 * program opens the pty, as the Nano's DTR line and its 100 nF capacitor do when the USB port opens. */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <pty.h>
#include <signal.h>
#include <stdint.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <sys/inotify.h>
#include <time.h>
#include <unistd.h>

#include <avr_eeprom.h>
#include <avr_ioport.h>
#include <avr_uart.h>
#include <sim_avr.h>
#include <sim_elf.h>
#include <sim_hex.h>
#include <sim_irq.h>
#include <sim_regbit.h>

#define FREQ 16000000UL
#define POLL_CYCLES 800          /* 50 µs of emulated time between pty polls */
#define FLUSH_CYCLES 160000      /* 10 ms */
#define SERVO_PINS 4
#define FIRST_ARDUINO_PIN 8      /* PB0 = D8 */

static avr_t *avr;
static int master_fd = -1;
static FILE *csv;
static volatile sig_atomic_t stop_flag, reset_flag;
static int xon;
static uint8_t inbuf[4096];
static size_t in_head, in_len;
static uint8_t outbuf[4096];
static size_t out_len;
static int last_level[SERVO_PINS];

static void on_signal(int sig)
{
    if (sig == SIGUSR1)
        reset_flag = 1;
    else
        stop_flag = 1;
}

static void uart_out(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    if (out_len < sizeof outbuf)
        outbuf[out_len++] = (uint8_t)value;
}

static void uart_xon(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq, (void)value, (void)param;
    xon = 1;
}

static void uart_xoff(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq, (void)value, (void)param;
    xon = 0;
}

static void pin_change(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    int i = (int)(intptr_t)param;
    int level = value ? 1 : 0;
    if (level == last_level[i])
        return;
    last_level[i] = level;
    if (csv)
        fprintf(csv, "%llu,%d,%d\n", (unsigned long long)avr->cycle, FIRST_ARDUINO_PIN + i, level);
}

static void pump_pty(avr_irq_t *uart_in)
{
    if (out_len) {
        ssize_t w = write(master_fd, outbuf, out_len);
        if (w > 0) {
            memmove(outbuf, outbuf + w, out_len - (size_t)w);
            out_len -= (size_t)w;
        }
    }
    if (in_len == 0) {
        ssize_t r = read(master_fd, inbuf, sizeof inbuf);
        if (r > 0) {
            in_head = 0;
            in_len = (size_t)r;
        }
    }
    while (in_len && xon) {   /* only while the UART takes bytes: never dropped by the harness */
        avr_raise_irq(uart_in, inbuf[in_head++]);
        in_len--;
    }
}

/* simavr's messages go to stderr, warnings and errors only: stdout carries the PTY line. */
static int invalid_opcodes;
static void logger(struct avr_t *a, const int level, const char *fmt, va_list ap)
{
    (void)a;
    if (level > LOG_WARNING)
        return;
    if (strstr(fmt, "Invalid Opcode") && ++invalid_opcodes > 1)
        return;   /* blank flash (0xFFFF words) runs into the boot section: said once, not 16000 times */
    vfprintf(stderr, fmt, ap);
}

/* A reset with one MCUSR flag set (RAM lost, EEPROM kept); the input not yet given to the UART is
 * dropped, as the bytes a resetting chip does not take. */
static void chip_reset(avr_regbit_t flag, const char *why)
{
    in_len = 0;
    xon = 0;
    avr_reset(avr);
    avr_regbit_set(avr, flag);
    fprintf(stderr, "avr_sim: reset (%s) at cycle %llu\n", why, (unsigned long long)avr->cycle);
}

/* The pty was opened by a program since the last look (inotify IN_OPEN on the slave). */
static int opened(int ifd)
{
    char buf[sizeof(struct inotify_event) + 256];
    int any = 0;
    while (read(ifd, buf, sizeof buf) > 0)
        any = 1;
    return any;
}

/* Load an Intel HEX bootloader into flash; reset starts there. Returns 0 on success. */
static int load_bootloader(const char *path)
{
    ihex_chunk_p chunks = NULL;
    int n = read_ihex_chunks(path, &chunks);
    if (n <= 0) {
        fprintf(stderr, "avr_sim: cannot read the bootloader %s\n", path);
        return -1;
    }
    uint32_t start = UINT32_MAX;
    for (int i = 0; i < n; i++) {
        if (chunks[i].baseaddr + chunks[i].size > avr->flashend + 1) {
            fprintf(stderr, "avr_sim: %s does not fit the flash\n", path);
            free_ihex_chunks(chunks);
            return -1;
        }
        memcpy(avr->flash + chunks[i].baseaddr, chunks[i].data, chunks[i].size);
        if (chunks[i].baseaddr < start)
            start = chunks[i].baseaddr;
    }
    free_ihex_chunks(chunks);
    avr->reset_pc = start;              /* BOOTRST: every reset enters the bootloader */
    avr->codeend = avr->flashend;       /* the whole flash may run (and be programmed) */
    fprintf(stderr, "avr_sim: bootloader %s at 0x%04x\n", path, (unsigned)start);
    return 0;
}

/* simavr's own sleep callback calls usleep for the time the CPU sleeps: that would tie emulated
 * time to the wall clock. The harness paces itself (--speed), so a sleeping CPU just skips ahead. */
static void no_sleep(struct avr_t *a, avr_cycle_count_t how_long)
{
    (void)a, (void)how_long;
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + ts.tv_nsec * 1e-9;
}

/* --speed: hold emulated time to the wall clock x speed. The CPU may jump up to about 1 ms of
 * emulated time per step while it sleeps, so nap as long as it is ahead (0.2 ms at a time, polling
 * the pty in between), not one nap per poll. */
static void pace(double t0, uint64_t c0, double speed, avr_irq_t *uart_in)
{
    for (;;) {
        double ahead = (double)(avr->cycle - c0) / FREQ / speed - (now_s() - t0);
        if (ahead <= 0.0002 || stop_flag)
            return;
        struct timespec ts = {0, (long)((ahead < 0.0004 ? ahead : 0.0002) * 1e9)};
        nanosleep(&ts, NULL);
        pump_pty(uart_in);
    }
}

static void usage(void)
{
    fprintf(stderr, "usage: avr_sim [--csv FILE] [--pty-link PATH] [--eeprom FILE] [--speed X] "
                    "[--seconds S] [--bootloader HEX] [--reset-on-open] [firmware.elf]\n");
    exit(2);
}

int main(int argc, char **argv)
{
    const char *csv_path = NULL, *link_path = NULL, *eeprom_path = NULL, *elf = NULL, *boot_path = NULL;
    double speed = 0, seconds = 0;
    int reset_on_open = 0;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--csv") && i + 1 < argc)
            csv_path = argv[++i];
        else if (!strcmp(argv[i], "--pty-link") && i + 1 < argc)
            link_path = argv[++i];
        else if (!strcmp(argv[i], "--eeprom") && i + 1 < argc)
            eeprom_path = argv[++i];
        else if (!strcmp(argv[i], "--speed") && i + 1 < argc)
            speed = atof(argv[++i]);
        else if (!strcmp(argv[i], "--seconds") && i + 1 < argc)
            seconds = atof(argv[++i]);
        else if (!strcmp(argv[i], "--bootloader") && i + 1 < argc)
            boot_path = argv[++i];
        else if (!strcmp(argv[i], "--reset-on-open"))
            reset_on_open = 1;
        else if (argv[i][0] == '-' || elf)
            usage();
        else
            elf = argv[i];
    }
    if ((!elf && !boot_path) || speed < 0 || seconds < 0)
        usage();

    avr_global_logger_set(logger);
    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf && elf_read_firmware(elf, &fw) != 0) {
        fprintf(stderr, "avr_sim: cannot read ELF %s\n", elf);
        return 1;
    }
    avr = avr_make_mcu_by_name("atmega328p");
    if (!avr) {
        fprintf(stderr, "avr_sim: simavr has no atmega328p\n");
        return 1;
    }
    avr_init(avr);
    avr->frequency = FREQ;
    avr->log = 1;
    if (elf)
        avr_load_firmware(avr, &fw);
    else
        memset(avr->flash, 0xFF, avr->flashend + 1);   /* erased flash */
    avr->frequency = FREQ;
    avr->sleep = no_sleep;
    if (boot_path) {
        if (load_bootloader(boot_path) != 0)
            return 1;
        avr_reset(avr);
        avr_regbit_set(avr, avr->reset_flags.porf);   /* power-on: the bootloader starts the application */
    }

    if (eeprom_path) {
        uint8_t ee[1024];
        FILE *f = fopen(eeprom_path, "rb");
        if (f) {
            size_t n = fread(ee, 1, sizeof ee, f);
            fclose(f);
            if (n != sizeof ee) {
                fprintf(stderr, "avr_sim: %s: expected 1024 bytes, got %zu\n", eeprom_path, n);
                return 1;
            }
            avr_eeprom_desc_t d = {.ee = ee, .offset = 0, .size = sizeof ee};
            avr_ioctl(avr, AVR_IOCTL_EEPROM_SET, &d);
            avr_reset(avr);   /* boot again with that EEPROM */
        }
    }

    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(AVR_UART_FLAG_POLL_SLEEP | AVR_UART_FLAG_STDIO);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    avr_irq_t *uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), uart_out, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON), uart_xon, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF), uart_xoff, NULL);

    if (csv_path) {
        csv = fopen(csv_path, "w");
        if (!csv) {
            fprintf(stderr, "avr_sim: cannot write %s: %s\n", csv_path, strerror(errno));
            return 1;
        }
        setvbuf(csv, NULL, _IOFBF, 1 << 16);
        fprintf(csv, "cycle,pin,level\n");
    }
    for (int i = 0; i < SERVO_PINS; i++)
        avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), i), pin_change,
                                (void *)(intptr_t)i);

    int slave_fd;
    char name[256];
    if (openpty(&master_fd, &slave_fd, name, NULL, NULL) != 0) {
        fprintf(stderr, "avr_sim: openpty: %s\n", strerror(errno));
        return 1;
    }
    struct termios tio;
    tcgetattr(slave_fd, &tio);
    cfmakeraw(&tio);
    tcsetattr(slave_fd, TCSANOW, &tio);   /* slave stays open here: a host close is no hangup */
    fcntl(master_fd, F_SETFL, fcntl(master_fd, F_GETFL) | O_NONBLOCK);
    if (link_path) {
        unlink(link_path);
        if (symlink(name, link_path) != 0) {
            fprintf(stderr, "avr_sim: symlink %s: %s\n", link_path, strerror(errno));
            return 1;
        }
    }
    int ifd = -1;
    if (reset_on_open) {
        ifd = inotify_init1(IN_NONBLOCK | IN_CLOEXEC);
        if (ifd < 0 || inotify_add_watch(ifd, name, IN_OPEN) < 0) {
            fprintf(stderr, "avr_sim: inotify on %s: %s\n", name, strerror(errno));
            return 1;
        }
    }
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGUSR1, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);
    printf("PTY %s\n", name);
    fflush(stdout);

    double t0 = now_s();
    uint64_t c0 = avr->cycle, next_poll = 0, next_flush = 0;
    uint64_t end_cycle = seconds > 0 ? (uint64_t)(seconds * FREQ) : UINT64_MAX;
    int state = cpu_Running;
    while (!stop_flag && avr->cycle < end_cycle) {
        state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed)
            break;
        if (avr->cycle < next_poll)
            continue;
        next_poll = avr->cycle + POLL_CYCLES;
        if (ifd >= 0 && opened(ifd))
            chip_reset(avr->reset_flags.extrf, "port opened: DTR");
        pump_pty(uart_in);
        if (reset_flag) {
            reset_flag = 0;
            chip_reset(avr->reset_flags.borf, "brown-out");   /* the fault modelled: a brown-out */
        }
        if (csv && avr->cycle >= next_flush) {
            next_flush = avr->cycle + FLUSH_CYCLES;
            fflush(csv);
        }
        if (speed > 0)
            pace(t0, c0, speed, uart_in);
    }
    if (csv)
        fclose(csv);
    if (eeprom_path) {
        uint8_t ee[1024];
        avr_eeprom_desc_t d = {.ee = ee, .offset = 0, .size = sizeof ee};
        avr_ioctl(avr, AVR_IOCTL_EEPROM_GET, &d);
        FILE *f = fopen(eeprom_path, "wb");
        if (!f || fwrite(d.ee, 1, sizeof ee, f) != sizeof ee)
            fprintf(stderr, "avr_sim: cannot write %s\n", eeprom_path);
        if (f)
            fclose(f);
    }
    if (link_path)
        unlink(link_path);
    if (state == cpu_Crashed) {
        fprintf(stderr, "avr_sim: the firmware crashed at cycle %llu\n", (unsigned long long)avr->cycle);
        return 3;
    }
    return 0;
}
