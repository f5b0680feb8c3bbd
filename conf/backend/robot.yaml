# The physical Alli-bot (docs/hardware.md): serial (ZigBee) link + overhead camera.
#   python -m allibot backend=robot backend.port=/dev/ttyUSB0 backend.camera=0 backend.floor_map=floor_map.json
# Every setting and its default: RobotBackendConfig in allibot/backends/config.py.
defaults:
  - base_robot
  - _self_
