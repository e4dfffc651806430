/* The thrust stand's firmware: protocol v1 (docs/stand-protocol.md) and the stand's own safety.
 *
 * The main loop sleeps until an interrupt, then: answers every complete command line (§ Host ->
 * stand commands), runs the 1 ms tick (readings, the watchdog, the limits: § Behaviour the host
 * relies on) and sends the samples the stream clock made due (§ Sample). Safety lives here, not
 * on the host: the watchdog, the limits, the latches and the e-stop cut the ESC output to
 * 1000 us whatever the host does, and a hung loop is reset by the AVR's hardware watchdog
 * (the ESC pin floats: the ESC sees no signal and stops the motor).
 *
 * No dynamic allocation anywhere: every buffer is static (a test checks the ELF for malloc).
 */
#include "config.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/wdt.h>
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <string.h>

#include "board.h"
#include "proto.h"

/* § Sample, flags: bits 0..3 as the document; 4..6 say which readings are fresh (new since the
 * previous sample) - the HX711s convert at 80 SPS, the tach only on an edge, the NTC at 10 Hz */
#define FLAG_RUNNING 0x01
#define FLAG_ESTOP 0x02
#define FLAG_FAULT 0x04
#define FLAG_WATCHDOG 0x08
#define FLAG_LOAD_FRESH 0x10
#define FLAG_RPM_FRESH 0x20
#define FLAG_TEMP_FRESH 0x40

/* § Host -> stand commands, error codes */
enum { ERR_CHECKSUM = 1, ERR_UNKNOWN, ERR_ARGS, ERR_RANGE, ERR_BUSY, ERR_LATCHED };
static const char *const ERR_TEXT[] = {
    "", "checksum", "unknown command", "bad arguments", "out of range", "busy (motor running)", "latched (send CLR)",
};

/* § Host -> stand commands, LIM: the names, and the stand's hard range of each (the host's
 * ceilings widened by the 10 % margin; § Safety limits: hard ranges). At boot every limit is at
 * its ceiling (VOLT_MIN at its floor), so the stand is guarded before a host sets anything. */
enum { L_CUR_MAX, L_VOLT_MIN, L_VOLT_MAX, L_THRUST_MAX, L_RPM_MAX, L_TEMP_MAX, L_THR_MAX, N_LIMITS };
static const char *const LIMIT_NAME[N_LIMITS] = {
    "CUR_MAX", "VOLT_MIN", "VOLT_MAX", "THRUST_MAX", "RPM_MAX", "TEMP_MAX", "THR_MAX",
};
static const float LIMIT_LO[N_LIMITS] = {0.0f, 13.5f, 13.5f, 0.0f, 0.0f, 0.0f, 1000.0f};
static const float LIMIT_HI[N_LIMITS] = {60.5f, 29.7f, 29.7f, 33.0f, 44550.0f, 132.0f, 2000.0f};
static const bool LIMIT_LO_INCLUSIVE[N_LIMITS] = {false, true, false, false, false, false, false};
static float limit[N_LIMITS] = {60.5f, 13.5f, 29.7f, 33.0f, 44550.0f, 132.0f, 2000.0f};

/* ----------------------------------------------------------------------- state */
static uint16_t throttle_us = THR_MIN_US; /* what the ESC pin outputs (from the next frame) */
static uint32_t motor_off_since_ms;       /* when the output last went to 1000 us */
static uint16_t rate_hz;
static uint32_t seq;
static uint16_t wdt_ms = WDT_DEFAULT_MS;
static uint32_t last_cmd_ms;
static bool latch_estop, latch_fault, latch_wdt;

/* readings, SI units, refreshed by the 1 ms tick */
static struct {
    float thrust_n, torque_nm, volt_v, cur_a, rpm, temp_c;
} rd;
static uint8_t fresh; /* FLAG_*_FRESH bits since the last sample */

/* the last LOAD_WINDOW conversions of both cells (TARE and CAL average them) */
static int32_t win_thrust[LOAD_WINDOW], win_torque[LOAD_WINDOW];
static uint8_t win_n, win_i;
static int32_t raw_thrust, raw_torque;
static float tare_thrust, tare_torque; /* counts */
static float adc_volt, adc_cur, adc_ntc;

/* scale factors: nominal until CAL stores measured ones (EEPROM, with a CRC) */
typedef struct {
    uint16_t magic;
    float thrust_n_per_count, torque_nm_per_count, volt_per_count, amp_per_count, cur_zero_counts;
    uint8_t crc;
} cal_t;
#define CAL_MAGIC 0x5354
#define CAL_ADDR 0
static cal_t cal;

static const char *serial_number = "M2560-0001";

/* ----------------------------------------------------------------------- output */
static void send(line_t *l) {
    line_end(l);
    uart_write(l->buf, l->n);
}

static void reply_ok0(const char *cmd) {
    line_t l;
    line_begin(&l, "OK");
    line_str(&l, cmd);
    send(&l);
}

static void reply_err(const char *cmd, uint8_t code, const char *text) {
    line_t l;
    line_begin(&l, "ERR");
    line_str(&l, cmd);
    line_u32(&l, code);
    line_str(&l, text ? text : ERR_TEXT[code]);
    send(&l);
}

/* ----------------------------------------------------------------------- the ESC and safety */
static void set_throttle(uint16_t us) {
    if (us == THR_MIN_US && throttle_us != THR_MIN_US) motor_off_since_ms = clock_ms();
    throttle_us = us;
    esc_set_us(us);
}

static void cut(void) { set_throttle(THR_MIN_US); }

static bool latched(void) { return latch_estop || latch_fault || latch_wdt; }

static uint8_t status_flags(void) {
    return (uint8_t)((throttle_us > THR_MIN_US ? FLAG_RUNNING : 0) | (latch_estop ? FLAG_ESTOP : 0) |
                     (latch_fault ? FLAG_FAULT : 0) | (latch_wdt ? FLAG_WATCHDOG : 0));
}

/* § Behaviour the host relies on, Watchdog: the ESC above 1000 us and no valid command for the
 * period -> 1000 us, latched, EV,<t_us>,WDT,<ms> */
static void watchdog_check(void) {
    if (throttle_us > THR_MIN_US && clock_ms() - last_cmd_ms > wdt_ms) {
        cut();
        latch_wdt = true;
        line_t l;
        line_begin(&l, "EV");
        line_stamp(&l, clock_now());
        line_str(&l, "WDT");
        line_u32(&l, wdt_ms);
        send(&l);
    }
}

/* the stand-side limits, in the document's order; the first one broken while the motor runs
 * cuts it and latches (EV,<t_us>,LIM,<name>,<value>) */
static void limits_check(void) {
    if (throttle_us <= THR_MIN_US) return;
    int8_t hit = -1;
    float value = 0.0f;
    if (rd.cur_a > limit[L_CUR_MAX]) hit = L_CUR_MAX, value = rd.cur_a;
    else if (rd.volt_v < limit[L_VOLT_MIN]) hit = L_VOLT_MIN, value = rd.volt_v;
    else if (rd.volt_v > limit[L_VOLT_MAX]) hit = L_VOLT_MAX, value = rd.volt_v;
    else if (rd.thrust_n > limit[L_THRUST_MAX]) hit = L_THRUST_MAX, value = rd.thrust_n;
    else if (rd.rpm > limit[L_RPM_MAX]) hit = L_RPM_MAX, value = rd.rpm;
    else if (rd.temp_c > limit[L_TEMP_MAX]) hit = L_TEMP_MAX, value = rd.temp_c;
    if (hit < 0) return;
    cut();
    latch_fault = true;
    line_t l;
    line_begin(&l, "EV");
    line_stamp(&l, clock_now());
    line_str(&l, "LIM");
    line_str(&l, LIMIT_NAME[hit]);
    line_fixed(&l, value, 3);
    send(&l);
}

/* ----------------------------------------------------------------------- readings */
static float ntc_temp_c(float counts) {
    /* divider: V = Vref R / (R + R_pullup); Beta equation 1/T = 1/T25 + ln(R/R25)/B */
    if (counts < 1.0f) counts = 1.0f;
    if (counts > 1022.0f) counts = 1022.0f;
    float r = NTC_PULLUP_OHM * counts / (1024.0f - counts);
    return 1.0f / (1.0f / 298.15f + logf(r / NTC_R25_OHM) / NTC_BETA_K) - 273.15f;
}

static float window_mean(const int32_t *w) {
    int32_t s = 0;
    uint8_t n = win_n ? win_n : 1;
    for (uint8_t i = 0; i < n; i++) s += w[i];
    return (float)s / (float)n;
}

static void readings_update(void) {
    static uint32_t temp_at_ms;
    if (hx711_ready()) {
        hx711_read(&raw_thrust, &raw_torque);
        win_thrust[win_i] = raw_thrust;
        win_torque[win_i] = raw_torque;
        win_i = (uint8_t)((win_i + 1) % LOAD_WINDOW);
        if (win_n < LOAD_WINDOW) win_n++;
        rd.thrust_n = ((float)raw_thrust - tare_thrust) * cal.thrust_n_per_count;
        rd.torque_nm = ((float)raw_torque - tare_torque) * cal.torque_nm_per_count;
        fresh |= FLAG_LOAD_FRESH;
    }
    adc_means(&adc_volt, &adc_cur, &adc_ntc);
    rd.volt_v = adc_volt * cal.volt_per_count;
    rd.cur_a = (adc_cur - cal.cur_zero_counts) * cal.amp_per_count;
    bool tach_fresh = false;
    uint32_t period = tach_period(&tach_fresh);
    if (tach_fresh) {
        rd.rpm = period ? 60.0f * 2.0e6f / ((float)period * TACH_PULSES_PER_REV) : 0.0f;
        fresh |= FLAG_RPM_FRESH;
    }
    uint32_t now = clock_ms();
    if (now - temp_at_ms >= TEMP_PERIOD_MS) {
        temp_at_ms = now;
        rd.temp_c = ntc_temp_c(adc_ntc);
        fresh |= FLAG_TEMP_FRESH;
    }
}

/* the rotor stands: the output at 1000 us for the last TACH_TIMEOUT_MS and no tach edge */
static bool rotor_stopped(void) {
    return throttle_us == THR_MIN_US && clock_ms() - motor_off_since_ms >= TACH_TIMEOUT_MS && rd.rpm == 0.0f;
}

/* ----------------------------------------------------------------------- calibration (EEPROM) */
static uint8_t cal_crc(const cal_t *c) { return crc8((const char *)c, (uint8_t)offsetof(cal_t, crc)); }

static void cal_load(void) {
    eeprom_load(&cal, CAL_ADDR, sizeof cal);
    if (cal.magic == CAL_MAGIC && cal.crc == cal_crc(&cal)) return;
    cal.magic = CAL_MAGIC; /* blank or damaged: the nominal factors (config.h) */
    cal.thrust_n_per_count = NOM_THRUST_N_PER_COUNT;
    cal.torque_nm_per_count = NOM_TORQUE_NM_PER_COUNT;
    cal.volt_per_count = NOM_VOLT_PER_COUNT;
    cal.amp_per_count = NOM_AMP_PER_COUNT;
    cal.cur_zero_counts = NOM_CUR_ZERO_COUNTS;
}

static void cal_save(void) {
    cal.crc = cal_crc(&cal);
    eeprom_store(&cal, CAL_ADDR, sizeof cal);
}

/* ----------------------------------------------------------------------- commands */
#define MAX_FIELDS 6

static void cmd_lim(const char *name, const char *value) {
    float v;
    int8_t k = -1;
    for (uint8_t i = 0; i < N_LIMITS; i++)
        if (strcmp(name, LIMIT_NAME[i]) == 0) k = (int8_t)i;
    if (k < 0 || !parse_real(value, &v)) return reply_err("LIM", ERR_ARGS, NULL);
    bool lo_ok = LIMIT_LO_INCLUSIVE[k] ? v >= LIMIT_LO[k] : v > LIMIT_LO[k];
    if (!lo_ok || v > LIMIT_HI[k]) return reply_err("LIM", ERR_RANGE, NULL);
    limit[k] = v;
    line_t l;
    line_begin(&l, "OK,LIM");
    line_str(&l, name);
    line_str(&l, value);
    send(&l);
}

/* CAL,<channel>,<reference>: a scale factor from a known reference, stored in the EEPROM
 * (docs/stand-firmware.md, Calibrating the sensors) */
static void cmd_cal(const char *ch, const char *ref_text) {
    float ref, scale;
    if (!parse_real(ref_text, &ref)) return reply_err("CAL", ERR_ARGS, NULL);
    if (strcmp(ch, "THRUST") == 0 || strcmp(ch, "TORQUE") == 0) {
        bool thrust = ch[1] == 'H';
        if (!rotor_stopped()) return reply_err("CAL", ERR_BUSY, NULL);
        float top = thrust ? 100.0f : 5.0f;
        float delta = window_mean(thrust ? win_thrust : win_torque) - (thrust ? tare_thrust : tare_torque);
        float now = delta * (thrust ? cal.thrust_n_per_count : cal.torque_nm_per_count);
        if (!(ref > 0.0f && ref <= top) || fabsf(now) < (thrust ? 0.1f : 0.002f))
            return reply_err("CAL", ERR_RANGE, NULL); /* no reference, or nothing on the cell */
        scale = ref / delta;
        if (thrust) cal.thrust_n_per_count = scale;
        else cal.torque_nm_per_count = scale;
    } else if (strcmp(ch, "VOLT") == 0) {
        if (!(ref > 0.0f && ref <= 60.0f) || rd.volt_v < 1.0f) return reply_err("CAL", ERR_RANGE, NULL);
        scale = cal.volt_per_count = ref / adc_volt;
    } else if (strcmp(ch, "CUR") == 0) {
        float delta = adc_cur - cal.cur_zero_counts;
        if (!(ref > 0.0f && ref <= 100.0f) || rd.cur_a < 0.1f) return reply_err("CAL", ERR_RANGE, NULL);
        scale = cal.amp_per_count = ref / delta;
    } else if (strcmp(ch, "CUR_ZERO") == 0) {
        if (ref != 0.0f) return reply_err("CAL", ERR_RANGE, NULL);
        if (throttle_us > THR_MIN_US) return reply_err("CAL", ERR_BUSY, NULL);
        scale = cal.cur_zero_counts = adc_cur;
    } else {
        return reply_err("CAL", ERR_ARGS, NULL);
    }
    cal_save();
    line_t l;
    line_begin(&l, "OK,CAL");
    line_str(&l, ch);
    line_sci(&l, scale);
    send(&l);
}

static void execute(char **f, uint8_t n) {
    const char *name = f[0];
    int32_t v;
    last_cmd_ms = clock_ms(); /* any valid line feeds the watchdog */
    if (strcmp(name, "PING") == 0 && n == 1) return reply_ok0("PING");
    if (strcmp(name, "ID") == 0 && n == 1) {
        line_t l;
        line_begin(&l, "OK,ID");
        line_str(&l, FW_VENDOR);
        line_str(&l, FW_MODEL);
        line_str(&l, serial_number);
        line_str(&l, FW_VERSION);
        line_u32(&l, PROTOCOL_VERSION);
        return send(&l);
    }
    if (strcmp(name, "STAT") == 0 && n == 1) {
        line_t l;
        line_begin(&l, "OK,STAT");
        line_hex2(&l, status_flags());
        line_u32(&l, throttle_us);
        line_u32(&l, rate_hz);
        line_u32(&l, wdt_ms);
        return send(&l);
    }
    if (strcmp(name, "ESTOP") == 0 && n == 1) {
        cut();
        latch_estop = true;
        return reply_ok0("ESTOP");
    }
    if (strcmp(name, "CLR") == 0 && n == 1) {
        latch_estop = latch_fault = latch_wdt = false;
        return reply_ok0("CLR");
    }
    if (strcmp(name, "THR") == 0 && n == 2) {
        if (!parse_int(f[1], &v)) return reply_err("THR", ERR_ARGS, NULL);
        if (latched() && v != THR_MIN_US) return reply_err("THR", ERR_LATCHED, NULL);
        if (v < THR_MIN_US || (float)v > limit[L_THR_MAX]) return reply_err("THR", ERR_RANGE, NULL);
        set_throttle((uint16_t)v);
        line_t l;
        line_begin(&l, "OK,THR");
        line_u32(&l, (uint32_t)v);
        return send(&l);
    }
    if (strcmp(name, "TARE") == 0 && n == 1) {
        if (!rotor_stopped()) return reply_err("TARE", ERR_BUSY, NULL);
        tare_thrust = window_mean(win_thrust);
        tare_torque = window_mean(win_torque);
        line_t l;
        line_begin(&l, "OK,TARE");
        line_fixed(&l, tare_thrust * cal.thrust_n_per_count, 4);
        line_fixed(&l, tare_torque * cal.torque_nm_per_count, 5);
        return send(&l);
    }
    if (strcmp(name, "STREAM") == 0 && n == 2) {
        if (!parse_int(f[1], &v)) return reply_err("STREAM", ERR_ARGS, NULL);
        if (v < 0 || v > STREAM_MAX_HZ) return reply_err("STREAM", ERR_RANGE, NULL);
        if (v == 0) cut(); /* § commands: STREAM,0 also sets the ESC to 1000 us */
        rate_hz = (uint16_t)v;
        stream_clock_set(rate_hz);
        line_t l;
        line_begin(&l, "OK,STREAM");
        line_u32(&l, (uint32_t)v);
        return send(&l);
    }
    if (strcmp(name, "WDT") == 0 && n == 2) {
        if (!parse_int(f[1], &v)) return reply_err("WDT", ERR_ARGS, NULL);
        if (v < WDT_MIN_MS || v > WDT_MAX_MS) return reply_err("WDT", ERR_RANGE, NULL);
        wdt_ms = (uint16_t)v;
        line_t l;
        line_begin(&l, "OK,WDT");
        line_u32(&l, (uint32_t)v);
        return send(&l);
    }
    if (strcmp(name, "LIM") == 0 && n == 3) return cmd_lim(f[1], f[2]);
    if (strcmp(name, "CAL") == 0 && n == 3) return cmd_cal(f[1], f[2]);
    static const char *const KNOWN[] = {"ID", "PING", "THR", "TARE", "STREAM", "LIM", "WDT", "ESTOP", "CLR", "STAT", "CAL"};
    for (uint8_t i = 0; i < sizeof KNOWN / sizeof KNOWN[0]; i++)
        if (strcmp(name, KNOWN[i]) == 0) return reply_err(name, ERR_ARGS, NULL);
    char shown[17]; /* an unknown name is echoed, at most 16 characters */
    strncpy(shown, name, 16);
    shown[16] = 0;
    reply_err(shown, ERR_UNKNOWN, NULL);
}

static int8_t hex_value(char c) {
    if (c >= '0' && c <= '9') return (int8_t)(c - '0');
    if (c >= 'A' && c <= 'F') return (int8_t)(c - 'A' + 10);
    if (c >= 'a' && c <= 'f') return (int8_t)(c - 'a' + 10);
    return -1;
}

/* § Framing: <body>*<CC>, CRC-8 over the body, printable ASCII; anything else is answered
 * ERR,?,1,checksum (the host re-sends) */
static void handle_line(char *s, uint8_t n) {
    if (n && s[n - 1] == '\r') n--;
    if (n < 4 || s[n - 3] != '*') return reply_err("?", ERR_CHECKSUM, NULL);
    int8_t hi = hex_value(s[n - 2]), lo = hex_value(s[n - 1]);
    uint8_t body = (uint8_t)(n - 3);
    if (hi < 0 || lo < 0 || (uint8_t)(hi << 4 | lo) != crc8(s, body)) return reply_err("?", ERR_CHECKSUM, NULL);
    for (uint8_t i = 0; i < body; i++)
        if (s[i] < 0x20 || s[i] > 0x7E) return reply_err("?", ERR_CHECKSUM, NULL);
    s[body] = 0;
    if (body == 0 || s[0] == ',') return reply_err("?", ERR_CHECKSUM, NULL); /* no command name */
    char *f[MAX_FIELDS];
    uint8_t nf = 0;
    char *p = s;
    for (;;) {
        if (nf < MAX_FIELDS) f[nf] = p;
        nf++;
        char *comma = strchr(p, ',');
        if (!comma) break;
        *comma = 0;
        p = comma + 1;
    }
    if (nf > MAX_FIELDS) nf = MAX_FIELDS; /* more fields than any command takes: bad arguments */
    execute(f, nf);
}

/* the line assembler: an over-long line is discarded up to its '\n' and answered once */
static char rx_line[LINE_MAX + 1];
static uint8_t rx_len;
static bool rx_discard;

static void take_byte(uint8_t b) {
    if (b == '\n') {
        if (rx_discard) reply_err("?", ERR_CHECKSUM, "line too long");
        else handle_line(rx_line, rx_len);
        rx_len = 0;
        rx_discard = false;
    } else if (!rx_discard) {
        if (rx_len >= LINE_MAX) rx_discard = true; /* 128 bytes and no '\n' yet */
        else rx_line[rx_len++] = (char)b;
    }
}

/* a 128-byte line with '\r' fits; without one, 127 bytes before '\n' is the most */
static bool too_long_after_cr_strip(void) {
    uint8_t n = rx_len;
    if (n && rx_line[n - 1] == '\r') n--;
    return n >= LINE_MAX;
}

/* ----------------------------------------------------------------------- stream (§ Sample) */
static void send_samples(void) {
    stamp_t at;
    uint8_t n = samples_due_take(&at);
    if (!n || !rate_hz) return;
    seq += (uint32_t)(n - 1); /* samples whose time passed unsent count as generated (seq gap) */
    line_t l;
    line_begin(&l, "S");
    line_u32(&l, seq);
    line_stamp(&l, at);
    line_u32(&l, throttle_us);
    line_fixed(&l, rd.thrust_n, 3);
    line_fixed(&l, rd.torque_nm, 4);
    line_fixed(&l, rd.volt_v, 3);
    line_fixed(&l, rd.cur_a, 3);
    line_u32(&l, (uint32_t)(rd.rpm + 0.5f));
    line_fixed(&l, rd.temp_c, 1);
    line_hex2(&l, (uint8_t)(status_flags() | fresh));
    line_end(&l);
    seq++;
    fresh = 0;
    if (uart_tx_free() < (uint16_t)(l.n + TX_RESERVE)) return; /* transmit ring full: dropped, not delayed */
    uart_write(l.buf, l.n);
}

/* ----------------------------------------------------------------------- main */
/* the hardware watchdog survives a reset: turn it off before anything else */
void wdt_off(void) __attribute__((naked, used, section(".init3")));
void wdt_off(void) {
    MCUSR = 0;
    wdt_disable();
}

int main(void) {
    cal_load();
    board_init();
    set_sleep_mode(SLEEP_MODE_IDLE);
    wdt_enable(WDTO_60MS);
    sei();
    for (;;) {
        wdt_reset();
        int16_t b;
        while ((b = uart_getc()) >= 0) {
            if (b == '\n' && !rx_discard && too_long_after_cr_strip()) rx_discard = true;
            take_byte((uint8_t)b);
        }
        while (tick_take()) {
            readings_update();
            watchdog_check();
            limits_check();
        }
        send_samples();
        cli();
        if (!board_work_pending()) { /* interrupts off: no wake-up is lost */
            sleep_enable();
            sei();
            sleep_cpu();
            sleep_disable();
        }
        sei();
    }
}
