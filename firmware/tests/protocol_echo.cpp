// Host harness: reads raw bytes on stdin, and for every valid frame writes back an ACK
// frame (acked type, seq) on stdout, or a NACK (type, seq, bad version) for a frame of
// another protocol version; at the end, a STATUS frame whose watchdog-trips
// byte carries the number of rejected frames (capped at 255).
#include <cstdio>

#include "../allibot/protocol.h"

int main() {
  allibot::FrameReader reader;
  allibot::Frame frame;
  uint8_t out[128];
  int c;
  while ((c = std::getchar()) != EOF) {
    if (!reader.push((uint8_t)c, &frame)) continue;
    if (frame.version != allibot::kProtocolVersion) {
      uint8_t body[3] = {frame.type, frame.seq, allibot::kBadVersion};
      std::fwrite(out, 1, allibot::build(allibot::kNack, frame.seq, body, 3, out), stdout);
    } else {
      uint8_t body[2] = {frame.type, frame.seq};
      std::fwrite(out, 1, allibot::build(allibot::kAck, frame.seq, body, 2, out), stdout);
    }
  }
  uint8_t status[30] = {0};
  status[5] = (uint8_t)(reader.rejected > 255 ? 255 : reader.rejected);
  std::fwrite(out, 1, allibot::build(allibot::kStatus, 0, status, sizeof(status), out), stdout);
  return 0;
}
