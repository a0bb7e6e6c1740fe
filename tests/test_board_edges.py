"""Edges of the board layer (firmware/board/) through its CAN adapter, in process: every
parameter at min, max, min-1 and max+1 against the table people read (the generated
PARAMETERS.md, parsed as text, not the firmware's own table), the sequence window's edges on the state
and the setpoint streams, and asymmetric board thrust limits with a command of either sign.

Expected thrust words are worked out by hand: on the first step after ARM with the paper's
default parameters (D^ = 0), a depth error of 0.2 m and nothing else gives s = lambda z~ =
0.12 m/s, far beyond phi, so u = -K sign(z~) with K = m^ mu eta + delta = 5 N + 5 N = 10 N
exactly."""

from __future__ import annotations

import re
import subprocess

import pytest

from support import REPO_ROOT, boardlib
from support.can_host import CMD, ID, M, PIDX, CanHost
I32_MIN, I32_MAX = -(1 << 31), (1 << 31) - 1
K_PAPER_UN = 10_000_000
STATUS_OK, STATUS_RANGE = 0, 2
PAPER_CENTRES_Q4 = (-80000, -16000, -8000, 0, 8000, 16000, 80000)


def _num(text: str) -> int:
    text = text.strip()
    if text == "2^31-1":
        return I32_MAX
    if text == "-2^31":
        return I32_MIN
    return int(float(text)) if "e" in text else int(text)


def documented_params() -> list[tuple[str, int, int, int]]:
    """(name, min, max, default) of every row of the generated parameter table for people
    (build/generated/PARAMETERS.md, linked from PROTOCOL.md): what a reader is told must be
    what the board does, edge by edge."""
    text = (REPO_ROOT / "build" / "generated" / "PARAMETERS.md").read_text()
    rows = []
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 8 or not re.match(r"^\d+$", cells[0]):
            continue
        lo, hi = (_num(x) for x in cells[5].split(".."))
        rows.append((int(cells[0]), cells[1], lo, hi, _num(cells[6].split("=")[0])))
    # grouped by group for a reader; by the index it states for the board (and its links)
    rows.sort()
    assert [r[0] for r in rows] == list(range(len(rows))), "PARAMETERS.md: indices not 0..N-1"
    return [r[1:] for r in rows]


PARAMS = documented_params()


@pytest.fixture(scope="module")
def lib():
    subprocess.run(["make", "-s", "-C", str(REPO_ROOT), "board"], check=True, stdout=subprocess.DEVNULL)
    return boardlib.load()


class Host(CanHost):
    def read(self, pname):
        return self.read_ack(pname)["value"]

    def arm(self):
        ack = self.decode(self.b.rx(ID["BOARD_CMD"], bytes([1])), "CMD_ACK")[0]
        assert ack["result"] == 0, ack

    def setpoint(self, seq, z_d=0, t_us=0):
        fr = self.send("SETPOINT_POS", z_d=z_d, z_d_dot=0, seq=seq)
        return fr + self.send("SETPOINT_ACC", z_d_ddot=0, seq=seq, time=t_us)

    def state(self, seq, depth=0):
        """The THRUST answer (lockstep) or None when the sample was dropped."""
        th = self.decode(self.send("STATE", depth=depth, velocity=0, seq=seq), "THRUST")
        return th[0] if th else None


# ---------------------------------------------------------------- the parameter table


def test_the_documented_table_has_every_parameter_of_the_dbc():
    assert sorted(n for n, *_ in PARAMS) == sorted(PIDX)
    # two ranges pinned by hand: the table above is generated from the same source as the
    # board's, so only a range written here catches an edit of the source itself
    ranges = {n: (lo, hi) for n, lo, hi, _ in PARAMS}
    assert ranges["CTL_MU"] == (65536, 655360)            # mu 1 .. 10, Q16
    assert ranges["BRD_WDG_US"] == (1000, 1_000_000)      # 1 ms .. 1 s


@pytest.mark.parametrize("name,lo,hi,default", PARAMS, ids=[p[0] for p in PARAMS])
def test_parameter_accepts_min_and_max_and_refuses_one_beyond_each(lib, name, lo, hi, default):
    h = Host(lib)
    assert h.read(name) == default
    refused = 0
    for value in (hi, lo):
        ack = h.write(name, value)
        assert (ack["status"], ack["value"]) == (STATUS_OK, value), (name, value)
        assert h.read(name) == value
        beyond = value + 1 if value == hi else value - 1
        if I32_MIN <= beyond <= I32_MAX:
            ack = h.write(name, beyond)
            assert (ack["status"], ack["value"]) == (STATUS_RANGE, value), (name, beyond)
            assert h.read(name) == value
            refused += 1
    assert h.counters()["param_rejected"] == refused


# ---------------------------------------------------------------- sequence window (8 bits)


@pytest.fixture
def armed(lib):
    h = Host(lib)
    h.arm()
    return h


@pytest.mark.parametrize("first", [0, 200])
def test_state_sequence_window_ahead_by_127_is_accepted_by_128_stale(armed, first):
    h = armed
    h.setpoint(first)
    assert h.state(first) is not None
    assert h.state((first + 128) % 256) is None            # half the range ahead: stale
    c = h.counters()
    assert (c["drop_stale_seq"], c["drop_repeated_seq"]) == (1, 0)
    reply = h.state((first + 127) % 256)                   # the last one ahead
    assert reply is not None
    # repeated: not stepped again (counted below) but its THRUST sent again, the same frame:
    # the lockstep resend of issue 9
    assert h.state((first + 127) % 256) == reply
    assert h.state((first + 127 + 128) % 256) is None      # stale again, from the new last
    assert h.state((first + 127 + 127) % 256) is not None
    c = h.counters()
    assert (c["drop_stale_seq"], c["drop_repeated_seq"]) == (2, 1)


@pytest.mark.parametrize("first", [0, 200])
def test_setpoint_sequence_window_ahead_by_127_is_accepted_by_128_stale(armed, first):
    h = armed
    h.setpoint(first)
    assert h.state(first) is not None
    before = h.counters()
    # the first half (SETPOINT_POS) 128 ahead: stale; its second half then has no pair
    h.setpoint((first + 128) % 256)
    c = h.counters()
    assert c["drop_stale_seq"] - before["drop_stale_seq"] == 2
    # 127 ahead: both halves accepted, the pair is the new setpoint
    h.setpoint((first + 127) % 256, z_d=-200_000)
    c2 = h.counters()
    assert c2["drop_stale_seq"] == c["drop_stale_seq"] and c2["drop_unpaired"] == c["drop_unpaired"]
    th = h.state((first + 127) % 256)
    assert th is not None and th["setpoint_stale"] == 0
    assert th["thrust"] == -K_PAPER_UN                    # z~ = +0.2 m against the new z_d
    # the same setpoint seq again: repeated
    h.setpoint((first + 127) % 256)
    assert h.counters()["drop_repeated_seq"] - c2["drop_repeated_seq"] == 2


# ---------------------------------------------------------------- board thrust limits


def _limited(lib, lo, hi, depth):
    h = Host(lib)
    assert h.write("BRD_THR_MAX", hi)["status"] == STATUS_OK
    assert h.write("BRD_THR_MIN", lo)["status"] == STATUS_OK
    h.arm()
    fr = h.setpoint(0)
    fr = h.send("STATE", depth=depth, velocity=0, seq=0)
    th = Host.decode(fr, "THRUST")[0]
    tb = Host.decode(fr, "TELEM_B")[0]
    return th["thrust"], th["limited"], tb["limit_events"]


@pytest.mark.parametrize("lo,hi,depth,want,limited", [
    (-1_000_000, 3_000_000, 200_000, -1_000_000, 1),      # negative command, the lower limit
    (-3_000_000, 1_000_000, 200_000, -3_000_000, 1),
    (-1_000_000, 3_000_000, -200_000, 3_000_000, 1),      # positive command, the upper limit
    (-3_000_000, 1_000_000, -200_000, 1_000_000, 1),
    (-10_000_000, 0, 200_000, -10_000_000, 0),            # exactly at the lower limit
    (-9_999_999, 0, 200_000, -9_999_999, 1),
    (0, 10_000_000, -200_000, 10_000_000, 0),             # exactly at the upper limit
    (0, 9_999_999, -200_000, 9_999_999, 1),
    (-20_000_000, -15_000_000, -200_000, -15_000_000, 1),  # both limits negative
    (15_000_000, 20_000_000, 200_000, 15_000_000, 1),     # both positive
])
def test_asymmetric_board_thrust_limits(lib, lo, hi, depth, want, limited):
    assert _limited(lib, lo, hi, depth) == (want, limited, limited)


# ---------------------------------------------------------------- memory


def test_board_init_writes_its_own_struct_and_nothing_beyond(lib):
    """board_init zeroes the whole board_t (every counter starts at 0) and not one byte more:
    the struct sits in a buffer with a guard pattern after it."""
    import ctypes

    n = lib.board_sizeof()
    buf = ctypes.create_string_buffer(b"\xa5" * (n + 64), n + 64)
    lib.board_init(buf, 0, 8)
    raw = buf.raw
    assert raw[n:n + 64] == b"\xa5" * 64
    assert raw[:n].count(0xA5) < n // 4          # the struct itself was written
    h = Host(lib)
    c = h.counters()
    assert all(v == 0 for v in c.values()), c


def test_a_new_arm_starts_the_controller_from_a_zero_estimate(lib):
    """Two steps 0.2 m deep let D^ adapt (the second step's d^ is not 0); after DISARM and a
    new ARM the first step is again the fresh board's: d^ = 0 and u = -K = -10 N exactly."""
    h = Host(lib)
    h.arm()
    for seq in (0, 1):
        fr = h.setpoint(seq, t_us=2000 * seq)
        fr = h.send("STATE", depth=200_000, velocity=0, seq=seq)
    assert Host.decode(fr, "TELEM_A")[0]["d_hat"] != 0
    assert Host.decode(h.b.rx(ID["BOARD_CMD"], bytes([2])), "CMD_ACK")[0]["mode"] == 0
    h.arm()
    h.setpoint(0)
    fr = h.send("STATE", depth=200_000, velocity=0, seq=0)
    assert Host.decode(fr, "TELEM_A")[0]["d_hat"] == 0
    th = Host.decode(fr, "THRUST")[0]
    assert (th["thrust"], th["step"]) == (-K_PAPER_UN, 1)


def test_watchdog_interval_restarts_when_the_local_clock_goes_back(lib):
    """BOARD_CLOCK_LOCAL: a clock that jumps back is a new time base; the 20 ms watchdog
    counts from the jump, not from the old (now future) sample time."""
    h = Host(lib, lockstep=False)
    h.b.tick(1_000_000)
    h.arm()
    h.setpoint(0)
    h.send("STATE", depth=0, velocity=0, seq=0)
    h.b.tick(500_000)                            # back by half a second
    h.b.tick(519_000)
    st = Host.decode(h.b.rx(ID["BOARD_CMD"], bytes([3])), "STATUS")[0]
    assert st["mode"] == 1
    h.b.tick(521_000)                            # 21 ms after the jump
    st = Host.decode(h.b.rx(ID["BOARD_CMD"], bytes([3])), "STATUS")[0]
    assert st["mode"] == 2 and st["fault_watchdog"] == 1


def test_narrow_sequence_counters_store_the_setpoint_seq_modulo_their_width(lib):
    """board_init with 4-bit counters: setpoint 17 is setpoint 1, so state sample 1 steps
    with a setpoint of the same sequence number (not flagged stale)."""
    import ctypes

    Setpoint, Sample, Output = boardlib.BoardSetpoint, boardlib.BoardSample, boardlib.BoardOutput
    b = ctypes.create_string_buffer(lib.board_sizeof())
    lib.board_init(b, 0, 4)
    detail = ctypes.c_uint8(0)
    assert lib.board_arm(b, ctypes.byref(detail)) == 0
    drop_count = 7                                           # BOARD_DROP_COUNT: accepted
    assert lib.board_on_setpoint(b, ctypes.byref(Setpoint(17, 0, 0, 0, 0))) == drop_count
    assert lib.board_on_sample(b, ctypes.byref(Sample(1, 200_000, 0))) == drop_count
    out = Output()
    lib.board_step(b, ctypes.byref(out))
    assert (out.seq, out.setpoint_stale, out.thrust_uN, out.step) == (1, False, -K_PAPER_UN, 1)


def test_receive_overflow_alone_raises_the_overflow_fault(lib):
    """board_count_drops (the HAL's bulk count): any reason adds n to its counter; only a
    non-zero RX_OVERFLOW count sets the fault."""
    h = Host(lib)
    lib.board_count_drops(h.b._board, 1, 3)        # BAD_LENGTH x3
    lib.board_count_drops(h.b._board, 6, 0)        # RX_OVERFLOW x0
    fr = h.b.rx(ID["BOARD_CMD"], bytes([3]))
    assert Host.decode(fr, "STATUS")[0]["fault_rx_overflow"] == 0
    c = h.counters()
    assert (c["drop_bad_length"], c["drop_rx_overflow"]) == (3, 0)
    lib.board_count_drops(h.b._board, 6, 2)
    lib.board_count_drops(h.b._board, 7, 5)        # not a reason: ignored
    fr = h.b.rx(ID["BOARD_CMD"], bytes([3]))
    assert Host.decode(fr, "STATUS")[0]["fault_rx_overflow"] == 1
    assert h.counters()["drop_rx_overflow"] == 2


def test_a_drop_of_no_reason_is_ignored_and_moves_no_counter(lib):
    """board_count_drop with BOARD_DROP_COUNT (one past the last reason) counts nothing: not
    the next counter in memory either."""
    h = Host(lib)
    before = h.counters()
    lib.board_count_drop(h.b._board, 7)            # BOARD_DROP_COUNT
    assert h.counters() == before
    lib.board_count_drop(h.b._board, 6)            # RX_OVERFLOW: counted
    assert h.counters()["drop_rx_overflow"] == before["drop_rx_overflow"] + 1


def test_the_watchdog_counts_from_the_first_setpoint_after_arm_not_from_the_old_clock(lib):
    """In lockstep ARM leaves the clock unset; the first setpoint sets it (a new time base) and
    the watchdog's interval starts there, even before any state sample."""
    h = Host(lib)
    h.arm()
    h.setpoint(0, t_us=5_000_000)                   # 5 s after the clock's last value (0)
    fr = h.setpoint(1, t_us=5_002_000)              # 2 ms later, still no state sample
    assert Host.decode(h.b.rx(ID["BOARD_CMD"], bytes([3])), "STATUS")[0]["mode"] == 1, fr


def test_timing_report_gives_max_mean_and_overruns(lib):
    h = Host(lib)
    fr = h.b.rx(ID["BOARD_CMD"], bytes([3]))
    t = Host.decode(fr, "TIMING")[0]
    assert (t["jitter_max"], t["jitter_mean"], t["exec_max"], t["overruns"]) == (0, 0, 0, 0)
    lib.board_record_timing(h.b._board, 30, 5, 1)
    lib.board_record_timing(h.b._board, 11, 9, 2)
    fr = h.b.rx(ID["BOARD_CMD"], bytes([3]))
    t = Host.decode(fr, "TIMING")[0]
    assert (t["jitter_max"], t["jitter_mean"], t["exec_max"], t["overruns"]) == (30, 20, 9, 3)


def test_c_unpack_of_thrust_reads_every_field_cantools_encodes(lib):
    """tb_unpack_thrust (for a receiver of the board's answer) on each flag alone and on
    edge words."""
    fields = {"thrust_uN": "thrust", "seq": "seq", "mode": "mode", "limited": "limited",
              "core_sat": "core_sat", "setpoint_stale": "setpoint_stale",
              "forced_zero": "forced_zero", "step": "step"}
    base = {"thrust": -123456789, "seq": 201, "mode": 2, "limited": 0, "core_sat": 0,
            "setpoint_stale": 0, "forced_zero": 0, "step": 65535}
    cases = [base] + [{**base, flag: 1} for flag in ("limited", "core_sat", "setpoint_stale",
                                                     "forced_zero")]
    cases.append({**base, "thrust": I32_MIN, "seq": 0, "mode": 0, "step": 0})
    cases.append({**base, "thrust": I32_MAX, "seq": 255, "mode": 1, "step": 1, "limited": 1,
                  "core_sat": 1, "setpoint_stale": 1, "forced_zero": 1})
    for v in cases:
        data = M["THRUST"].encode(v, scaling=False, strict=True)
        status, got = boardlib.unpack(lib, "THRUST", data)
        assert status == "OK"
        assert {s: int(got[c]) for c, s in fields.items()} == v
    assert boardlib.unpack(lib, "THRUST", bytes(7))[0] == "BAD_LENGTH"


@pytest.mark.parametrize("mode", [0, 1, 2])
def test_c_unpack_of_thrust_reads_no_flag_from_the_mode_bits(lib, mode):
    """Byte 5 holds the mode in bits 0-3 and the four flags in bits 4-7 (the DBC: mode at
    bits 40-43, limited 44, core_sat 45, setpoint_stale 46, forced_zero 47): each mode with no
    flag, and each flag alone beside it, reads back as exactly that. By hand: byte 5 =
    mode | flag bit, e.g. ARMED alone is 0x01 and must not read as any flag."""
    flags = {"limited": 0x10, "core_sat": 0x20, "setpoint_stale": 0x40, "forced_zero": 0x80}
    for only in (None, *flags):
        byte5 = mode | (flags[only] if only else 0)
        data = bytes([0x15, 0xCD, 0x5B, 0x07, 7, byte5, 0x34, 0x12])   # 123456789 uN, seq 7
        status, got = boardlib.unpack(lib, "THRUST", data)
        assert status == "OK"
        assert (int(got["thrust_uN"]), int(got["seq"]), int(got["mode"]), int(got["step"])) == (
            123456789, 7, mode, 0x1234)
        assert {f: int(got[f]) for f in flags} == {f: int(f == only) for f in flags}, (mode, only)


def test_c_pack_clamps_a_mode_beyond_failsafe_to_failsafe(lib):
    for name in ("CMD_ACK", "STATUS"):
        st = boardlib.MESSAGES[name][0]
        vals = {f: 0 for f, _ in st._fields_}
        for mode, want in ((0, 0), (1, 1), (2, 2), (3, 2), (200, 2)):
            vals["mode"] = mode
            data = boardlib.pack(lib, name, **vals)
            assert M[name].decode(data, scaling=False, decode_choices=False)["mode"] == want


# ---------------------------------------------------------------- what the links rely on


def test_saturation_events_add_up_one_per_saturating_step(lib):
    """CTL_THR_LIM = 1 N against u = -K = -10 N: each of three steps clamps the thrust once
    (the core's THRUST saturation), so TELEM_B's running total reads 1, 2, 3."""
    h = Host(lib)
    assert h.write("CTL_THR_LIM", 1_000_000)["status"] == STATUS_OK
    h.arm()
    totals = []
    for seq in range(3):
        h.setpoint(seq, t_us=2000 * seq)
        fr = h.send("STATE", depth=200_000, velocity=0, seq=seq)
        th = Host.decode(fr, "THRUST")[0]
        assert (th["thrust"], th["core_sat"]) == (-1_000_000, 1)
        totals.append(Host.decode(fr, "TELEM_B")[0]["sat_events"])
    assert totals == [1, 2, 3]


def test_a_parameter_name_matches_from_its_first_character_to_its_field_length(lib):
    """board_param_find compares at most max_len characters: a MAVLink param_id is a 16-byte
    field with no NUL when the name fills it, so a name exactly as long as the field matches
    its table entry; a different first character or a mere prefix does not."""
    mu = PIDX["CTL_MU"]
    assert lib.board_param_find(b"CTL_MU", 16) == mu
    assert lib.board_param_find(b"XTL_MU", 16) == -1
    assert lib.board_param_find(b"CTL_MUx", 6) == mu      # a 6-byte field holding "CTL_MU"
    assert lib.board_param_find(b"CTL_M", 16) == -1
    assert lib.board_param_find(b"CTL_MUx", 7) == -1


def test_a_new_arm_starts_a_new_sim_time_base_so_a_pause_between_runs_is_no_watchdog_trip(lib):
    """Sim clock (lockstep): board time is the setpoints' time. A run up to t = 1 s, DISARM,
    ARM, and the next run's first setpoint at t = 1.5 s: arming forgets the old time base, so
    the 0.5 s in which nothing was sent (25 times the 20 ms watchdog) is no trip. The new run
    steps ARMED, and its watchdog counts from its own first setpoint."""
    h = Host(lib)
    h.arm()
    h.setpoint(0, t_us=1_000_000)
    assert h.state(0)["mode"] == 1
    assert h.cmd(CMD["DISARM"])["result"] == 0
    h.arm()
    h.setpoint(1, t_us=1_500_000)
    th = h.state(1)
    assert (th["mode"], th["forced_zero"], th["thrust"]) == (1, 0, 0)
    assert h.counters()["watchdog_trips"] == 0
    h.setpoint(2, t_us=1_522_000)                 # 22 ms after the last state: a trip
    c = h.counters()
    assert (c["mode"], c["watchdog_trips"]) == (2, 1)


def test_clear_counters_zeroes_every_count_and_the_timing_but_not_the_step_count(lib):
    h = Host(lib)
    h.arm()
    h.setpoint(0)
    assert h.state(0)["step"] == 1
    h.b.rx(0x7FF, bytes(8))                       # unknown identifier
    h.b.rx(ID["STATE"], bytes(3))                 # bad length
    assert h.cmd(99)["result"] == 2               # unknown command: cmd_rejected
    lib.board_record_timing(h.b._board, 30, 5, 1)
    c = h.counters()
    assert (c["drop_unknown_id"], c["drop_bad_length"], c["cmd_rejected"]) == (1, 1, 1)
    ack = h.cmd(CMD["CLEAR_COUNTERS"])
    assert (ack["cmd"], ack["result"]) == (CMD["CLEAR_COUNTERS"], 0)
    c = h.counters()
    assert {k: v for k, v in c.items() if v != 0} == {"mode": 1}
    fr = h.b.rx(ID["BOARD_CMD"], bytes([CMD["STATUS_REQUEST"]]))
    t = Host.decode(fr, "TIMING")[0]
    assert (t["jitter_max"], t["jitter_mean"], t["exec_max"], t["overruns"]) == (0, 0, 0, 0)
    lib.board_record_timing(h.b._board, 12, 3, 0)  # statistics start again from nothing
    fr = h.b.rx(ID["BOARD_CMD"], bytes([CMD["STATUS_REQUEST"]]))
    t = Host.decode(fr, "TIMING")[0]
    assert (t["jitter_max"], t["jitter_mean"], t["exec_max"], t["overruns"]) == (12, 12, 3, 0)
    h.setpoint(1, t_us=2000)
    assert h.state(1)["step"] == 2


def test_board_step_writes_every_flag_of_its_output_whatever_the_struct_held(lib):
    """board_step fills the caller's board_output_t: a struct whose bytes are all 0xFF (a
    stack that held an earlier forced-zero step) reads, after a normal armed step, every flag
    false and every field the step's own."""
    import ctypes

    h = Host(lib)
    h.arm()
    h.setpoint(0)
    assert h.state(0, depth=200_000)["thrust"] == -K_PAPER_UN
    h.setpoint(1, t_us=2000)
    h.b.rx(ID["STATE"], M["STATE"].encode({"depth": 200_000, "velocity": 0, "seq": 1},
                                          scaling=False, strict=True))
    out = boardlib.BoardOutput.from_buffer_copy(b"\xff" * ctypes.sizeof(boardlib.BoardOutput))
    lib.board_step(h.b._board, ctypes.byref(out))
    assert (out.forced_zero, out.limited, out.core_sat, out.setpoint_stale) == (False,) * 4
    assert (out.mode, out.seq, out.step) == (1, 1, 3)
    assert out.publish_telemetry is True
