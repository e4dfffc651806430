/* The stand's firmware: every constant in one place (pins, rates, ranges, sensor nominals).
 *
 * Board: Arduino Mega 2560 (ATmega2560, 16 MHz, 8 KB SRAM, 256 KB flash). The wiring table and
 * the bill of materials are docs/stand-firmware.md; the protocol is docs/stand-protocol.md
 * ("protocol v1"); section names below ("§ Framing") are that document's headings.
 */
#ifndef STAND_CONFIG_H
#define STAND_CONFIG_H

#ifndef F_CPU
#define F_CPU 16000000UL
#endif

#define FW_VENDOR "BenchStand"
#define FW_MODEL "TS-20N-M2560"
#define FW_VERSION "1.0.0"
#define PROTOCOL_VERSION 1

/* § Framing: 1 000 000 baud 8N1. 16 MHz / (8 * (1 + UBRR)) with U2X and UBRR = 1 is exact;
 * the old 921 600 is off by 8.5 % on this clock (UBRR 1 -> 1 000 000, 2 -> 666 667). */
#define UART_BAUD 1000000UL
#define UART_UBRR ((F_CPU / 8UL / UART_BAUD) - 1UL)
/* § Framing: a line is at most 128 bytes with its '\n' (127 before it) */
#define LINE_MAX 128
/* transmit ring (power of two); sample lines are dropped (seq gap) when less than
 * TX_RESERVE bytes would stay free, so replies and events always have room */
#define TX_RING 1024
#define TX_RESERVE 160
#define RX_RING 128

/* ESC signal: Timer1 fast PWM on OC1A (PB5, board pin 11), 400 Hz frames, 0.5 us ticks */
#define THR_MIN_US 1000
#define THR_MAX_US 2000
#define ESC_FRAME_US 2500

/* § Host -> stand commands, STREAM and WDT ranges */
#define STREAM_MAX_HZ 500 /* what this AVR sends without a gap (docs/stand-protocol.md, Bandwidth) */
#define WDT_MIN_MS 50
#define WDT_MAX_MS 10000
#define WDT_DEFAULT_MS 1000

/* HX711 load-cell ADCs (thrust and torque), clocked together: shared PD_SCK on PA0 (pin 22),
 * DOUT of the thrust HX711 on PA1 (pin 23), of the torque HX711 on PA2 (pin 24); RATE pin high:
 * 80 samples/s. Gain 128 on channel A (25 clock pulses per read). */
#define HX_PORT PORTA
#define HX_DDR DDRA
#define HX_PIN PINA
#define HX_SCK 0
#define HX_DOUT_THRUST 1
#define HX_DOUT_TORQUE 2
/* conversions averaged by TARE and CAL (0.2 s at 80 SPS) */
#define LOAD_WINDOW 16

/* Analog inputs (10-bit ADC, AVCC = 5.00 V reference) */
#define ADC_CH_VOLT 0 /* A0: supply voltage through a 100k / 10k divider */
#define ADC_CH_CUR 1  /* A1: ACS758LCB-100U hall current sensor, 40 mV/A, 0.6 V at 0 A */
#define ADC_CH_NTC 2  /* A2: motor NTC 10k B3950 to ground, 10k pull-up to AVCC */
#define ADC_VREF_V 5.0f
#define NTC_R25_OHM 10000.0f
#define NTC_BETA_K 3950.0f
#define NTC_PULLUP_OHM 10000.0f
/* the temperature is recomputed (a logarithm) at most this often; it changes over seconds */
#define TEMP_PERIOD_MS 100

/* Tach: optical sensor, one reflective mark per revolution, on ICP4 (PL0, pin 49), Timer4 at
 * 0.5 us ticks; no edge for TACH_TIMEOUT_MS means the rotor stands (rpm 0, < 240 rpm) */
#define TACH_PULSES_PER_REV 1
#define TACH_TIMEOUT_MS 250

/* Nominal scale factors, used until CAL stores measured ones in the EEPROM:
 * a 5 kg, 1.0 mV/V thrust cell on an HX711 at gain 128: 2^23 * 256 * 1e-3 counts at 49.03 N;
 * a 1 kg, 1.0 mV/V torque cell at 40 mm: 2^23 * 256 * 1e-3 counts at 9.807 N * 0.040 m. */
#define NOM_THRUST_N_PER_COUNT (49.03325f / 2147483.6f)
#define NOM_TORQUE_NM_PER_COUNT (0.392266f / 2147483.6f)
#define NOM_VOLT_PER_COUNT (ADC_VREF_V / 1024.0f * 11.0f)
#define NOM_AMP_PER_COUNT (ADC_VREF_V / 1024.0f / 0.040f)
#define NOM_CUR_ZERO_COUNTS (0.6f / ADC_VREF_V * 1024.0f)

#endif
