// SPDX-License-Identifier: GPL-3.0-or-later
//
// allibot_sim: the built firmware (allibot.elf) on a simulated ATmega328P at 16 MHz, in
// lock-step with whoever drives it over stdin/stdout. It links libsimavr (GPL-3), so it
// is a program of its own under the GPL: the MIT-licensed Python only starts it and
// talks to it through pipes (docs/hardware.md, "The AVR firmware in the loop").
//
//   usage: allibot_sim <elf> <first free RAM address>
//
// Each line in is "step <microseconds> <hex bytes|->": the bytes join the queue that goes
// into UART0 at 57600 baud 8N1 (one byte per ten bit times, as on the wire), then the AVR
// runs for that much simulated time. Each line out is
//   "<hex bytes the AVR sent|-> <12 pulse widths, cycles> <worst loop, cycles> <peak stack, bytes>"
// The pulse widths are the last complete pulse on each servo pin; a loop is the time
// between two toggles of the loop marker pin (D13); the peak stack is read by painting
// the free RAM before the first instruction and finding the deepest byte overwritten.
#include <simavr/avr_extint.h>
#include <simavr/avr_ioport.h>
#include <simavr/avr_uart.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_elf.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define F_CPU 16000000u
#define CYCLES_PER_BYTE (F_CPU / 5760u)  // 57600 baud, 10 bits a byte
#define PAINT 0xA5
#define SERVOS 12

// Servo pins in joint order: D2-D7 (port D), D8-D12 (port B 0-4), A0 (port C 0).
static const char kServoPort[SERVOS] = {'D', 'D', 'D', 'D', 'D', 'D', 'B', 'B', 'B', 'B', 'B', 'C'};
static const int kServoBit[SERVOS] = {2, 3, 4, 5, 6, 7, 0, 1, 2, 3, 4, 0};

static avr_t* avr;
static avr_cycle_count_t rose_at[SERVOS], width[SERVOS];
static avr_cycle_count_t last_marker, worst_loop;
static int uart_full;
static unsigned char out_bytes[4096];
static size_t out_count;

static void on_uart_output(struct avr_irq_t* irq, uint32_t value, void* param) {
  (void)irq, (void)param;
  if (out_count < sizeof(out_bytes)) out_bytes[out_count++] = (unsigned char)value;
}

static void on_uart_xoff(struct avr_irq_t* irq, uint32_t value, void* param) {
  (void)irq, (void)value, (void)param;
  uart_full = 1;
}

static void on_uart_xon(struct avr_irq_t* irq, uint32_t value, void* param) {
  (void)irq, (void)value, (void)param;
  uart_full = 0;
}

static void on_servo_pin(struct avr_irq_t* irq, uint32_t value, void* param) {
  (void)irq;
  int servo = (int)(intptr_t)param;
  if (value) {
    rose_at[servo] = avr->cycle;
  } else if (rose_at[servo]) {
    width[servo] = avr->cycle - rose_at[servo];
  }
}

static void on_loop_marker(struct avr_irq_t* irq, uint32_t value, void* param) {
  (void)irq, (void)value, (void)param;
  if (last_marker && avr->cycle - last_marker > worst_loop) worst_loop = avr->cycle - last_marker;
  last_marker = avr->cycle;
}

// Warnings and errors only: the loader's "Loaded ... .text" lines are not news.
static void quiet_logger(struct avr_t* avr, const int level, const char* format, va_list ap) {
  (void)avr;
  if (level <= LOG_WARNING) vfprintf(stderr, format, ap);
}

static unsigned char queue[1 << 16];
static size_t queue_head, queue_tail;
static avr_cycle_count_t next_byte_at;
static int feeding;
static avr_irq_t* uart_in;

// The next queued byte into UART0, one byte time after the last, on a cycle timer: a
// sleeping AVR wakes for it at its time, as it would for a byte on the wire.
static avr_cycle_count_t feed_uart(avr_t* avr, avr_cycle_count_t when, void* param) {
  (void)param;
  if (queue_head == queue_tail) {
    feeding = 0;
    return 0;
  }
  if (uart_full) return when + CYCLES_PER_BYTE;  // its receive buffer is full: the wire waits
  avr_raise_irq(uart_in, queue[queue_head++ % sizeof(queue)]);
  next_byte_at = when + CYCLES_PER_BYTE;
  return next_byte_at;
}

// simavr's own sleep waits on the wall clock; here simulated time is the caller's to give.
static void no_wall_sleep(avr_t* avr, avr_cycle_count_t how_long) { (void)avr, (void)how_long; }

static int hex_value(int c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

int main(int argc, char** argv) {
  if (argc != 3) {
    fprintf(stderr, "usage: allibot_sim <elf> <first free RAM address>\n");
    return 2;
  }
  // The replies get a stream of their own: libsimavr logs to stdout, which goes to stderr.
  FILE* replies = fdopen(dup(STDOUT_FILENO), "w");
  dup2(STDERR_FILENO, STDOUT_FILENO);
  avr_global_logger_set(quiet_logger);
  elf_firmware_t firmware;
  memset(&firmware, 0, sizeof(firmware));
  if (elf_read_firmware(argv[1], &firmware) != 0) {
    fprintf(stderr, "allibot_sim: error: cannot read %s\n", argv[1]);
    return 2;
  }
  avr = avr_make_mcu_by_name("atmega328p");
  avr_init(avr);
  avr_load_firmware(avr, &firmware);
  avr->frequency = F_CPU;
  avr->sleep = no_wall_sleep;
  // INT0 and INT1 sit on servo pins D2 and D3, and the firmware enables neither; simavr
  // would still poll a low pin every cycle for the level-triggered mode, which keeps a
  // sleeping AVR from skipping ahead.
  avr_extint_set_strict_lvl_trig(avr, 0, 0);
  avr_extint_set_strict_lvl_trig(avr, 1, 0);
  unsigned long free_from = strtoul(argv[2], NULL, 0);
  for (unsigned long a = free_from; a <= avr->ramend; ++a) avr->data[a] = PAINT;

  uint32_t stdio_off = 0;
  avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &stdio_off);
  stdio_off &= ~AVR_UART_FLAG_STDIO;  // the bytes are the protocol's, not text for the console
  avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &stdio_off);
  uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), on_uart_output, NULL);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF), on_uart_xoff, NULL);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON), on_uart_xon, NULL);
  for (int s = 0; s < SERVOS; ++s) {
    avr_irq_t* pin = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(kServoPort[s]), kServoBit[s]);
    avr_irq_register_notify(pin, on_servo_pin, (void*)(intptr_t)s);
  }
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 5), on_loop_marker, NULL);

  static char line[1 << 17];
  avr_cycle_count_t until = avr->cycle;
  while (fgets(line, sizeof(line), stdin)) {
    unsigned long us;
    char* hex = line;
    if (strncmp(line, "step ", 5) != 0) {
      fprintf(stderr, "allibot_sim: error: unknown command: %s", line);
      return 2;
    }
    us = strtoul(line + 5, &hex, 10);
    while (*hex == ' ') ++hex;
    for (; hex_value(hex[0]) >= 0 && hex_value(hex[1]) >= 0; hex += 2) {
      if (queue_tail - queue_head >= sizeof(queue)) break;  // more than the wire can hold: lost
      queue[queue_tail++ % sizeof(queue)] = (unsigned char)(hex_value(hex[0]) * 16 + hex_value(hex[1]));
    }
    if (queue_head != queue_tail && !feeding) {
      feeding = 1;
      avr_cycle_count_t at = next_byte_at > avr->cycle ? next_byte_at - avr->cycle : 1;
      avr_cycle_timer_register(avr, at, feed_uart, NULL);
    }
    // From where the last step was to end, not where it did: a sleep may run past it.
    until += (avr_cycle_count_t)us * (F_CPU / 1000000u);
    while (avr->cycle < until) {
      int state = avr_run(avr);
      if (state == cpu_Done || state == cpu_Crashed) {
        fprintf(stderr, "allibot_sim: error: the firmware stopped (state %d)\n", state);
        return 1;
      }
    }
    if (out_count == 0) fputc('-', replies);
    for (size_t i = 0; i < out_count; ++i) fprintf(replies, "%02x", out_bytes[i]);
    out_count = 0;
    for (int s = 0; s < SERVOS; ++s) fprintf(replies, " %llu", (unsigned long long)width[s]);
    unsigned long lowest = free_from;
    while (lowest <= avr->ramend && avr->data[lowest] == PAINT) ++lowest;
    fprintf(replies, " %llu %lu\n", (unsigned long long)worst_loop, (unsigned long)(avr->ramend + 1 - lowest));
    fflush(replies);
  }
  return 0;
}
