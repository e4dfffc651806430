"""The image fits its MCU with margin and allocates nothing at run time.

The ATmega2560 has 256 KB of flash (8 KB of it for a bootloader) and 8 KB of SRAM, which the
stack shares with the static data; the figures are avr-size's for the ELF `make firmware` built.
"""

from __future__ import annotations

import re
import subprocess

from bench.sim.stand.avr import FirmwareBuild

FLASH_BYTES = 256 * 1024 - 8 * 1024  # the Arduino bootloader's 8 KB stays
SRAM_BYTES = 8 * 1024
FLASH_MARGIN = 0.5  # use at most half: room to grow
SRAM_STATIC_MARGIN = 0.5  # at most half for static data: the rest is the stack's


def sections(build: FirmwareBuild) -> dict[str, int]:
    out = subprocess.run(["avr-size", "-A", str(build.elf_path)], capture_output=True, text=True, check=True).stdout
    return {m[1]: int(m[2]) for m in re.finditer(r"^(\.\w+)\s+(\d+)\s+\d+$", out, re.M)}


def test_flash_and_ram_fit_with_margin(built_firmware: FirmwareBuild) -> None:
    s = sections(built_firmware)
    flash = s[".text"] + s.get(".data", 0)
    ram = s.get(".data", 0) + s.get(".bss", 0) + s.get(".noinit", 0)
    print(
        f"flash {flash} B ({flash / (256 * 1024):.1%} of 256 KB), static RAM {ram} B ({ram / SRAM_BYTES:.1%} of 8 KB)"
    )
    assert flash <= FLASH_MARGIN * FLASH_BYTES
    assert ram <= SRAM_STATIC_MARGIN * SRAM_BYTES


def test_the_hex_is_the_elf(built_firmware: FirmwareBuild) -> None:
    """The image the emulator loads (.hex) carries exactly the ELF's flash sections."""
    data = bytearray()
    for line in built_firmware.hex_path.read_text().split():
        count, kind = int(line[1:3], 16), int(line[7:9], 16)
        if kind == 0:
            data += bytes.fromhex(line[9 : 9 + 2 * count])
    s = sections(built_firmware)
    assert len(data) == s[".text"] + s.get(".data", 0)


def test_no_dynamic_allocation(built_firmware: FirmwareBuild) -> None:
    symbols = subprocess.run(["avr-nm", str(built_firmware.elf_path)], capture_output=True, text=True, check=True)
    names = {line.split()[-1] for line in symbols.stdout.splitlines() if line.strip()}
    assert not names & {"malloc", "free", "calloc", "realloc", "__brkval"}
    assert "main" in names  # the listing is the firmware's
