/* The emulated stand board: the firmware image on simavr's ATmega2560, wired to emulated parts.
 *
 *   stand_harness FIRMWARE.hex --uart-fd N [--time-scale X] [--physics-period-us U]
 *
 * It loads the very .hex that `make firmware` produced (the image avrdude flashes), serves the
 * MCU's UART0 on the pty master it is handed (fd N; bench/sim/stand/avr.py makes the pty), and
 * plays the board's parts on the MCU's pins:
 *
 *   HX711 x2 (thrust, torque)  answers the firmware's bit-banged PD_SCK on PA0 with 24-bit counts
 *                              on DOUT PA1 / PA2, a new conversion every 12.5 ms (80 SPS)
 *   divider, ACS758, NTC       millivolts on ADC0 / ADC1 / ADC2
 *   optical tach               one pulse per revolution on ICP4 (PL0)
 *   ESC                        measures the pulse width on OC1A (PB5) in emulated cycles
 *
 * ONE PHYSICS: the motor, prop, supply and sensor readings are not modelled here. Every
 * physics period of emulated time the harness writes "P <t_us> <esc_us>" on stdout (the ESC
 * pulse width it measured, 0 if no signal) and blocks for the reply "R <thrust_n> <torque_nm>
 * <volt_v> <cur_a> <rpm> <temp_c>" on stdin: bench.sim.stand.physics.StandPhysics stepped by
 * Python, the same model the Python twin runs. The harness only turns those values into pin
 * signals through the parts' transfer functions (below, with the part numbers).
 *
 * Also on stdout: "W <t_us> <width_us>" when the ESC pulse width changes (the emulated time of
 * the pulse's rising edge), "L <t_us>" when a command line's '\n' enters the UART, "READY".
 * Emulated time runs at --time-scale times the wall clock; when the host machine cannot keep
 * up, it runs slower rather than bursting to catch up (as the Python twin's clock).
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <poll.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "avr_adc.h"
#include "avr_ioport.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_hex.h"
#include "sim_time.h"

/* ---- the parts' transfer functions (docs/stand-firmware.md, Bill of materials) ---- */
/* HX711 gain 128, cells at 1.0 mV/V, ratiometric: 2^23 * 256 * 1e-3 counts at full load */
#define FULL_LOAD_COUNTS 2147483.6
#define THRUST_CELL_FULL_N 49.03325   /* 5 kg */
#define TORQUE_CELL_FULL_NM 0.392266  /* 1 kg at 40 mm */
#define HX711_ZERO_COUNTS 8000.0      /* the bridge's own imbalance; TARE removes it */
#define HX711_PERIOD_US 12500         /* 80 SPS */
#define DIVIDER_RATIO 11.0            /* 100k / 10k */
#define ACS758_ZERO_MV 600.0          /* ACS758LCB-100U at 5 V */
#define ACS758_MV_PER_A 40.0
#define NTC_R25 10000.0
#define NTC_BETA 3950.0
#define NTC_PULLUP 10000.0
#define VREF_MV 5000.0
#define TACH_MIN_RPM 240.0 /* below it the firmware reads the rotor as stopped anyway */
#define TACH_PULSE_US 20
#define ESC_LOSS_US 50000 /* no rising edge for this long: no signal */

static avr_t *avr;
static FILE *to_py;
static int uart_fd = -1;
static double time_scale = 1.0;
static uint32_t physics_period_us = 2500;

/* ------------------------------------------------------------------ time */
static double wall_s(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + ts.tv_nsec * 1e-9;
}
static uint64_t emu_us(void) { return avr->cycle / (avr->frequency / 1000000); }

/* ------------------------------------------------------------------ UART <-> pty */
static avr_irq_t *uart_in;
static int uart_xoff;
static uint8_t rx_q[65536];
static size_t rx_head, rx_tail;
static uint8_t tx_q[1 << 20];
static size_t tx_n;

static void uart_out_cb(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq, (void)param;
    if (tx_n < sizeof tx_q) tx_q[tx_n++] = (uint8_t)value; /* beyond 1 MB the host is gone */
}
static void uart_xon_cb(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq, (void)param, (void)value;
    uart_xoff = 0;
}
static void uart_xoff_cb(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq, (void)param;
    uart_xoff = value != 0;
}

static void pump_uart(void) {
    if (rx_head == rx_tail) {
        rx_head = rx_tail = 0;
        ssize_t n = read(uart_fd, rx_q, sizeof rx_q);
        if (n > 0) rx_tail = (size_t)n;
    }
    while (rx_head < rx_tail && !uart_xoff) {
        uint8_t b = rx_q[rx_head++];
        avr_raise_irq(uart_in, b);
        if (b == '\n') fprintf(to_py, "L %llu\n", (unsigned long long)emu_us());
    }
    if (tx_n) {
        ssize_t n = write(uart_fd, tx_q, tx_n);
        if (n > 0) {
            memmove(tx_q, tx_q + n, tx_n - (size_t)n);
            tx_n -= (size_t)n;
        } else if (n < 0 && errno != EAGAIN) {
            tx_n = 0;
        }
    }
}

/* ------------------------------------------------------------------ ESC pin */
static avr_cycle_count_t esc_rise, esc_last_rise;
static double esc_width_us, esc_reported_us = -1;
static int esc_level;

static void esc_pin_cb(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq, (void)param;
    if (value && !esc_level) {
        esc_rise = avr->cycle;
        esc_last_rise = avr->cycle;
    } else if (!value && esc_level) {
        /* to 1 us (an ESC's own resolution): simavr's edges land a few cycles either side of the
         * timer's 0.5 us tick, which would otherwise show as 1000.5 us now and then */
        esc_width_us = round((double)(avr->cycle - esc_rise) / (avr->frequency / 1e6));
        if (esc_width_us != esc_reported_us) {
            esc_reported_us = esc_width_us;
            fprintf(to_py, "W %llu %.0f\n", (unsigned long long)(esc_rise / (avr->frequency / 1000000)), esc_width_us);
        }
    }
    esc_level = value != 0;
}

static double esc_signal_us(void) {
    if (esc_last_rise == 0 || avr->cycle - esc_last_rise > avr_usec_to_cycles(avr, ESC_LOSS_US)) return 0.0;
    return esc_width_us;
}

/* ------------------------------------------------------------------ HX711 pair */
static avr_irq_t *hx_dout[2];
static int32_t hx_next[2], hx_latch[2];
static int hx_bit = -1; /* -1: no conversion waiting; 0..24 clock pulses seen */
static int hx_sck;

static void hx_set_dout(int v0, int v1) {
    avr_raise_irq(hx_dout[0], v0);
    avr_raise_irq(hx_dout[1], v1);
}

static avr_cycle_count_t hx_convert(avr_t *a, avr_cycle_count_t when, void *param) {
    (void)param;
    if (hx_bit <= 0) { /* not mid-read: a new conversion, DOUT low */
        hx_latch[0] = hx_next[0];
        hx_latch[1] = hx_next[1];
        hx_bit = 0;
        hx_set_dout(0, 0);
    }
    return when + avr_usec_to_cycles(a, HX711_PERIOD_US);
}

static void hx_sck_cb(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq, (void)param;
    int rising = value && !hx_sck;
    hx_sck = value != 0;
    if (!rising || hx_bit < 0) return;
    if (hx_bit < 24) { /* the next bit, MSB first, on the rising edge */
        int shift = 23 - hx_bit;
        hx_set_dout((hx_latch[0] >> shift) & 1, (hx_latch[1] >> shift) & 1);
        hx_bit++;
    } else { /* the 25th pulse: gain 128 next; DOUT high until the next conversion */
        hx_set_dout(1, 1);
        hx_bit = -1;
    }
}

static int32_t counts(double value, double full_scale) {
    double c = value / full_scale * FULL_LOAD_COUNTS + HX711_ZERO_COUNTS;
    if (c > 8388607.0) c = 8388607.0;
    if (c < -8388608.0) c = -8388608.0;
    return (int32_t)lround(c);
}

/* ------------------------------------------------------------------ analog and tach */
static avr_irq_t *adc_in[3];
static avr_irq_t *tach_pin;
static double tach_rpm;
static int tach_scheduled;

static void set_mv(int ch, double mv) {
    if (mv < 0) mv = 0;
    if (mv > VREF_MV) mv = VREF_MV;
    avr_raise_irq(adc_in[ch], (uint32_t)lround(mv));
}

static avr_cycle_count_t tach_edge(avr_t *a, avr_cycle_count_t when, void *param);
static avr_cycle_count_t tach_fall(avr_t *a, avr_cycle_count_t when, void *param) {
    (void)a, (void)when, (void)param;
    avr_raise_irq(tach_pin, 0);
    return 0;
}
static avr_cycle_count_t tach_edge(avr_t *a, avr_cycle_count_t when, void *param) {
    (void)param;
    if (tach_rpm < TACH_MIN_RPM) {
        tach_scheduled = 0;
        return 0;
    }
    avr_raise_irq(tach_pin, 1);
    avr_cycle_timer_register_usec(a, TACH_PULSE_US, tach_fall, NULL);
    return when + (avr_cycle_count_t)llround(60.0 / tach_rpm * a->frequency);
}

/* ------------------------------------------------------------------ physics over the pipe */
static avr_cycle_count_t physics_tick(avr_t *a, avr_cycle_count_t when, void *param) {
    (void)param;
    fprintf(to_py, "P %llu %.2f\n", (unsigned long long)emu_us(), esc_signal_us());
    fflush(to_py);
    char line[256];
    double thrust, torque, volt, cur, rpm, temp;
    if (!fgets(line, sizeof line, stdin) ||
        sscanf(line, "R %lf %lf %lf %lf %lf %lf", &thrust, &torque, &volt, &cur, &rpm, &temp) != 6) {
        exit(0); /* Python closed the pipe: the board is switched off */
    }
    hx_next[0] = counts(thrust, THRUST_CELL_FULL_N);
    hx_next[1] = counts(torque, TORQUE_CELL_FULL_NM);
    set_mv(0, volt / DIVIDER_RATIO * 1000.0);
    set_mv(1, ACS758_ZERO_MV + ACS758_MV_PER_A * cur);
    double r = NTC_R25 * exp(NTC_BETA * (1.0 / (temp + 273.15) - 1.0 / 298.15));
    set_mv(2, VREF_MV * r / (r + NTC_PULLUP));
    tach_rpm = rpm;
    if (!tach_scheduled && rpm >= TACH_MIN_RPM) {
        tach_scheduled = 1;
        avr_cycle_timer_register(a, (avr_cycle_count_t)llround(60.0 / rpm * a->frequency), tach_edge, NULL);
    }
    return when + avr_usec_to_cycles(a, physics_period_us);
}

/* ------------------------------------------------------------------ pacing */
static double wall0;
static uint64_t emu0;
#define SERVICE_US 1000
#define MAX_LAG_S 0.1

static avr_cycle_count_t service(avr_t *a, avr_cycle_count_t when, void *param) {
    (void)param;
    pump_uart();
    fflush(to_py);
    double due = wall0 + (double)(emu_us() - emu0) * 1e-6 / time_scale;
    double now = wall_s();
    if (due > now) {
        struct timespec ts = {(time_t)(due - now), (long)((due - now - (time_t)(due - now)) * 1e9)};
        nanosleep(&ts, NULL);
    } else if (now - due > MAX_LAG_S) { /* starved: slow the clock, no burst */
        wall0 = now;
        emu0 = emu_us();
    }
    return when + avr_usec_to_cycles(a, SERVICE_US);
}

static void no_sleep(avr_t *a, avr_cycle_count_t howlong) { (void)a, (void)howlong; }

int main(int argc, char **argv) {
    const char *hex = NULL;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--uart-fd") && i + 1 < argc) uart_fd = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--time-scale") && i + 1 < argc) time_scale = atof(argv[++i]);
        else if (!strcmp(argv[i], "--physics-period-us") && i + 1 < argc) physics_period_us = (uint32_t)atoi(argv[++i]);
        else hex = argv[i];
    }
    if (!hex || uart_fd < 0 || !(time_scale > 0) || physics_period_us < 100) {
        fprintf(stderr, "usage: stand_harness FIRMWARE.hex --uart-fd N [--time-scale X] [--physics-period-us U]\n");
        return 2;
    }
    /* simavr prints to stdout; our stdout is the pipe to Python: keep it to ourselves */
    int pipe_fd = dup(1);
    dup2(2, 1);
    to_py = fdopen(pipe_fd, "w");
    fcntl(uart_fd, F_SETFL, fcntl(uart_fd, F_GETFL) | O_NONBLOCK);

    avr = avr_make_mcu_by_name("atmega2560");
    if (!avr) return 1;
    avr_init(avr);
    avr->frequency = 16000000;
    avr->vcc = avr->avcc = avr->aref = 5000;
    avr->sleep = no_sleep; /* the pacing below keeps time, not simavr's usleep */
    ihex_chunk_p chunks = NULL;
    int n = read_ihex_chunks(hex, &chunks);
    if (n <= 0) {
        fprintf(stderr, "stand_harness: cannot read %s\n", hex);
        return 1;
    }
    for (int i = 0; i < n; i++) {
        if (chunks[i].baseaddr + chunks[i].size > avr->flashend + 1) {
            fprintf(stderr, "stand_harness: %s does not fit the flash\n", hex);
            return 1;
        }
        memcpy(avr->flash + chunks[i].baseaddr, chunks[i].data, chunks[i].size);
    }
    avr->pc = 0;
    avr->codeend = avr->flashend;

    uint32_t flags = 0; /* no stdout echo, no polling usleep */
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), uart_out_cb, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON), uart_xon_cb, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF), uart_xoff_cb, NULL);

    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 5), esc_pin_cb, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('A'), 0), hx_sck_cb, NULL);
    hx_dout[0] = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('A'), 1);
    hx_dout[1] = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('A'), 2);
    hx_set_dout(1, 1);
    for (int ch = 0; ch < 3; ch++) adc_in[ch] = avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0 + ch);
    tach_pin = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('L'), 0);
    avr_raise_irq(tach_pin, 0);

    avr_cycle_timer_register_usec(avr, physics_period_us, physics_tick, NULL);
    avr_cycle_timer_register_usec(avr, HX711_PERIOD_US, hx_convert, NULL);
    avr_cycle_timer_register_usec(avr, SERVICE_US, service, NULL);
    physics_tick(avr, 0, NULL); /* sensors valid from the first instruction */

    signal(SIGPIPE, SIG_IGN);
    fprintf(to_py, "READY\n");
    fflush(to_py);
    wall0 = wall_s();
    emu0 = 0;
    for (;;) {
        int state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) {
            fprintf(stderr, "stand_harness: the MCU stopped (state %d)\n", state);
            return 1;
        }
    }
}
