"""A host that speaks the DBC to an in-process board (the board layer and its CAN adapter,
through boardlib, with no bus): what the board-layer tests share."""

from __future__ import annotations

from afsmc.transport.vcan import frame_ids, load_dbc
from support import boardlib

DB = load_dbc()
M = {m.name: m for m in DB.messages}
ID = frame_ids(DB)  # message name -> CAN identifier, from the DBC
PIDX = {str(n): int(i) for i, n in M["PARAM_WRITE"].get_signal_by_name("index").choices.items()}
CMD = {str(n): int(i) for i, n in M["BOARD_CMD"].get_signal_by_name("cmd").choices.items()}


class CanHost:
    def __init__(self, lib, lockstep: bool = True) -> None:
        self.b = boardlib.InProcessBoard(lockstep=lockstep, lib=lib)

    def send(self, name, **v):
        return self.b.rx(ID[name], M[name].encode(v, scaling=False, strict=True))

    @staticmethod
    def decode(frames, name):
        return [M[name].decode(f.data, scaling=False, decode_choices=False)
                for f in frames if f.id == ID[name]]

    def write(self, pname, value):
        return self.decode(self.send("PARAM_WRITE", index=PIDX[pname], value=value), "PARAM_ACK")[0]

    def read_ack(self, pname):
        return self.decode(self.send("PARAM_READ", index=PIDX[pname]), "PARAM_ACK")[0]

    def cmd(self, code):
        return self.decode(self.b.rx(ID["BOARD_CMD"], bytes([code])), "CMD_ACK")[0]

    def counters(self):
        """COUNTERS_A..E and the mode, from one STATUS_REQUEST."""
        fr = self.b.rx(ID["BOARD_CMD"], bytes([CMD["STATUS_REQUEST"]]))
        out = {}
        for n in ("COUNTERS_A", "COUNTERS_B", "COUNTERS_C", "COUNTERS_D", "COUNTERS_E"):
            out.update(self.decode(fr, n)[0])
        out["mode"] = self.decode(fr, "STATUS")[0]["mode"]
        return out
