// The firmware side of docs/protocol.md: COBS framing, CRC-16/CCITT-FALSE, message layout.
// Plain C++ (no Arduino headers): tests/test_firmware_protocol.py compiles it on the host
// and exchanges frames with the Python codec.
#pragma once
#include <stddef.h>
#include <stdint.h>
#include <string.h>

namespace allibot {

// 3: a host's frames name its session; 2: SET_GAIT carries the PD rates and the saturation slope
const uint8_t kProtocolVersion = 3;
const size_t kMaxPayload = 96;

enum MessageType : uint8_t {
  kHello = 0x01, kSetGait = 0x02, kStart = 0x03, kStop = 0x04, kEstop = 0x05, kHeartbeat = 0x06,
  kErrorAngle = 0x07, kAck = 0x80, kVersion = 0x81, kNack = 0x82, kStatus = 0x83,
};

enum NackReason : uint8_t { kBadState = 1, kBadParameters = 2, kUnknownType = 3, kBadVersion = 4, kInUse = 5 };
const int kSetGaitFloats = 8 + 7;  // gait parameters, then the PD steering

inline uint16_t crc16(const uint8_t* data, size_t n) {
  uint16_t crc = 0xFFFF;
  for (size_t i = 0; i < n; ++i) {
    crc ^= (uint16_t)data[i] << 8;
    for (int b = 0; b < 8; ++b) crc = (crc & 0x8000) ? (uint16_t)((crc << 1) ^ 0x1021) : (uint16_t)(crc << 1);
  }
  return crc;
}

// COBS-encode n bytes into out (room for n + n / 254 + 2); appends the 0x00 delimiter.
inline size_t cobs_encode(const uint8_t* in, size_t n, uint8_t* out) {
  size_t code_at = 0, o = 1;
  uint8_t code = 1;
  for (size_t i = 0; i < n; ++i) {
    if (in[i] == 0) {
      out[code_at] = code;
      code_at = o++;
      code = 1;
    } else {
      out[o++] = in[i];
      if (++code == 0xFF) {
        out[code_at] = code;
        code_at = o++;
        code = 1;
      }
    }
  }
  out[code_at] = code;
  out[o++] = 0;
  return o;
}

// Decode one frame (without its delimiter); returns the payload length, or 0 when malformed.
inline size_t cobs_decode(const uint8_t* in, size_t n, uint8_t* out, size_t room) {
  size_t i = 0, o = 0;
  while (i < n) {
    uint8_t code = in[i++];
    if (code == 0) return 0;
    for (uint8_t k = 1; k < code; ++k) {
      if (i >= n || in[i] == 0 || o >= room) return 0;
      out[o++] = in[i++];
    }
    if (code != 0xFF && i < n) {
      if (o >= room) return 0;
      out[o++] = 0;
    }
  }
  return o;
}

// Bytes before the body: version, type, seq, then, in a host's frame (types below 0x80), its session u32.
inline size_t header_length(uint8_t type) { return type < 0x80 ? 7 : 3; }

// Body length of each type (-1: unknown type).
inline int body_length(uint8_t type) {
  switch (type) {
    case kHello: case kStart: case kStop: case kEstop: case kHeartbeat: return 0;
    case kSetGait: return 1 + kSetGaitFloats * 4;
    case kErrorAngle: return 4 + 4;
    case kAck: return 2;
    case kVersion: return 4;
    case kNack: return 3;
    case kStatus: return 1 + 4 + 1 + 12 * 2;
    default: return -1;
  }
}

struct Frame {
  uint8_t version, type, seq;  // a version other than kProtocolVersion: refuse it, session and body unread
  uint32_t session;            // the host's session (a robot's frame: 0)
  uint8_t body[kMaxPayload];
  size_t length;
};

// Validate a decoded payload (CRC, type, length) into a Frame. A frame of another
// protocol version is kept, so that the robot can refuse it instead of ignoring the host.
inline bool parse(const uint8_t* payload, size_t n, Frame* frame) {
  if (n < 5 || n > kMaxPayload) return false;
  uint16_t crc = (uint16_t)payload[n - 2] | ((uint16_t)payload[n - 1] << 8);
  if (crc16(payload, n - 2) != crc) return false;
  int expected = body_length(payload[1]);
  if (expected < 0) return false;
  frame->version = payload[0];
  frame->type = payload[1];
  frame->seq = payload[2];
  frame->session = 0;
  frame->length = 0;
  if (frame->version != kProtocolVersion) return true;  // its layout may differ: only its type is read
  size_t header = header_length(frame->type);
  if (n != header + (size_t)expected + 2) return false;
  if (header > 3) memcpy(&frame->session, payload + 3, 4);  // little-endian, as the AVR and the host
  frame->length = (size_t)expected;
  memcpy(frame->body, payload + header, frame->length);
  return true;
}

// Build a robot's frame (payload + CRC, COBS, delimiter; no session) into out; returns its length.
inline size_t build(uint8_t type, uint8_t seq, const uint8_t* body, size_t n, uint8_t* out) {
  uint8_t payload[kMaxPayload];
  payload[0] = kProtocolVersion;
  payload[1] = type;
  payload[2] = seq;
  memcpy(payload + 3, body, n);
  uint16_t crc = crc16(payload, n + 3);
  payload[n + 3] = (uint8_t)(crc & 0xFF);
  payload[n + 4] = (uint8_t)(crc >> 8);
  return cobs_encode(payload, n + 5, out);
}

// Reassembles frames from a byte stream, one byte at a time (as they come off the UART).
class FrameReader {
 public:
  // Returns true when ``frame`` holds a new valid message.
  bool push(uint8_t byte, Frame* frame) {
    if (byte != 0) {
      if (length_ < sizeof(buffer_)) buffer_[length_++] = byte;
      else overflow_ = true;
      return false;
    }
    bool ok = false;
    if (!overflow_ && length_ > 0) {
      uint8_t payload[kMaxPayload];
      size_t n = cobs_decode(buffer_, length_, payload, sizeof(payload));
      ok = n > 0 && parse(payload, n, frame);
    }
    if (!ok && (length_ > 0 || overflow_)) ++rejected;
    length_ = 0;
    overflow_ = false;
    return ok;
  }
  unsigned long rejected = 0;

 private:
  uint8_t buffer_[kMaxPayload + kMaxPayload / 254 + 2];
  size_t length_ = 0;
  bool overflow_ = false;
};

}  // namespace allibot
