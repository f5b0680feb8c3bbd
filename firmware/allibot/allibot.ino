// Alli-bot firmware (Arduino Nano): speaks docs/protocol.md over the ZigBee serial link,
// runs the trot or anguilliform gait on board with the steering offsets from the host's
// error angle and the host's PD gains (thesis 5.5-5.8), enforces joint limits, stops the
// servos in the safe pose when nothing arrives within the watchdog time, and obeys one
// host at a time: the session whose frames keep arriving within that time.
//
// Build: `python firmware/build.py` (Debian's avr-gcc and Arduino core; sizes, stack and
// loop time checked against budgets), or the Arduino IDE (docs/hardware.md). gait.h,
// protocol.h and servo_pulses.h are plain C++ checked on the host by the tests.
#include "gait.h"
#include "protocol.h"
#include "servo_pulses.h"

using namespace allibot;

const long kBaud = 57600;
const unsigned long kWatchdogMs = 500;     // no frame for this long: safe pose, and the robot is free
const unsigned long kStatusPeriodMs = 100;
// A new pose once per servo frame (servo_pulses.h's kFramePeriodUs), the pulses taking a
// new width only at a frame's start, and at once when new steering arrives.
const unsigned long kPosePeriodMs = 20;
const uint16_t kFirmwareVersion = 3;
// Servo pins in joint order (body head, torso, tail 2, tail 1; hips 1-4; knees 1-4).
const uint8_t kPins[kJoints] = {2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, A0};
// Toggled once per loop (the Nano's LED pin): a scope, or simavr, reads the loop time there.
const uint8_t kLoopMarkerPin = 13;
// Collision-free limits (deg) as in conf/robot/allibot.yaml; the host checks them too.
const float kLimits[kJoints] = {40, 40, 40, 40, 45, 45, 45, 45, 45, 45, 45, 45};
// Sign and zero of each servo horn (deg) as mounted: calibrate per robot.
const int8_t kSign[kJoints] = {1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1};
const float kZero[kJoints] = {90, 90, 90, 90, 90, 90, 90, 90, 90, 90, 90, 90};

FrameReader reader;
GaitParams params;
PDSteering steering;
uint8_t gait_id = 0;
unsigned long last_error_stamp_ms = 0;  // the camera timestamp of the last error angle
uint8_t state = 0;  // 0 idle, 1 running, 2 stopped, 3 e-stopped, 4 watchdog
uint8_t watchdog_trips = 0;
unsigned long started_ms = 0, last_rx_ms = 0, last_status_ms = 0;  // last_rx_ms: the session's last frame
unsigned long last_pose_ms = 0;
bool pose_due = false;  // the steering changed since the last pose
bool bound = false;  // a session has held the robot (it still does while last_rx_ms is recent)
uint32_t session = 0;
float targets[kJoints];

void send(uint8_t type, uint8_t seq, const uint8_t* body, size_t n) {
  uint8_t out[128];
  Serial.write(out, build(type, seq, body, n, out));
}

void ack(const Frame& f) { uint8_t b[2] = {f.type, f.seq}; send(kAck, f.seq, b, 2); }
void nack(const Frame& f, uint8_t why) { uint8_t b[3] = {f.type, f.seq, why}; send(kNack, f.seq, b, 3); }

void write_servos(const float* angles) {
  for (int i = 0; i < kJoints; ++i) {
    float a = angles[i];
    if (a > kLimits[i]) a = kLimits[i];
    if (a < -kLimits[i]) a = -kLimits[i];
    targets[i] = a;
    write_servo_us(i, (int)(1500.0f + kSign[i] * a * (1000.0f / 90.0f)) + (int)((kZero[i] - 90) * 11.1f));
  }
}

void safe_pose() {  // joints straight, feet down: the robot rests on its wheels
  float zero[kJoints] = {0};
  write_servos(zero);
}

float f32(const uint8_t* p) { float v; memcpy(&v, p, 4); return v; }

void handle(const Frame& f) {
  if (f.version != kProtocolVersion) {  // a host of another release: say so, do nothing it asks
    if (f.type == kHello) {
      uint8_t b[4] = {kProtocolVersion, kFirmwareVersion & 0xFF, kFirmwareVersion >> 8, kJoints};
      send(kVersion, f.seq, b, 4);
    } else {
      nack(f, kBadVersion);
    }
    return;
  }
  unsigned long now = millis();
  // Another host's frame while the session's host is alive: refused, and it feeds neither the
  // watchdog nor the session, so a dead host's robot stops and is free whoever else keeps asking.
  if (bound && f.session != session && now - last_rx_ms <= kWatchdogMs) { nack(f, kInUse); return; }
  bound = true;  // a free robot is bound by any frame of this version: a host's first, or after a lapse
  session = f.session;
  last_rx_ms = now;
  switch (f.type) {
    case kHello: { uint8_t b[4] = {kProtocolVersion, kFirmwareVersion & 0xFF, kFirmwareVersion >> 8, kJoints};
                   send(kVersion, f.seq, b, 4); return; }
    case kSetGait:
      if (state == 1) { nack(f, kBadState); return; }
      gait_id = f.body[0];
      params.A_H = f32(f.body + 1); params.A_K = f32(f.body + 5); params.A_B = f32(f.body + 9);
      params.T = f32(f.body + 13); params.phase_lag = f32(f.body + 17); params.body_phase = f32(f.body + 21);
      params.tuck_hip = f32(f.body + 25); params.tuck_knee = f32(f.body + 29);
      steering.kp_body = f32(f.body + 33); steering.kd_body = f32(f.body + 37); steering.kp_leg = f32(f.body + 41);
      steering.kd_leg = f32(f.body + 45); steering.saturation_slope = f32(f.body + 49);
      steering.body_margin = f32(f.body + 53); steering.leg_margin = f32(f.body + 57);
      if (!(params.T > 0.0f) || gait_id > 1) { nack(f, kBadParameters); return; }
      ack(f); return;
    case kStart: state = 1; started_ms = millis(); pose_due = true; steering.reset(); ack(f); return;
    case kStop: state = 2; safe_pose(); ack(f); return;
    case kEstop: state = 3; safe_pose(); ack(f); return;
    case kHeartbeat: ack(f); return;
    case kErrorAngle: {  // at the control rate: no ack, the status reports
      unsigned long stamp;
      memcpy(&stamp, f.body + 4, 4);
      // The rate's dt from the camera's timestamps, as the host measured the errors.
      float dt = steering.has_previous ? (stamp - last_error_stamp_ms) / 1000.0f : 0.0f;
      last_error_stamp_ms = stamp;
      steering.update(f32(f.body) * 180.0f / kPi, dt);
      pose_due = true;
      return;
    }
    default: nack(f, kUnknownType);
  }
}

// Until the next interrupt (the millisecond tick, a byte in or out, a servo edge): nothing
// the loop looks at changes before one. An idle AVR draws less, and simavr skips the cycles.
#ifdef __AVR__
#include <avr/sleep.h>
void idle() {
  set_sleep_mode(SLEEP_MODE_IDLE);
  sleep_mode();
}
#else
void idle() {}
#endif

void setup() {
  Serial.begin(kBaud);
  pinMode(kLoopMarkerPin, OUTPUT);
  steering.reset();
  safe_pose();
  start_servo_pulses(kPins);
}

void loop() {
  digitalWrite(kLoopMarkerPin, !digitalRead(kLoopMarkerPin));
  Frame f;
  while (Serial.available() > 0) {
    if (reader.push((uint8_t)Serial.read(), &f)) handle(f);
  }
  unsigned long now = millis();
  if (state == 1 && now - last_rx_ms > kWatchdogMs) {
    state = 4;
    ++watchdog_trips;
    safe_pose();
  }
  if (state == 1 && (pose_due || now - last_pose_ms >= kPosePeriodMs)) {
    last_pose_ms = now;
    pose_due = false;
    float t = (now - started_ms) / 1000.0f, out[kJoints];
    if (gait_id == 0) trot(t, params, steering.body, steering.leg, out);
    else anguilliform(t, params, steering.body, out);
    write_servos(out);
  }
  if (now - last_status_ms >= kStatusPeriodMs) {
    last_status_ms = now;
    uint8_t b[30];
    float t = state == 1 ? (now - started_ms) / 1000.0f : 0.0f;
    b[0] = state; memcpy(b + 1, &t, 4); b[5] = watchdog_trips;
    for (int i = 0; i < kJoints; ++i) { int16_t c = (int16_t)(targets[i] * 100.0f); memcpy(b + 6 + 2 * i, &c, 2); }
    send(kStatus, 0, b, sizeof(b));
  }
  idle();
}
