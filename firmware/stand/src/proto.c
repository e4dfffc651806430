/* Protocol v1 text (docs/stand-protocol.md § Framing): CRC-8/SMBUS, line building, field parsing. */
#include "config.h"

#include <avr/pgmspace.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "proto.h"

/* CRC-8/SMBUS table, poly 0x07 (check value crc8("123456789") = 0xF4) */
static const uint8_t CRC8_TABLE[256] PROGMEM = {
    0x00, 0x07, 0x0E, 0x09, 0x1C, 0x1B, 0x12, 0x15, 0x38, 0x3F, 0x36, 0x31, 0x24, 0x23, 0x2A, 0x2D,
    0x70, 0x77, 0x7E, 0x79, 0x6C, 0x6B, 0x62, 0x65, 0x48, 0x4F, 0x46, 0x41, 0x54, 0x53, 0x5A, 0x5D,
    0xE0, 0xE7, 0xEE, 0xE9, 0xFC, 0xFB, 0xF2, 0xF5, 0xD8, 0xDF, 0xD6, 0xD1, 0xC4, 0xC3, 0xCA, 0xCD,
    0x90, 0x97, 0x9E, 0x99, 0x8C, 0x8B, 0x82, 0x85, 0xA8, 0xAF, 0xA6, 0xA1, 0xB4, 0xB3, 0xBA, 0xBD,
    0xC7, 0xC0, 0xC9, 0xCE, 0xDB, 0xDC, 0xD5, 0xD2, 0xFF, 0xF8, 0xF1, 0xF6, 0xE3, 0xE4, 0xED, 0xEA,
    0xB7, 0xB0, 0xB9, 0xBE, 0xAB, 0xAC, 0xA5, 0xA2, 0x8F, 0x88, 0x81, 0x86, 0x93, 0x94, 0x9D, 0x9A,
    0x27, 0x20, 0x29, 0x2E, 0x3B, 0x3C, 0x35, 0x32, 0x1F, 0x18, 0x11, 0x16, 0x03, 0x04, 0x0D, 0x0A,
    0x57, 0x50, 0x59, 0x5E, 0x4B, 0x4C, 0x45, 0x42, 0x6F, 0x68, 0x61, 0x66, 0x73, 0x74, 0x7D, 0x7A,
    0x89, 0x8E, 0x87, 0x80, 0x95, 0x92, 0x9B, 0x9C, 0xB1, 0xB6, 0xBF, 0xB8, 0xAD, 0xAA, 0xA3, 0xA4,
    0xF9, 0xFE, 0xF7, 0xF0, 0xE5, 0xE2, 0xEB, 0xEC, 0xC1, 0xC6, 0xCF, 0xC8, 0xDD, 0xDA, 0xD3, 0xD4,
    0x69, 0x6E, 0x67, 0x60, 0x75, 0x72, 0x7B, 0x7C, 0x51, 0x56, 0x5F, 0x58, 0x4D, 0x4A, 0x43, 0x44,
    0x19, 0x1E, 0x17, 0x10, 0x05, 0x02, 0x0B, 0x0C, 0x21, 0x26, 0x2F, 0x28, 0x3D, 0x3A, 0x33, 0x34,
    0x4E, 0x49, 0x40, 0x47, 0x52, 0x55, 0x5C, 0x5B, 0x76, 0x71, 0x78, 0x7F, 0x6A, 0x6D, 0x64, 0x63,
    0x3E, 0x39, 0x30, 0x37, 0x22, 0x25, 0x2C, 0x2B, 0x06, 0x01, 0x08, 0x0F, 0x1A, 0x1D, 0x14, 0x13,
    0xAE, 0xA9, 0xA0, 0xA7, 0xB2, 0xB5, 0xBC, 0xBB, 0x96, 0x91, 0x98, 0x9F, 0x8A, 0x8D, 0x84, 0x83,
    0xDE, 0xD9, 0xD0, 0xD7, 0xC2, 0xC5, 0xCC, 0xCB, 0xE6, 0xE1, 0xE8, 0xEF, 0xFA, 0xFD, 0xF4, 0xF3,
};

uint8_t crc8(const char *s, uint8_t n) {
    uint8_t crc = 0;
    for (uint8_t i = 0; i < n; i++) crc = pgm_read_byte(&CRC8_TABLE[crc ^ (uint8_t)s[i]]);
    return crc;
}

static const char HEX[] = "0123456789ABCDEF";

static void put(line_t *l, char c) {
    if (l->n < LINE_MAX - 4) l->buf[l->n++] = c; /* room stays for "*CC\n" */
}

static void puts_(line_t *l, const char *s) {
    while (*s) put(l, *s++);
}

void line_begin(line_t *l, const char *head) {
    l->n = 0;
    puts_(l, head);
}

void line_str(line_t *l, const char *s) {
    put(l, ',');
    puts_(l, s);
}

/* decimal digits of v into d (NUL-terminated), by subtracting powers of ten: avr-libc's
 * ultoa divides bit by bit for any radix and cost most of the CPU at a 1 kHz stream */
static uint8_t u32_digits(uint32_t v, char *d) {
    static const uint32_t POW10[] = {1000000000UL, 100000000UL, 10000000UL, 1000000UL, 100000UL,
                                     10000UL,      1000UL,      100UL,      10UL,      1UL};
    uint8_t n = 0;
    for (uint8_t i = 0; i < 10; i++) {
        char c = '0';
        uint32_t p = POW10[i];
        while (v >= p) {
            v -= p;
            c++;
        }
        if (c != '0' || n || i == 9) d[n++] = c;
    }
    d[n] = 0;
    return n;
}

static void put_u32(line_t *l, uint32_t v) {
    char digits[11];
    u32_digits(v, digits);
    puts_(l, digits);
}

void line_u32(line_t *l, uint32_t v) {
    put(l, ',');
    put_u32(l, v);
}

void line_i32(line_t *l, int32_t v) {
    put(l, ',');
    if (v < 0) {
        put(l, '-');
        put_u32(l, (uint32_t)(-v));
    } else {
        put_u32(l, (uint32_t)v);
    }
}

void line_fixed(line_t *l, float x, uint8_t decimals) {
    /* one float multiply and one ultoa (no division per digit: a 32-bit divide costs ~600
     * cycles on the AVR), then the decimal point is put in the digit string */
    static const float SCALE[] = {1.0f, 10.0f, 100.0f, 1000.0f, 10000.0f, 100000.0f};
    put(l, ',');
    if (!isfinite(x)) x = 0.0f;
    float m = fabsf(x) * SCALE[decimals] + 0.5f;
    if (m > 2.0e9f) m = 2.0e9f;
    uint32_t q = (uint32_t)m;
    if (x < 0.0f && q) put(l, '-');
    char digits[11];
    uint8_t n = u32_digits(q, digits);
    if (n <= decimals) { /* below 1: "0." then the zeros the digits lack: 5 -> 0.005 */
        put(l, '0');
        put(l, '.');
        for (uint8_t z = n; z < decimals; z++) put(l, '0');
        puts_(l, digits);
        return;
    }
    for (uint8_t i = 0; i < n; i++) {
        if (decimals && i == n - decimals) put(l, '.');
        put(l, digits[i]);
    }
}

void line_hex2(line_t *l, uint8_t v) {
    put(l, ',');
    put(l, HEX[v >> 4]);
    put(l, HEX[v & 15]);
}

void line_stamp(line_t *l, stamp_t t) {
    put(l, ',');
    if (t.sec == 0) {
        put_u32(l, t.usec);
        return;
    }
    put_u32(l, t.sec);
    char digits[11];
    u32_digits(t.usec + 1000000UL, digits); /* "1dddddd": the six digits, zero padded */
    puts_(l, digits + 1);
}

void line_sci(line_t *l, float x) {
    char digits[16];
    put(l, ',');
    dtostre(x, digits, 6, 0);
    puts_(l, digits);
}

void line_end(line_t *l) {
    uint8_t c = crc8(l->buf, l->n);
    l->buf[l->n++] = '*';
    l->buf[l->n++] = HEX[c >> 4];
    l->buf[l->n++] = HEX[c & 15];
    l->buf[l->n++] = '\n';
}

static bool is_digit(char c) { return c >= '0' && c <= '9'; }

bool parse_int(const char *s, int32_t *out) {
    bool neg = false;
    if (*s == '+' || *s == '-') neg = (*s++ == '-');
    int32_t v = 0;
    uint8_t n = 0;
    while (is_digit(*s)) {
        if (++n > 9) return false;
        v = v * 10 + (*s++ - '0');
    }
    if (n == 0 || *s) return false;
    *out = neg ? -v : v;
    return true;
}

bool parse_real(const char *s, float *out) {
    /* check the syntax first (strtod alone would take " 5", "inf", "nan", "0x1p3") */
    const char *p = s;
    if (*p == '+' || *p == '-') p++;
    uint8_t mant = 0;
    while (is_digit(*p)) p++, mant++;
    if (*p == '.') {
        p++;
        while (is_digit(*p)) p++, mant++;
    }
    if (mant == 0) return false;
    if (*p == 'e' || *p == 'E') {
        p++;
        if (*p == '+' || *p == '-') p++;
        if (!is_digit(*p)) return false;
        while (is_digit(*p)) p++;
    }
    if (*p) return false;
    double v = strtod(s, NULL);
    if (!isfinite(v)) return false;
    *out = (float)v;
    return true;
}
