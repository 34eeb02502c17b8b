"""Serial ports on this machine, with the servo controllers we know marked."""

from __future__ import annotations

from dataclasses import dataclass

POLOLU_VID = 0x1FFB
MAESTRO_PIDS = {0x0089: "Micro Maestro 6", 0x008A: "Mini Maestro 12", 0x008B: "Mini Maestro 18", 0x008C: "Mini Maestro 24"}
FTDI_VID = 0x0403  # the SSC-32U's USB serial chip (also many other boards)


@dataclass
class PortInfo:
    device: str
    description: str
    vid_pid: str
    controller: str | None


def identify(vid: int | None, pid: int | None, description: str, interface: str | None) -> str | None:
    if vid == POLOLU_VID:
        model = MAESTRO_PIDS.get(pid or -1, "Pololu device")
        text = (description or "") + " " + (interface or "")
        if "TTL" in text:
            return f"{model} (TTL port: use the Command port)"
        return f"{model} (command port)" if "Command" in text or pid in MAESTRO_PIDS else model
    if vid == FTDI_VID:
        return "FTDI serial (an SSC-32U?)"
    return None


def list_ports() -> list[PortInfo]:
    from serial.tools import list_ports as lp

    out = []
    for p in sorted(lp.comports(), key=lambda p: p.device):
        vid_pid = f"{p.vid:04X}:{p.pid:04X}" if p.vid is not None and p.pid is not None else "-"
        out.append(PortInfo(p.device, p.description or "", vid_pid, identify(p.vid, p.pid, p.description or "", p.interface)))
    return out
