"""``python -m allibot.emulator``: a simulated Alli-bot behind a pseudo-terminal, and its overhead camera.

The robot's firmware is either its Python mirror or, with
``--firmware avr``, the real ``allibot.elf`` built from ``firmware/allibot`` and run in
simavr (``firmware.py``); its body is the MuJoCo simulation (``robot.py``). The camera
(``camera.py``) is a pinhole camera 2.5 m above the course, drawn from the simulation
and served as an MJPEG stream on 127.0.0.1, with optional noise; its floor map (the
homography of the markers' plane) is written to a file.

When ready it prints ``serial: <path>``, ``camera: <url>``, ``floor_map: <file>`` and
``clock: <file>``: a host given ``backend.clock=<file>`` runs on the simulated clock, in
lock-step with the emulator (``robot.py``), at most ``--speed`` times the wall clock (0:
as fast as the host goes); without it the emulator keeps the wall clock.
Faults for tests: ``GET /fault?kind=occlude|stall|silence|corrupt|truncate|drop&seconds=S``
(red marker hidden, camera frozen, nothing reaches the robot, the robot's frames
corrupted, cut off halfway, the radio link gone both ways), at once, or with
``&after_start=A`` from A simulated seconds into the next run.
Ground truth: ``GET /truth`` (the runs' true speeds, computed like the host's, and how
close each came to the goal; docs/hardware.md).
"""
