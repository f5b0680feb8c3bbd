// Host harness for tests/test_servo_pulses.py: "set <channel> <us>" sets a width,
// "edges <n>" prints the next n compare-match events as "<low> <high> <ticks>".
#include <cstdio>
#include <cstring>

#include "../allibot/servo_pulses.h"

int main() {
  allibot::PulseSchedule schedule;
  char command[8];
  while (std::scanf("%7s", command) == 1) {
    if (std::strcmp(command, "set") == 0) {
      unsigned channel, us;
      if (std::scanf("%u %u", &channel, &us) != 2) return 1;
      schedule.set_us((uint8_t)channel, (uint16_t)us);
    } else if (std::strcmp(command, "edges") == 0) {
      unsigned n;
      if (std::scanf("%u", &n) != 1) return 1;
      for (unsigned i = 0; i < n; ++i) {
        allibot::PulseEdge edge = schedule.next();
        std::printf("%d %d %u\n", edge.low, edge.high, edge.ticks);
      }
    } else {
      return 1;
    }
  }
  return 0;
}
