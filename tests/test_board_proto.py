"""The firmware's pack/unpack (firmware/board/tb_proto.c) and the host's cantools on the DBC
agree: on shared vectors (random and at the range edges), both directions."""

from __future__ import annotations

import ctypes
import json
import random
import re
import subprocess

import cantools
import pytest

from support import boardlib
from support import DEFAULT_BOARD_BIN, REPO_ROOT
from afsmc import params
from afsmc.transport.vcan import frame_ids, load_dbc

ID = frame_ids()  # message name -> CAN identifier, from the DBC


@pytest.fixture(scope="module")
def lib():
    subprocess.run(["make", "-s", "-C", str(REPO_ROOT), "board"], check=True, stdout=subprocess.DEVNULL)
    return boardlib.load()


@pytest.fixture(scope="module")
def db():
    return load_dbc()


# host -> board: C field name -> DBC signal name
HOST_MSGS = {
    "STATE": {"depth_um": "depth", "velocity_um_s": "velocity", "seq": "seq"},
    "SETPOINT_POS": {"z_d_um": "z_d", "z_d_dot_um_s": "z_d_dot", "seq": "seq"},
    "SETPOINT_ACC": {"z_d_ddot_um_s2": "z_d_ddot", "seq": "seq", "time_us": "time"},
    "PARAM_WRITE": {"index": "index", "value": "value"},
}


def raw_range(msg, sig_name):
    s = msg.get_signal_by_name(sig_name)
    lo = round((s.minimum - s.offset) / s.scale)
    hi = round((s.maximum - s.offset) / s.scale)
    return lo, hi


def vectors(msg, fields, rng, n=200):
    ranges = {f: raw_range(msg, s) for f, s in fields.items()}
    out = []
    for _ in range(n):
        out.append({f: rng.randint(lo, hi) for f, (lo, hi) in ranges.items()})
    for edge in (0, 1):  # all at min, all at max
        out.append({f: r[edge] for f, r in ranges.items()})
    return out


@pytest.mark.parametrize("name", sorted(HOST_MSGS))
def test_c_unpack_reads_what_cantools_encodes_and_c_pack_writes_the_same_bytes(lib, db, name):
    msg = db.get_message_by_name(name)
    fields = HOST_MSGS[name]
    for v in vectors(msg, fields, random.Random(name)):
        data = msg.encode({fields[f]: x for f, x in v.items()}, scaling=False, strict=True)
        status, got = boardlib.unpack(lib, name, data)
        assert status == "OK", (v, data.hex())
        assert got == v
        assert boardlib.pack(lib, name, **v) == data


@pytest.mark.parametrize("name,field", [("STATE", "depth_um"), ("STATE", "velocity_um_s"),
                                        ("SETPOINT_POS", "z_d_um"), ("SETPOINT_POS", "z_d_dot_um_s"),
                                        ("SETPOINT_ACC", "z_d_ddot_um_s2")])
def test_values_just_outside_the_dbc_range_are_refused_by_both_and_clamped_by_c_pack(lib, db, name, field):
    msg = db.get_message_by_name(name)
    fields = HOST_MSGS[name]
    lo, hi = raw_range(msg, fields[field])
    base = {f: 0 for f in fields}
    for bad, edge in ((hi + 1, hi), (lo - 1, lo)):
        with pytest.raises(cantools.database.errors.EncodeError):
            msg.encode({fields[f]: x for f, x in {**base, field: bad}.items()}, scaling=False, strict=True)
        # the same bytes a non-checking encoder would produce: the firmware refuses them
        wire = msg.encode({fields[f]: x for f, x in {**base, field: bad}.items()}, scaling=False,
                          strict=False)
        assert boardlib.unpack(lib, name, wire) == ("OUT_OF_RANGE", None)
        # packing clamps to the edge, which both accept
        packed = boardlib.pack(lib, name, **{**base, field: bad})
        assert msg.decode(packed, scaling=False)[fields[field]] == edge


@pytest.mark.parametrize("name", sorted(HOST_MSGS))
def test_c_unpack_refuses_every_wrong_length(lib, db, name):
    msg = db.get_message_by_name(name)
    good = bytes(msg.length)
    for n in range(0, 9):
        if n == msg.length:
            continue
        data = (good + bytes(8))[:n]
        assert boardlib.unpack(lib, name, data)[0] == "BAD_LENGTH", n


BOARD_MSGS = {
    "THRUST": {"thrust_uN": "thrust", "seq": "seq", "mode": "mode", "limited": "limited",
               "core_sat": "core_sat", "setpoint_stale": "setpoint_stale",
               "forced_zero": "forced_zero", "step": "step"},
    "TELEM_A": {"s_q4": "s", "d_hat_uN": "d_hat"},
    "TELEM_B": {"k_uN": "K", "sat_events": "sat_events", "limit_events": "limit_events"},
    "PARAM_ACK": {"index": "index", "op": "op", "status": "status", "value": "value"},
    "CMD_ACK": {"cmd": "cmd", "result": "result", "mode": "mode", "detail": "detail"},
    "STATUS": {"mode": "mode", "fault_watchdog": "fault_watchdog", "fault_config": "fault_config",
               "fault_tx": "fault_tx", "fault_rx_overflow": "fault_rx_overflow",
               "clock_sim": "clock_sim", "proto_version": "proto_version",
               "last_seq": "last_seq", "board_time_us": "board_time",
               "fault_bus_off": "fault_bus_off", "fault_sensor": "fault_sensor"},
    "TIMING": {"jitter_max_us": "jitter_max", "jitter_mean_us": "jitter_mean",
               "exec_max_us": "exec_max", "overruns": "overruns"},
}


@pytest.mark.parametrize("name", sorted(BOARD_MSGS))
def test_cantools_decodes_what_c_packs(lib, db, name):
    msg = db.get_message_by_name(name)
    fields = BOARD_MSGS[name]
    rng = random.Random(name)
    for v in vectors(msg, fields, rng):
        # the C structs hold booleans as bool
        cv = {f: bool(x) if msg.get_signal_by_name(fields[f]).length == 1 else x
              for f, x in v.items()}
        data = boardlib.pack(lib, name, **cv)
        assert len(data) == msg.length
        got = msg.decode(data, scaling=False, decode_choices=False)
        assert {f: int(got[s]) for f, s in fields.items()} == {f: int(x) for f, x in v.items()}
        assert data == msg.encode({fields[f]: int(x) for f, x in v.items()}, scaling=False)


@pytest.mark.parametrize("x, want", [(0, 0), (65534, 65534), (65535, 65535), (65536, 65535),
                                     (2**32 - 1, 65535)])
def test_a_32_bit_counter_is_sent_as_a_saturating_u16(lib, x, want):
    lib.tb_sat_u16.restype = ctypes.c_uint16
    assert lib.tb_sat_u16(ctypes.c_uint32(x)) == want


def test_counters_frame_is_four_little_endian_u16(lib, db):
    msg = db.get_message_by_name("COUNTERS_A")
    data = boardlib.pack(lib, "COUNTERS_A", v=(ctypes.c_uint16 * 4)(1, 300, 65535, 7))
    assert msg.decode(data) == {"drop_unknown_id": 1, "drop_bad_length": 300,
                                "drop_out_of_range": 65535, "drop_stale_seq": 7}


def test_dbc_ids_and_lengths_match_the_firmwares_header(db):
    # tb_proto.h is the firmware's copy of the DBC's identifiers and lengths: checked here
    text = (REPO_ROOT / "firmware" / "board" / "tb_proto.h").read_text()
    ids = {m: int(v, 16) for m, v in re.findall(r"#define TB_ID_(\w+)\s+0x([0-9A-F]+)u", text)}
    lens = dict(re.findall(r"#define TB_LEN_(\w+)\s+([0-9]+)u", text))
    assert ids == ID
    for m in db.messages:
        assert int(lens.get(m.name, lens.get(m.name.rsplit("_", 1)[0], -1))) == m.length, m.name


def test_the_firmwares_own_table_is_the_generated_one():
    out = subprocess.run([str(DEFAULT_BOARD_BIN), "--list-params"], check=True,
                         capture_output=True, text=True).stdout
    keys = ("index", "name", "unit", "min", "max", "default", "scale_mult", "scale_div", "exp2")
    assert json.loads(out) == [{k: getattr(p, k) for k in keys} for p in params.table()]


def test_dbc_parameter_names_are_the_tables_in_order(db):
    table = params.table()
    for msg_name in ("PARAM_READ", "PARAM_WRITE", "PARAM_ACK"):
        choices = db.get_message_by_name(msg_name).get_signal_by_name("index").choices
        assert {int(k): str(v) for k, v in choices.items()} == {p.index: p.name for p in table}
    assert all(len(p.name) <= 16 for p in table)  # MAVLink param_id
    assert all(p.min <= p.default <= p.max for p in table)
