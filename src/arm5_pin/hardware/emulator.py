"""The emulated board: the servo firmware running as an ATmega2560 on libsimavr.

:class:`EmulatedBoard` builds the firmware and the harness (``make -C firmware``) if needed,
starts ``firmware/sim/build/arm5_sim`` on the built ELF, and gives the pseudo-terminal that
stands for the board's USB serial port. The harness records every complete pulse on the
servo pins, timed by the simulated 16 MHz clock; :meth:`EmulatedBoard.pulses` reads them.

Example (needs the Debian packages gcc-avr, avr-libc, arduino-core-avr, libsimavr-dev)::

    with EmulatedBoard() as board:
        print(board.port)          # e.g. /dev/pts/3
"""

from __future__ import annotations

import hashlib
import logging
import os
import select
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..description.params import ArmParams
from ..exceptions import Arm5Error
from .firmware_config import firmware_config_header

log = logging.getLogger(__name__)

#: Clock of the emulated ATmega2560 (Hz).
F_CPU = 16_000_000


class EmulatorError(Arm5Error):
    """The firmware or the harness cannot be built, or the emulated board does not start."""


def firmware_dir() -> Path:
    """The ``firmware/`` folder of the source tree (``$ARM5_FIRMWARE_DIR`` overrides it)."""
    env = os.environ.get("ARM5_FIRMWARE_DIR")
    path = Path(env) if env else Path(__file__).resolve().parents[3] / "firmware"
    if not (path / "Makefile").is_file():
        raise EmulatorError(f"firmware folder not found at {path} (set ARM5_FIRMWARE_DIR)")
    return path


def build(target: str = "all", *variables: str) -> Path:
    """Run ``make -C firmware TARGET [VAR=value ...]`` (incremental); returns the firmware folder.

    Raises:
        EmulatorError: make failed; the message carries the end of its output.
    """
    fw = firmware_dir()
    proc = subprocess.run(["make", "-C", str(fw), "-s", target, *variables], capture_output=True, text=True)
    if proc.returncode != 0:
        tail = "\n".join((proc.stdout + proc.stderr).strip().splitlines()[-15:])
        raise EmulatorError(f"make -C {fw} {target} failed:\n{tail}")
    return fw


def build_for(params: ArmParams | None = None) -> Path:
    """Build the firmware and the harness for an arm description; returns the ELF.

    The default description uses the committed ``arm5_config.h``. Any other gets its header
    generated into ``firmware/build/variants/<hash>/`` and a build of its own there.
    """
    fw = build("all")
    if params is None:
        return fw / "build/arm5_servo.elf"
    header = firmware_config_header(params)
    if header == (fw / "arm5_servo/arm5_config.h").read_text(encoding="utf-8"):
        return fw / "build/arm5_servo.elf"
    key = hashlib.sha256(header.encode()).hexdigest()[:12]
    variant = fw / "build/variants" / key
    variant.mkdir(parents=True, exist_ok=True)
    path = variant / "arm5_config.h"
    if not path.exists() or path.read_text(encoding="utf-8") != header:
        path.write_text(header, encoding="utf-8")
    log.info("building the firmware for %s in %s", params.source or params.name, variant)
    build("firmware", f"BUILD=build/variants/{key}", f"CONFIG={path}")
    return variant / "arm5_servo.elf"


@dataclass(frozen=True)
class PulseTrace:
    """Pulses recorded on the servo pins.

    Attributes:
        pin: Arduino pin of each pulse, ``(N,)`` int.
        t_rise: Time of each rising edge by the simulated clock (s), ``(N,)``.
        width_us: Pulse width (us), ``(N,)``.
        delimiters: Times at which a frame delimiter reached USART0 (s), ``(M,)``.
    """

    pin: np.ndarray
    t_rise: np.ndarray
    width_us: np.ndarray
    delimiters: np.ndarray

    def on(self, pin: int) -> tuple[np.ndarray, np.ndarray]:
        """``(t_rise [s], width [us])`` of the pulses on one pin."""
        sel = self.pin == pin
        return self.t_rise[sel], self.width_us[sel]


class EmulatedBoard:
    """The firmware on an emulated ATmega2560 with USART0 on a pseudo-terminal.

    Args:
        params: The arm description the firmware is built for (default: the committed header,
            i.e. the packaged description).
        vcd: Also write a VCD trace of the servo pins to this file.
        max_seconds: Stop the emulator after this much wall-clock time (default: 1 hour).
        sim_args: More arguments for the harness (e.g. ``--servo`` settings of its servo model).

    The emulator stops when :meth:`stop` is called, when this process exits (it watches its
    stdin), or after ``max_seconds``.
    """

    def __init__(
        self,
        params: ArmParams | None = None,
        vcd: str | Path | None = None,
        max_seconds: float = 3600.0,
        sim_args: tuple[str, ...] = (),
    ) -> None:
        self.params = params
        self.sim_args = tuple(sim_args)
        self.vcd = Path(vcd) if vcd else None
        self.max_seconds = max_seconds
        self.port: str | None = None
        self._proc: subprocess.Popen[bytes] | None = None
        self._tmp: tempfile.TemporaryDirectory[str] | None = None
        self.pulse_file: Path | None = None

    def start(self, timeout: float = 20.0) -> str:
        """Build if needed, start the emulator and return its port.

        Raises:
            EmulatorError: Build failure, or the harness did not report its port in time.
        """
        elf = build_for(self.params)
        fw = firmware_dir()
        self._tmp = tempfile.TemporaryDirectory(prefix="arm5-sim-")
        self.pulse_file = Path(self._tmp.name) / "pulses.txt"
        cmd = [
            str(fw / "sim/build/arm5_sim"),
            str(elf),
            "--pulses",
            str(self.pulse_file),
            "--watch-stdin",
            "--max-seconds",
            f"{self.max_seconds:g}",
        ]
        if self.vcd:
            cmd += ["--vcd", str(self.vcd)]
        cmd += list(self.sim_args)
        log.info("starting the emulated board: %s", " ".join(cmd))
        self._proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        deadline = time.monotonic() + timeout
        assert self._proc.stdout is not None
        buf = b""
        while time.monotonic() < deadline:
            ready, _, _ = select.select([self._proc.stdout], [], [], 0.1)
            if ready:
                chunk = os.read(self._proc.stdout.fileno(), 4096)
                if not chunk:
                    break
                buf += chunk
                for line in buf.decode(errors="replace").splitlines():
                    if line.startswith("PORT "):
                        self.port = line.split(maxsplit=1)[1].strip()
                        log.info("emulated board on %s", self.port)
                        return self.port
            if self._proc.poll() is not None:
                break
        err = self._proc.stderr.read().decode(errors="replace") if self._proc.poll() is not None else ""
        self.stop()
        raise EmulatorError(f"the emulated board did not start: {err.strip() or 'no port reported'}")

    @property
    def running(self) -> bool:
        """Whether the emulator process is alive."""
        return self._proc is not None and self._proc.poll() is None

    def stop(self) -> None:
        """Stop the emulator (idempotent)."""
        proc, self._proc = self._proc, None
        if proc is None:
            return
        try:
            if proc.stdin:
                proc.stdin.close()
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.terminate()
            proc.wait(timeout=5)
        finally:
            for f in (proc.stdout, proc.stderr):
                if f:
                    f.close()

    def close(self) -> None:
        """Stop the emulator and delete its recordings."""
        self.stop()
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    def pulses(self) -> PulseTrace:
        """Every pulse recorded so far (the harness flushes its log every 100 us of sim time)."""
        if self.pulse_file is None:
            raise EmulatorError("the emulated board has not been started")
        pins, rises, widths, delims = [], [], [], []
        text = self.pulse_file.read_text() if self.pulse_file.exists() else ""
        for line in text.splitlines():
            parts = line.split()
            if len(parts) == 4 and parts[0] == "P":
                pins.append(int(parts[1]))
                rises.append(int(parts[2]))
                widths.append(int(parts[3]))
            elif len(parts) == 2 and parts[0] == "R":
                delims.append(int(parts[1]))
        return PulseTrace(
            np.array(pins, dtype=np.int64),
            np.array(rises, dtype=float) / F_CPU,
            np.array(widths, dtype=float) / (F_CPU / 1e6),
            np.array(delims, dtype=float) / F_CPU,
        )

    def __enter__(self) -> EmulatedBoard:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
