"""Links between the SIL runner and the board process. One interface (base.BoardLink), one
module per link. A link registers here by name; the registry imports it only when used, so a
link whose module is not present in this checkout simply does not appear.

    vcan         afsmc.transport.vcan:VcanLink              (SocketCAN, the generated DBC)
    mavlink-udp  afsmc.transport.mavlink_udp:MavlinkUdpLink (MAVLink v2 over UDP, issue 5)
"""

from __future__ import annotations

import importlib

from afsmc.errors import UserError

TRANSPORTS: dict[str, str] = {
    "vcan": "afsmc.transport.vcan:VcanLink",
    "mavlink-udp": "afsmc.transport.mavlink_udp:MavlinkUdpLink",
}


def available() -> dict[str, type]:
    """The link classes importable in this checkout, by transport name."""
    out: dict[str, type] = {}
    for name, spec in TRANSPORTS.items():
        module, _, cls = spec.partition(":")
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name == module:
                continue
            raise
        out[name] = getattr(mod, cls)
    return out


def get(name: str) -> type:
    links = available()
    if name not in links:
        raise UserError(f"unknown transport {name!r} (available: {', '.join(links) or 'none'})")
    return links[name]
