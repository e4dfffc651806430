/* The board's peripherals on the ATmega2560 (pins: config.h and docs/stand-firmware.md).
 *
 * Timers: Timer0 1 kHz housekeeping tick; Timer1 ESC PWM; Timer3 the stream's sample clock;
 * Timer4 tach input capture; Timer5 the stand clock. Every ISR is short (no float, no loops). */
#include "config.h"

#include <avr/eeprom.h>
#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>
#include <util/delay.h>

#include "board.h"

/* ---------------------------------------------------------------- clock (Timer5) */
static volatile uint32_t clk_sec;
static volatile uint32_t clk_usec_base; /* usec at the last overflow, < 1e6 */

ISR(TIMER5_OVF_vect) {
    uint32_t u = clk_usec_base + 32768UL; /* 65536 ticks of 0.5 us */
    if (u >= 1000000UL) {
        u -= 1000000UL;
        clk_sec++;
    }
    clk_usec_base = u;
}

stamp_t clock_now(void) {
    stamp_t t;
    uint16_t c;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        c = TCNT5;
        t.sec = clk_sec;
        t.usec = clk_usec_base;
        if ((TIFR5 & _BV(TOV5)) && c < 0x8000) { /* overflow pending, not yet counted */
            t.usec += 32768UL;
        }
    }
    t.usec += c >> 1;
    while (t.usec >= 1000000UL) {
        t.usec -= 1000000UL;
        t.sec++;
    }
    return t;
}

static volatile uint32_t ms_count;
static volatile uint8_t ms_pending;

ISR(TIMER0_COMPA_vect) {
    ms_count++;
    if (ms_pending < 255) ms_pending++;
}

uint32_t clock_ms(void) {
    uint32_t m;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { m = ms_count; }
    return m;
}

bool tick_take(void) {
    bool any = false;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        if (ms_pending) {
            ms_pending--;
            any = true;
        }
    }
    return any;
}

/* ---------------------------------------------------------------- sample clock (Timer3) */
static volatile uint8_t due;
static volatile stamp_t due_at;

ISR(TIMER3_COMPA_vect) {
    if (due < 255) due++;
    due_at = clock_now();
}

void stream_clock_set(uint16_t hz) {
    TCCR3B = 0;
    TIMSK3 = 0;
    TCNT3 = 0;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { due = 0; }
    if (hz == 0) return;
    /* CTC: the smallest prescaler whose 16-bit count spans one period */
    static const uint16_t presc[] = {8, 64, 256, 1024};
    static const uint8_t bits[] = {_BV(CS31), _BV(CS31) | _BV(CS30), _BV(CS32), _BV(CS32) | _BV(CS30)};
    for (uint8_t i = 0; i < 4; i++) {
        uint32_t top = (F_CPU / presc[i] + hz / 2) / hz;
        if (top <= 65536UL) {
            OCR3A = (uint16_t)(top - 1);
            TIFR3 = _BV(OCF3A);
            TIMSK3 = _BV(OCIE3A);
            TCCR3B = _BV(WGM32) | bits[i];
            return;
        }
    }
}

uint8_t samples_due_take(stamp_t *when) {
    uint8_t n;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        n = due;
        due = 0;
        *when = due_at;
    }
    return n;
}

/* ---------------------------------------------------------------- UART0 */
static char tx_ring[TX_RING];
static volatile uint16_t tx_head, tx_tail; /* head: next write, tail: next send */
static uint8_t rx_ring[RX_RING];
static volatile uint8_t rx_head, rx_tail;

ISR(USART0_RX_vect) {
    uint8_t b = UDR0;
    uint8_t next = (uint8_t)((rx_head + 1) % RX_RING);
    if (next != rx_tail) { /* full: the byte is lost, the line fails its checksum */
        rx_ring[rx_head] = b;
        rx_head = next;
    }
}

ISR(USART0_UDRE_vect) {
    if (tx_tail == tx_head) {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);
        return;
    }
    UDR0 = tx_ring[tx_tail];
    tx_tail = (tx_tail + 1) & (TX_RING - 1);
}

int16_t uart_getc(void) {
    int16_t b = -1;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        if (rx_tail != rx_head) {
            b = rx_ring[rx_tail];
            rx_tail = (uint8_t)((rx_tail + 1) % RX_RING);
        }
    }
    return b;
}

uint16_t uart_tx_free(void) {
    uint16_t used;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { used = (tx_head - tx_tail) & (TX_RING - 1); }
    return (uint16_t)(TX_RING - 1 - used);
}

void uart_write(const char *s, uint8_t n) {
    while (uart_tx_free() < n) {
    } /* the UDRE interrupt drains the ring: 10 us a byte */
    uint16_t h = tx_head; /* only this function moves the head */
    for (uint8_t i = 0; i < n; i++) {
        tx_ring[h] = s[i];
        h = (h + 1) & (TX_RING - 1);
    }
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        tx_head = h;
        UCSR0B |= _BV(UDRIE0);
    }
}

/* ---------------------------------------------------------------- ESC (Timer1) */
static volatile uint16_t esc_ocr;

/* a new width is loaded at TOP, so every frame carries one whole pulse of one width. (The
 * AVR's fast PWM double-buffers OCR1A the same way; doing it here does not depend on that, and
 * simavr, which writes OCR1A at once, would otherwise stretch a pulse cut mid-way to 3.5 ms.) */
ISR(TIMER1_OVF_vect) { OCR1A = esc_ocr; }

void esc_set_us(uint16_t us) {
    /* fast PWM (mode 14, TOP = ICR1): the pin is high for OCR1A + 1 ticks of 0.5 us, from the
     * next frame on (at most 2.5 ms later) */
    esc_ocr = (uint16_t)(us * 2U - 1U);
}

/* ---------------------------------------------------------------- HX711 pair */
bool hx711_ready(void) {
    /* DOUT low on both: a conversion waits */
    return (HX_PIN & (_BV(HX_DOUT_THRUST) | _BV(HX_DOUT_TORQUE))) == 0;
}

void hx711_read(int32_t *thrust_counts, int32_t *torque_counts) {
    uint32_t a = 0, b = 0;
    /* 24 data bits MSB first, then a 25th pulse: channel A, gain 128 for the next conversion.
     * Interrupts are held off only while the clock is high (>= 0.2 us, < 60 us or the HX711
     * powers down), so a 1 Mbaud byte (10 us) is never missed. */
    for (uint8_t i = 0; i < 25; i++) {
        uint8_t pins;
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
            HX_PORT |= _BV(HX_SCK);
            _delay_us(1);
            pins = HX_PIN;
            HX_PORT &= (uint8_t)~_BV(HX_SCK);
        }
        if (i < 24) {
            a = (a << 1) | ((pins >> HX_DOUT_THRUST) & 1U);
            b = (b << 1) | ((pins >> HX_DOUT_TORQUE) & 1U);
        }
        _delay_us(1);
    }
    /* two's complement, 24 bits */
    *thrust_counts = (int32_t)(a << 8) >> 8;
    *torque_counts = (int32_t)(b << 8) >> 8;
}

/* ---------------------------------------------------------------- ADC */
static volatile uint16_t adc_sum[3];
static volatile uint8_t adc_n[3];
static volatile uint8_t adc_ch;
static float adc_last[3];

ISR(ADC_vect) {
    uint16_t v = ADC;
    uint8_t ch = adc_ch;
    if (adc_n[ch] < 60) { /* 60 * 1023 fits 16 bits */
        adc_sum[ch] += v;
        adc_n[ch]++;
    }
    ch = (uint8_t)(ch == 2 ? 0 : ch + 1);
    adc_ch = ch;
    ADMUX = _BV(REFS0) | ch; /* AVCC reference */
    ADCSRA |= _BV(ADSC);     /* next conversion: 13 ADC clocks at 125 kHz = 104 us */
}

void adc_means(float *volt, float *cur, float *ntc) {
    for (uint8_t ch = 0; ch < 3; ch++) {
        uint16_t s;
        uint8_t n;
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
            s = adc_sum[ch];
            n = adc_n[ch];
            adc_sum[ch] = 0;
            adc_n[ch] = 0;
        }
        /* about 3 conversions a channel a millisecond: a multiply by 1/n, not a float divide */
        static const float RECIP[] = {0.0f, 1.0f, 1.0f / 2, 1.0f / 3, 1.0f / 4, 1.0f / 5, 1.0f / 6, 1.0f / 7};
        if (n >= 8) adc_last[ch] = (float)s / (float)n;
        else if (n) adc_last[ch] = (float)s * RECIP[n];
    }
    *volt = adc_last[0];
    *cur = adc_last[1];
    *ntc = adc_last[2];
}

/* ---------------------------------------------------------------- tach (Timer4 input capture) */
static volatile uint16_t tach_ovf;
static volatile uint32_t tach_last_edge; /* ticks, 32-bit extended */
static volatile uint32_t tach_period_ticks;
static volatile uint8_t tach_new;
static volatile uint8_t tach_have_edge;

ISR(TIMER4_OVF_vect) { tach_ovf++; }

ISR(TIMER4_CAPT_vect) {
    uint16_t icr = ICR4;
    uint16_t ovf = tach_ovf;
    if ((TIFR4 & _BV(TOV4)) && icr < 0x8000) ovf++;
    uint32_t edge = ((uint32_t)ovf << 16) | icr;
    if (tach_have_edge) {
        tach_period_ticks = edge - tach_last_edge;
        tach_new = 1;
    }
    tach_have_edge = 1;
    tach_last_edge = edge;
}

uint32_t tach_period(bool *fresh) {
    uint32_t p, last, now;
    uint8_t isnew;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        uint16_t c = TCNT4;
        uint16_t ovf = tach_ovf;
        if ((TIFR4 & _BV(TOV4)) && c < 0x8000) ovf++;
        now = ((uint32_t)ovf << 16) | c;
        p = tach_period_ticks;
        last = tach_last_edge;
        isnew = tach_new;
        tach_new = 0;
        if (tach_have_edge && now - last > (uint32_t)TACH_TIMEOUT_MS * 2000UL) {
            tach_have_edge = 0; /* the rotor stopped: the next edge starts a new period */
            tach_period_ticks = 0;
            p = 0;
            isnew = 1;
        }
        if (!tach_have_edge) p = 0;
        else if (p && now - last > p) p = now - last; /* slowing down: at most this fast */
    }
    if (isnew) *fresh = true;
    return p;
}

/* ---------------------------------------------------------------- EEPROM */
void eeprom_load(void *dst, uint16_t addr, uint16_t n) { eeprom_read_block(dst, (const void *)addr, n); }

void eeprom_store(const void *src, uint16_t addr, uint16_t n) { eeprom_update_block(src, (void *)addr, n); }

/* ---------------------------------------------------------------- init */
void board_init(void) {
    /* ESC first: the timer drives 1000 us before the pin becomes an output */
    ICR1 = ESC_FRAME_US * 2U - 1U;
    esc_set_us(THR_MIN_US);
    OCR1A = esc_ocr;
    TIMSK1 = _BV(TOIE1);
    TCCR1A = _BV(COM1A1) | _BV(WGM11);
    TCCR1B = _BV(WGM13) | _BV(WGM12) | _BV(CS11); /* /8: 0.5 us */
    DDRB |= _BV(5);

    /* stand clock: Timer5 free running at 0.5 us */
    TCCR5A = 0;
    TCCR5B = _BV(CS51);
    TIMSK5 = _BV(TOIE5);

    /* 1 kHz tick: Timer0 CTC, /64, 250 counts */
    TCCR0A = _BV(WGM01);
    OCR0A = 249;
    TCCR0B = _BV(CS01) | _BV(CS00);
    TIMSK0 = _BV(OCIE0A);

    /* tach: Timer4 normal mode at 0.5 us, capture on the rising edge of ICP4 (PL0) */
    DDRL &= (uint8_t)~_BV(0);
    TCCR4A = 0;
    TCCR4B = _BV(ICES4) | _BV(ICNC4) | _BV(CS41);
    TIMSK4 = _BV(ICIE4) | _BV(TOIE4);

    /* HX711s: clock low (power up), data pins inputs */
    HX_DDR |= _BV(HX_SCK);
    HX_PORT &= (uint8_t)~_BV(HX_SCK);
    HX_DDR &= (uint8_t)~(_BV(HX_DOUT_THRUST) | _BV(HX_DOUT_TORQUE));

    /* ADC: /128 (125 kHz), interrupt per conversion, channels 0..2 in turn */
    DIDR0 = 0x07;
    ADMUX = _BV(REFS0);
    ADCSRA = _BV(ADEN) | _BV(ADIE) | _BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0);
    ADCSRA |= _BV(ADSC);

    /* UART0: 1 Mbaud (U2X, UBRR 1), 8N1, receive interrupt */
    UCSR0A = _BV(U2X0);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
    UBRR0H = (uint8_t)(UART_UBRR >> 8);
    UBRR0L = (uint8_t)UART_UBRR; /* last: simavr derives its byte time from it (and U2X) */
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

bool board_work_pending(void) { return ms_pending || due || rx_tail != rx_head; }
