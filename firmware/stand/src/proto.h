/* Protocol v1 text: CRC-8, framing, number fields (proto.c). No hardware here. */
#ifndef STAND_PROTO_H
#define STAND_PROTO_H

#include <stdbool.h>
#include <stdint.h>

#include "board.h"

/* § Framing: CRC-8/SMBUS, polynomial 0x07, initial 0, no reflection, no final xor */
uint8_t crc8(const char *s, uint8_t n);

/* An outgoing line under construction: body, then "*CC\n" appended by line_end(). */
typedef struct {
    char buf[LINE_MAX + 8];
    uint8_t n;
} line_t;

void line_begin(line_t *l, const char *head); /* e.g. "OK,PING" */
void line_str(line_t *l, const char *s);        /* ",s" */
void line_u32(line_t *l, uint32_t v);           /* ",123" */
void line_i32(line_t *l, int32_t v);            /* ",-12" */
void line_fixed(line_t *l, float x, uint8_t decimals); /* ",12.345" as printf %.Nf */
void line_hex2(line_t *l, uint8_t v);           /* ",0A" */
void line_stamp(line_t *l, stamp_t t);          /* ",<t_us>" */
void line_sci(line_t *l, float x);              /* ",1.234567e-05" */
void line_end(line_t *l);                       /* "*CC\n" */

/* Field parsers of host commands: strict syntax, false on anything else (§ Host -> stand) */
bool parse_int(const char *s, int32_t *out);  /* [+-]?digits, at most 9 digits */
bool parse_real(const char *s, float *out);   /* [+-]?(d+[.d*]|.d+)([eE][+-]?d+)?, finite */

#endif
