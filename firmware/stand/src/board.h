/* The board's peripherals: clock, UART, ESC output, HX711s, ADC, tach, EEPROM (board.c). */
#ifndef STAND_BOARD_H
#define STAND_BOARD_H

#include <stdbool.h>
#include <stdint.h>

/* the stand clock: seconds and microseconds since boot (§ Sample, t_us) */
typedef struct {
    uint32_t sec;
    uint32_t usec; /* 0 .. 999 999 */
} stamp_t;

void board_init(void);
/* something for the main loop: a byte, a tick, a sample due (call with interrupts off) */
bool board_work_pending(void);

/* --- clock (Timer5, 0.5 us ticks) --- */
stamp_t clock_now(void);
uint32_t clock_ms(void); /* wraps after 49 days; compare by subtraction */

/* --- 1 ms housekeeping tick (Timer0) and the stream's sample clock (Timer3) --- */
bool tick_take(void);               /* true once per elapsed millisecond */
void stream_clock_set(uint16_t hz); /* 0 stops it */
uint8_t samples_due_take(stamp_t *when); /* samples whose time came since the last call */

/* --- UART0 to the USB bridge --- */
int16_t uart_getc(void);     /* -1 when nothing waits */
uint16_t uart_tx_free(void); /* bytes free in the transmit ring */
void uart_write(const char *s, uint8_t n); /* waits for room (replies and events) */

/* --- ESC output (Timer1 OC1A): the pulse width from the next 400 Hz frame on --- */
void esc_set_us(uint16_t us);

/* --- HX711 pair (bit-banged) --- */
bool hx711_ready(void);
void hx711_read(int32_t *thrust_counts, int32_t *torque_counts);

/* --- ADC: 1 ms boxcar means of the last conversions, in counts (0..1023 as float) --- */
void adc_means(float *volt, float *cur, float *ntc);

/* --- tach: the last period in 0.5 us ticks (0: stopped); *fresh set when a new one came --- */
uint32_t tach_period(bool *fresh);

/* --- EEPROM --- */
void eeprom_load(void *dst, uint16_t addr, uint16_t n);
void eeprom_store(const void *src, uint16_t addr, uint16_t n);

#endif
