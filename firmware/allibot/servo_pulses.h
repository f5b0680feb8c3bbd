// Servo pulses for the 12 joints from Timer1, without the Arduino Servo library (which
// Debian does not ship). Like that library, one timer drives the channels one after
// another: channel i's pulse ends where channel i+1's begins, then the line rests until
// the 20 ms frame is over. PulseSchedule is plain C++ (tests/test_servo_pulses.py runs it
// on the host); the AVR part at the bottom moves the pins from the compare-match ISR.
#pragma once
#include <stdint.h>

namespace allibot {

const uint8_t kServoChannels = 12;
const uint16_t kTicksPerUs = 2;  // Timer1 at F_CPU / 8 = 2 MHz
const uint16_t kMinPulseUs = 500, kMaxPulseUs = 2500, kFramePeriodUs = 20000;
// Shortest wait the ISR is asked for: anything shorter could be missed while it runs.
const uint16_t kMinGapTicks = 100;

// One compare-match event: lower channel ``low`` and raise channel ``high`` (-1: none),
// then come back after ``ticks``.
struct PulseEdge {
  int8_t low, high;
  uint16_t ticks;
};

class PulseSchedule {
 public:
  PulseSchedule() {
    for (uint8_t i = 0; i < kServoChannels; ++i) width_[i] = 1500 * kTicksPerUs;
  }

  // The pulse width of ``channel``, clamped to what a hobby servo takes.
  void set_us(uint8_t channel, uint16_t us) {
    if (us < kMinPulseUs) us = kMinPulseUs;
    if (us > kMaxPulseUs) us = kMaxPulseUs;
    width_[channel] = us * kTicksPerUs;  // on the AVR only with interrupts off: write_servo_us
  }

  uint16_t width_us(uint8_t channel) const { return width_[channel] / kTicksPerUs; }

  PulseEdge next() {
    PulseEdge edge;
    edge.low = current_ < kServoChannels ? (int8_t)current_ : -1;
    current_ = current_ + 1 > kServoChannels ? 0 : current_ + 1;
    if (current_ < kServoChannels) {
      edge.high = (int8_t)current_;
      edge.ticks = width_[current_];
      elapsed_ = (uint16_t)(elapsed_ + edge.ticks);
    } else {  // all pulses done: rest for the rest of the frame
      edge.high = -1;
      const uint16_t frame = kFramePeriodUs * kTicksPerUs;
      edge.ticks = elapsed_ + kMinGapTicks < frame ? (uint16_t)(frame - elapsed_) : kMinGapTicks;
      elapsed_ = 0;
    }
    return edge;
  }

 private:
  volatile uint16_t width_[kServoChannels];
  uint8_t current_ = kServoChannels;  // the first edge raises channel 0
  uint16_t elapsed_ = 0;
};

}  // namespace allibot

#ifdef __AVR__
#include <Arduino.h>
#include <avr/interrupt.h>
#include <util/atomic.h>

namespace allibot {

PulseSchedule servo_schedule;
volatile uint8_t* servo_port[kServoChannels];
uint8_t servo_mask[kServoChannels];

// Timer1 free-running at 2 MHz; each compare match moves OCR1A on by the edge's ticks,
// so the ISR's own latency never adds up from one edge to the next.
inline void start_servo_pulses(const uint8_t* pins) {
  for (uint8_t i = 0; i < kServoChannels; ++i) {
    pinMode(pins[i], OUTPUT);
    digitalWrite(pins[i], LOW);
    servo_port[i] = portOutputRegister(digitalPinToPort(pins[i]));
    servo_mask[i] = digitalPinToBitMask(pins[i]);
  }
  noInterrupts();
  TCCR1A = 0;
  TCCR1B = _BV(CS11);  // prescaler 8
  OCR1A = TCNT1 + kMinGapTicks;
  TIFR1 = _BV(OCF1A);
  TIMSK1 |= _BV(OCIE1A);
  interrupts();
}

// A 16-bit store is two byte stores on the AVR: the ISR must not read half of one.
inline void write_servo_us(uint8_t channel, uint16_t us) {
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { servo_schedule.set_us(channel, us); }
}

}  // namespace allibot

ISR(TIMER1_COMPA_vect) {
  using namespace allibot;
  PulseEdge edge = servo_schedule.next();
  if (edge.low >= 0) *servo_port[edge.low] &= ~servo_mask[edge.low];
  if (edge.high >= 0) *servo_port[edge.high] |= servo_mask[edge.high];
  OCR1A += edge.ticks;
}
#endif
