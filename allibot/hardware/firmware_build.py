"""Build the Alli-bot firmware for the Arduino Nano and check it against its budgets.

    python firmware/build.py [--sketch firmware/allibot] [--out firmware/build]

(``firmware/build.py`` calls ``main`` here; the emulator builds with ``build``.)

Compiles the sketch and the Arduino AVR core with Debian's avr-gcc (ATmega328P, 16 MHz,
the core's own flags) into ``allibot.elf`` and ``allibot.hex``, then runs the ELF in
simavr (``firmware/simavr/allibot_sim.c``) with the gait running and error angles
arriving at the host's control rate, and prints flash, static RAM, the measured peak
stack and the worst loop time. Exits 1 when a budget is exceeded, 2 when a tool is
missing (one line saying what to install). Static data alone over the RAM budget is
reported without simulating: the stack could only add to it.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from allibot.hardware.avr_session import AvrSession, measure_on_avr

FIRMWARE = Path(__file__).resolve().parents[2] / "firmware"

CORE = Path("/usr/share/arduino/hardware/arduino/avr")
PACKAGES = "apt-get install gcc-avr avr-libc binutils-avr arduino-core-avr simavr libsimavr-dev"
MCU, F_CPU = "atmega328p", 16_000_000
FLASH_BUDGET = 30_720  # the Nano's 32 KB less the bootloader
RAM_BUDGET = 1_536  # static RAM + peak stack: a quarter of the 2 KB kept free
CONTROL_PERIOD_S = 0.02  # s, the host's control tick (1 / TaskConfig.control_hz)
# A loop must also empty the 64-byte UART buffer before it fills (11 ms at 57600 baud).
LOOP_BUDGET_CYCLES = int(F_CPU * CONTROL_PERIOD_S / 2)

COMMON = ["-mmcu=" + MCU, f"-DF_CPU={F_CPU}L", "-DARDUINO=10807", "-DARDUINO_AVR_NANO", "-DARDUINO_ARCH_AVR"]
# The core does not compile with avr-gcc 5.4 without this (ArduinoCore-avr #633).
COMMON += ["-DDECIMAL_DIG=__DECIMAL_DIG__", "-Os", "-flto", "-ffunction-sections", "-fdata-sections"]
CXX_FLAGS = ["-std=gnu++11", "-fpermissive", "-fno-exceptions", "-fno-threadsafe-statics", "-w"]
C_FLAGS = ["-std=gnu11", "-w"]


class ToolMissing(RuntimeError):
    """A compiler, the Arduino core or libsimavr is not installed; says what to install."""


@dataclass(frozen=True)
class Sizes:
    flash: int  # .text + .data (the initial values live in flash)
    static_ram: int  # .data + .bss + .noinit
    free_ram_start: int  # first SRAM address above the static data: the stack grows down to here


def tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        raise ToolMissing(f"{name} not found: {PACKAGES}")
    return path


def compile_firmware(sketch: Path, out: Path) -> Path:
    """Sketch + core → ``allibot.elf`` and ``allibot.hex`` in ``out``; returns the ELF."""
    if not CORE.is_dir():
        raise ToolMissing(f"the Arduino AVR core is not in {CORE}: {PACKAGES}")
    gcc, gxx = tool("avr-gcc"), tool("avr-g++")
    out.mkdir(parents=True, exist_ok=True)
    includes = [f"-I{CORE / 'cores' / 'arduino'}", f"-I{CORE / 'variants' / 'eightanaloginputs'}", f"-I{sketch}"]
    ino = next(sketch.glob("*.ino"))
    # What the Arduino IDE does to a sketch: Arduino.h first, lines still counted in the .ino.
    main = out / f"{ino.name}.cpp"
    main.write_text(f'#include <Arduino.h>\n#line 1 "{ino}"\n{ino.read_text()}')
    objects = []
    for source in [main, *sorted((CORE / "cores" / "arduino").iterdir())]:
        if source.suffix not in (".c", ".cpp", ".S"):
            continue
        obj = out / f"{source.name}.o"
        compiler, flags = (gxx, CXX_FLAGS) if source.suffix == ".cpp" else (gcc, C_FLAGS)
        if source.suffix == ".S":
            flags = ["-x", "assembler-with-cpp"]
        subprocess.run([compiler, "-c", *COMMON, *flags, *includes, str(source), "-o", str(obj)], check=True)
        objects.append(str(obj))
    elf = out / "allibot.elf"
    subprocess.run(
        [gcc, "-mmcu=" + MCU, "-Os", "-flto", "-fuse-linker-plugin", "-Wl,--gc-sections", "-w"]
        + ["-o", str(elf), *objects, "-lm"],
        check=True,
    )
    subprocess.run(
        [tool("avr-objcopy"), "-O", "ihex", "-R", ".eeprom", str(elf), str(out / "allibot.hex")], check=True
    )
    return elf


def sizes(elf: Path) -> Sizes:
    table = subprocess.run([tool("avr-size"), "-A", str(elf)], capture_output=True, text=True, check=True).stdout
    section = {m[1]: (int(m[2]), int(m[3])) for m in re.finditer(r"^(\.\w+)\s+(\d+)\s+(\d+)", table, re.M)}
    size = {name: s for name, (s, _) in section.items()}
    ram = [name for name in (".data", ".bss", ".noinit") if name in section]
    end = max(section[n][0] + section[n][1] for n in ram) & 0xFFFF  # SRAM addresses carry 0x800000
    return Sizes(size[".text"] + size.get(".data", 0), sum(size[n] for n in ram), end)


def build_simulator(out: Path) -> Path:
    """The simavr harness, a GPL-3 program of its own (see its header)."""
    binary = out / "allibot_sim"
    source = FIRMWARE / "simavr" / "allibot_sim.c"
    if not Path("/usr/include/simavr/sim_avr.h").exists():
        raise ToolMissing(f"libsimavr's headers are not installed: {PACKAGES}")
    subprocess.run(
        [tool("gcc"), "-O2", "-Wall", "-Werror", "-o", str(binary), str(source), "-lsimavr"], check=True
    )
    return binary


@dataclass(frozen=True)
class Build:
    elf: Path
    simulator: Path  # allibot_sim, to run the ELF
    sizes: Sizes


def build(sketch: Path, out: Path) -> Build:
    """The firmware and the simulator that runs it, in ``out``."""
    elf = compile_firmware(sketch, out)
    return Build(elf, build_simulator(out), sizes(elf))


def report(sketch: Path, out: Path) -> list[str]:
    """Build, measure and print; returns the budgets exceeded (none: all is well)."""
    built = build(sketch, out)
    size = built.sizes
    print(f"firmware: {out / 'allibot.hex'} (ATmega328P, 16 MHz)")
    print(f"flash        {size.flash:6d} B   budget {FLASH_BUDGET} B")
    print(f"static RAM   {size.static_ram:6d} B")
    exceeded = [f"flash {size.flash} B > {FLASH_BUDGET} B"] if size.flash > FLASH_BUDGET else []
    if size.static_ram > RAM_BUDGET:
        return [*exceeded, f"static RAM {size.static_ram} B > {RAM_BUDGET} B before any stack"]
    with AvrSession(built.simulator, built.elf, size.free_ram_start) as avr:
        worst_loop, peak_stack = measure_on_avr(avr, CONTROL_PERIOD_S)
    ram = size.static_ram + peak_stack
    print(f"peak stack   {peak_stack:6d} B   (painted RAM, read in simavr)")
    print(f"RAM + stack  {ram:6d} B   budget {RAM_BUDGET} B")
    print(
        f"worst loop   {worst_loop:6d} cycles ({1000 * worst_loop / F_CPU:.2f} ms)   budget {LOOP_BUDGET_CYCLES}"
        f" cycles (half the {1000 * CONTROL_PERIOD_S:g} ms control period)"
    )
    if ram > RAM_BUDGET:
        exceeded.append(f"RAM + stack {ram} B > {RAM_BUDGET} B")
    if worst_loop > LOOP_BUDGET_CYCLES:
        exceeded.append(f"worst loop {worst_loop} cycles > {LOOP_BUDGET_CYCLES} cycles")
    return exceeded


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="firmware/build.py", description=__doc__.splitlines()[0])
    parser.add_argument("--sketch", type=Path, default=FIRMWARE / "allibot", help="the sketch's folder")
    parser.add_argument("--out", type=Path, default=None, help="where the build goes (default: a temp folder)")
    args = parser.parse_args(argv)
    try:
        with tempfile.TemporaryDirectory(prefix="allibot-firmware-") as scratch:
            exceeded = report(args.sketch.resolve(), (args.out or Path(scratch)).resolve())
    except ToolMissing as exc:
        print(f"firmware/build.py: error: {exc}", file=sys.stderr)
        return 2
    except subprocess.CalledProcessError as exc:
        print(f"firmware/build.py: error: {Path(exc.cmd[0]).name} failed (exit {exc.returncode})", file=sys.stderr)
        return 1
    for budget in exceeded:
        print(f"firmware/build.py: error: over budget: {budget}", file=sys.stderr)
    return 1 if exceeded else 0


if __name__ == "__main__":
    sys.exit(main())
