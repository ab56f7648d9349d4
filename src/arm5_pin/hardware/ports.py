"""Find the arm's board: serial ports with their USB ids and a guess of what is behind them.

:func:`list_ports` asks ``serial.tools.list_ports`` for the serial ports of this machine, adds
the emulated boards that ``arm5 sim`` runs (each registers its port while it runs:
:func:`register_sim`) and ``sim``, which starts a new one; :func:`classify` turns a USB vendor/product id into a
guess (an Arduino Mega 2560, or one of its clones with a CH340 or another USB-serial chip);
:func:`resolve_port` turns ``--port auto`` into the one arm board or says why it cannot (for a
bus arm, ``kind="feetech"``: the one bus-servo adapter, a CH340/CH343-style USB-serial chip of
vendor 0x1A86, or a running ``arm5 sim --bus feetech``; a Mega arm never picks a Feetech bus);
:func:`open_bridge` opens a :class:`~arm5_pin.hardware.bridge.ServoBridge` on a port, the
emulated board (with its servo model) included.

Example:
    >>> classify(0x2341, 0x0042)
    ('Arduino Mega 2560', True)
    >>> classify(0x1A86, 0x7523)
    ('CH340 USB-serial (Mega 2560 clone?)', True)
    >>> classify(None, None)
    (None, False)
"""

from __future__ import annotations

import json
import logging
import os
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from serial.tools import list_ports as _list_ports

from ..description.params import ArmParams
from ..exceptions import Arm5Error

if TYPE_CHECKING:
    from ..kinematics.model import Arm
    from .bridge import ServoBridge
    from .servo_model import ServoModel

log = logging.getLogger(__name__)

#: USB ids of boards that run the firmware: (vid, pid) -> name. Arduino LLC and Arduino SRL.
MEGA_IDS: dict[tuple[int, int], str] = {
    (0x2341, 0x0010): "Arduino Mega 2560",
    (0x2341, 0x0042): "Arduino Mega 2560",
    (0x2341, 0x0242): "Arduino Mega 2560 (bootloader)",
    (0x2A03, 0x0010): "Arduino Mega 2560",
    (0x2A03, 0x0042): "Arduino Mega 2560",
    (0x2341, 0x003F): "Arduino Mega ADK",
    (0x2341, 0x0044): "Arduino Mega ADK",
}

#: USB-serial chips of Mega 2560 clones: (vid, pid) -> chip. Such a port may be another device.
CLONE_IDS: dict[tuple[int, int], str] = {
    (0x1A86, 0x7523): "CH340",
    (0x1A86, 0x5523): "CH341",
    (0x1A86, 0x55D4): "CH9102",
    (0x0403, 0x6001): "FTDI FT232R",
    (0x10C4, 0xEA60): "CP210x",
}

#: The USB vendor of the USB-serial chips (CH340, CH343, CH9102, ...) of bus-servo adapters.
BUS_ADAPTER_VID = 0x1A86

#: What a port drives: an Arduino Mega 2560 running the firmware, or a Feetech servo bus.
PORT_KINDS = ("mega", "feetech")

#: The port name of the emulated board.
SIM = "sim"


class PortError(Arm5Error):
    """``--port auto`` found no arm board, or several."""


@dataclass(frozen=True)
class PortInfo:
    """One serial port.

    Attributes:
        device: What to pass as ``--port`` (``/dev/ttyACM0``, ``COM3``, ``sim``).
        description: The system's description of the port.
        vid, pid: USB vendor and product id (``None`` for a port that is not USB).
        serial_number, manufacturer: As the USB device reports them.
        guess: What is probably behind the port (``None``: nothing known).
        arm_board: Whether it is probably a board that runs the firmware.
        emulated: Whether it is an emulated board (a running ``arm5 sim``, or ``sim``).
        bus_adapter: Whether it is probably a bus-servo adapter (a USB-serial chip of vendor
            :data:`BUS_ADAPTER_VID`, or a running ``arm5 sim --bus feetech``).
        kind: What an emulated port is (``"mega"`` or ``"feetech"``); ``None`` for a real port.
    """

    device: str
    description: str
    vid: int | None
    pid: int | None
    serial_number: str | None
    manufacturer: str | None
    guess: str | None
    arm_board: bool
    emulated: bool = False
    bus_adapter: bool = False
    kind: str | None = None

    def usb_id(self) -> str:
        """``VID:PID`` in hex, or ``-``."""
        return f"{self.vid:04X}:{self.pid:04X}" if self.vid is not None and self.pid is not None else "-"

    def to_dict(self) -> dict[str, object]:
        """A JSON-friendly dict (``usb_id`` added)."""
        d = asdict(self)
        d["usb_id"] = self.usb_id()
        return d


def classify(vid: int | None, pid: int | None) -> tuple[str | None, bool]:
    """``(guess, arm_board)`` for a USB vendor/product id.

    A genuine Mega 2560 (Arduino's ids) and the USB-serial chips of its clones (CH340 and
    friends) count as arm boards; a clone's chip also sits on other devices, which the guess
    says with a question mark.
    """
    if vid is None or pid is None:
        return None, False
    key = (int(vid), int(pid))
    if key in MEGA_IDS:
        return MEGA_IDS[key], True
    if key in CLONE_IDS:
        return f"{CLONE_IDS[key]} USB-serial (Mega 2560 clone?)", True
    if key[0] in (0x2341, 0x2A03):
        return f"another Arduino board (PID {key[1]:04X})", False
    return None, False


def sim_port() -> PortInfo:
    """The entry of the emulated board (``--port sim`` starts one for the command)."""
    return PortInfo(
        SIM, "emulated ATmega2560 (simavr, firmware/sim)", None, None, None, None, "emulated Mega 2560", True, True
    )


def sims_dir() -> Path:
    """Where running ``arm5 sim`` boards register their ports: ``$XDG_RUNTIME_DIR/arm5-pin-sims``
    (or ``arm5-pin-sims-<uid>`` in the temporary folder without it)."""
    runtime = os.environ.get("XDG_RUNTIME_DIR")
    if runtime:
        return Path(runtime) / "arm5-pin-sims"
    return Path(tempfile.gettempdir()) / f"arm5-pin-sims-{os.getuid()}"


def register_sim(port: str, pid: int | None = None, eeprom: str | Path | None = None, kind: str = "mega") -> Path:
    """Register a running emulated board's port (``arm5 sim`` does) so that :func:`list_ports`
    lists it and ``--port auto`` finds it; returns the entry's file (remove it with
    :func:`unregister_sim`). An entry whose process has ended is dropped when read.

    Args:
        port: The emulated port (a pseudo-terminal).
        pid: The process serving it (default: this one).
        eeprom: The file that keeps its EEPROM, if any (shown in the listing).
        kind: ``"mega"`` (an emulated Mega 2560) or ``"feetech"`` (an emulated servo bus).

    Raises:
        ValueError: ``kind`` is neither.
    """
    if kind not in PORT_KINDS:
        raise ValueError(f"kind: expected one of {PORT_KINDS}, got {kind!r}")
    pid = os.getpid() if pid is None else int(pid)
    d = sims_dir()
    d.mkdir(mode=0o700, parents=True, exist_ok=True)
    path = d / f"sim-{pid}.json"
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps({"port": str(port), "pid": pid, "eeprom": str(eeprom) if eeprom else None, "kind": kind}))
    tmp.replace(path)
    return path


def unregister_sim(path: str | Path) -> None:
    """Remove an entry of :func:`register_sim` (missing is fine)."""
    Path(path).unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def running_sims() -> list[PortInfo]:
    """The emulated boards that ``arm5 sim`` runs now (their pseudo-terminals), by port."""
    d = sims_dir()
    out = []
    for path in sorted(d.glob("sim-*.json")) if d.is_dir() else []:
        try:
            entry = json.loads(path.read_text())
            port, pid = str(entry["port"]), int(entry["pid"])
            kind = str(entry.get("kind", "mega"))
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if not _alive(pid) or not Path(port).exists():
            path.unlink(missing_ok=True)  # the process has gone
            continue
        feetech = kind == "feetech"
        if feetech:
            desc = f"emulated Feetech STS3215 bus, arm5 sim --bus feetech pid {pid}"
            guess = "emulated Feetech bus (arm5 sim --bus feetech)"
        else:
            desc = f"emulated ATmega2560 (simavr), arm5 sim pid {pid}"
            guess = "emulated Mega 2560 (arm5 sim)"
        if entry.get("eeprom"):
            desc += f", EEPROM {entry['eeprom']}"
        kind = "feetech" if feetech else "mega"
        out.append(PortInfo(port, desc, None, None, None, None, guess, not feetech, True, feetech, kind))
    return sorted(out, key=lambda p: p.device)


def is_emulated(port: str) -> bool:
    """Whether ``port`` is ``sim`` or the port of a running ``arm5 sim``."""
    return port == SIM or any(p.device == port for p in running_sims())


def list_ports(include_sim: bool = True) -> list[PortInfo]:
    """Every serial port of this machine (``serial.tools.list_ports.comports``), classified,
    the running emulated boards (:func:`running_sims`), then ``sim`` when ``include_sim``."""
    out = []
    for p in sorted(_list_ports.comports(), key=lambda p: p.device):
        guess, arm = classify(p.vid, p.pid)
        desc = p.description if p.description and p.description != "n/a" else ""
        adapter = p.vid is not None and int(p.vid) == BUS_ADAPTER_VID
        out.append(
            PortInfo(p.device, desc, p.vid, p.pid, p.serial_number, p.manufacturer, guess, arm, bus_adapter=adapter)
        )
    seen = {p.device for p in out}
    out += [p for p in running_sims() if p.device not in seen]
    if include_sim:
        out.append(sim_port())
    return out


def resolve_port(port: str, ports: list[PortInfo] | None = None, kind: str = "mega") -> str:
    """``port`` itself, or for ``"auto"`` the one arm board among the ports: the real ones and
    the running emulated boards (``arm5 sim``).

    Args:
        port: A device, ``sim`` or ``auto``.
        ports: The ports to choose from (default: :func:`list_ports` without ``sim``).
        kind: What the arm is driven by: ``"mega"`` (a board running the firmware; an emulated
            Feetech bus is never picked) or ``"feetech"`` (a bus-servo adapter or an emulated
            Feetech bus; an emulated Mega is never picked).

    Raises:
        PortError: ``auto`` with no arm board (the message lists what is there and suggests
            ``--port sim``) or with several (it names them).
        ValueError: ``kind`` is neither.
    """
    if kind not in PORT_KINDS:
        raise ValueError(f"kind: expected one of {PORT_KINDS}, got {kind!r}")
    if port != "auto":
        return port
    if ports is None:
        ports = list_ports(include_sim=False)
    if kind == "feetech":
        return _resolve_bus(ports)
    boards = [p for p in ports if p.arm_board and p.kind != "feetech" and p.device != SIM]
    if len(boards) == 1:
        log.info("--port auto: %s (%s)", boards[0].device, boards[0].guess)
        return boards[0].device
    if not boards:
        seen = ", ".join(f"{p.device} ({p.usb_id()})" for p in ports if p.device != SIM) or "no serial ports at all"
        raise PortError(
            f"--port auto: no Arduino Mega 2560 (or CH340-style clone) is plugged in and no `arm5 sim` "
            f"runs; found {seen}. Plug the board in, name the port, or use --port sim for the emulated board"
        )
    names = ", ".join(f"{p.device} ({p.guess})" for p in boards)
    raise PortError(f"--port auto: {len(boards)} possible arm boards ({names}); name one with --port")


def _resolve_bus(ports: list[PortInfo]) -> str:
    """The one bus-servo adapter (or running emulated Feetech bus) among ``ports``."""
    buses = [p for p in ports if p.bus_adapter and p.kind != "mega" and p.device != SIM]
    if len(buses) == 1:
        log.info("--port auto: %s (%s)", buses[0].device, buses[0].guess or buses[0].description)
        return buses[0].device
    if not buses:
        seen = ", ".join(f"{p.device} ({p.usb_id()})" for p in ports if p.device != SIM) or "no serial ports at all"
        raise PortError(
            f"--port auto: no bus-servo adapter (a USB-serial chip of vendor {BUS_ADAPTER_VID:04X}, CH340/CH343) is "
            f"plugged in and no `arm5 sim --bus feetech` runs; found {seen}. Plug the adapter in, name the port, "
            "or use --port sim for an emulated bus"
        )
    names = ", ".join(f"{p.device} ({p.guess or p.description})" for p in buses)
    raise PortError(f"--port auto: {len(buses)} possible servo buses ({names}); name one with --port")


def open_bridge(
    port: str,
    arm: Arm | ArmParams | None = None,
    servo_model: ServoModel | None = None,
    *,
    eeprom: str | Path | None = None,
    **kwargs: Any,
) -> ServoBridge:
    """A connected :class:`~arm5_pin.hardware.bridge.ServoBridge` on ``port`` (``auto`` resolved)
    for ``arm`` (an :class:`~arm5_pin.kinematics.model.Arm` or its description; default: the
    paper's arm).

    For ``sim`` the emulated board starts with the servo model ``servo_model`` (a
    :class:`~arm5_pin.hardware.servo_model.ServoModel`; default: its defaults) and stops when the
    bridge closes (``bridge.board`` is the :class:`~arm5_pin.hardware.emulator.EmulatedBoard`);
    ``eeprom`` keeps its EEPROM in a file between runs.
    """
    from .bridge import ServoBridge
    from .emulator import EmulatedBoard
    from .servo_model import ServoModel

    params = arm if isinstance(arm, ArmParams) else (arm.params if arm is not None else ArmParams.default())
    arm = arm if arm is not None else params
    port = resolve_port(port)
    if port != SIM:
        return ServoBridge(port, arm, **kwargs)
    model = servo_model if servo_model is not None else ServoModel()
    board = EmulatedBoard(params, sim_args=model.sim_args(params), eeprom=eeprom)
    try:
        device = board.start()
        bridge = ServoBridge(device, arm, **kwargs)
    except BaseException:
        board.close()
        raise
    bridge.board = board
    return bridge
