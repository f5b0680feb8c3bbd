// Host harness: the sketch itself (allibot/allibot.ino, its handle() dispatch and loop())
// on stubs of the Arduino calls it makes. Serial reads the raw bytes given on stdin and
// writes the sketch's replies to stdout; millis() stays at 0, so no status period or
// watchdog falls. At the end the harness adds a STATUS frame of its own whose
// watchdog-trips byte carries the sketch's count of rejected frames (capped at 255).
#include <cstdio>
#include <cstring>
#include <vector>

#include "../allibot/protocol.h"

const uint8_t OUTPUT = 1, A0 = 14;
struct HostSerial {
  std::vector<uint8_t> in;
  size_t next = 0;
  void begin(long) {}
  int available() const { return (int)(in.size() - next); }
  int read() { return in[next++]; }
  size_t write(const uint8_t* b, size_t n) { return std::fwrite(b, 1, n, stdout); }
} Serial;
unsigned long millis() { return 0; }
void pinMode(uint8_t, uint8_t) {}
void digitalWrite(uint8_t, int) {}
int digitalRead(uint8_t) { return 0; }
namespace allibot {
void start_servo_pulses(const uint8_t*) {}
void write_servo_us(uint8_t, uint16_t) {}
}  // namespace allibot

#include "../allibot/allibot.ino"

int main() {
  int c;
  while ((c = std::getchar()) != EOF) Serial.in.push_back((uint8_t)c);
  setup();
  while (Serial.available() > 0) loop();
  uint8_t status[30] = {0}, out[128];
  status[5] = (uint8_t)(reader.rejected > 255 ? 255 : reader.rejected);
  std::fwrite(out, 1, build(kStatus, 0, status, sizeof(status), out), stdout);
  return 0;
}
