import sys

from allibot.floormap.tool import main

print(
    "allibot.calibrate: deprecated: the camera's floor map is now 'python -m allibot.floormap' "
    "(mode=calibrate is the simulator fit)",
    file=sys.stderr,
)
main()
