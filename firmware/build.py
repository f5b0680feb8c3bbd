"""Build firmware/allibot for the Arduino Nano and check its budgets: see allibot/hardware/firmware_build.py."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # allibot sits beside firmware/
from allibot.hardware.firmware_build import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
