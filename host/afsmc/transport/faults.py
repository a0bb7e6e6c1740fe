"""The fault injector: one layer under both links (vcan and MAVLink/UDP), above their wire.

Lockstep only. The injector owns every decision: which frame or message is lost (`loss`,
Gilbert-Elliott `burst_loss`, `outage`, `bus_off`), corrupted (`corrupt`: MAVLink bytes with
flipped bits that the receiver's CRC must refuse; on CAN the controller's CRC drops the frame
and an error frame goes on the bus), delayed by whole control periods with `jitter`,
duplicated or reordered, in each direction (`to_board`, `from_board`, `both`), and when the
board process is killed and restarted (`board_reset`). Each kind and direction draws from its
own random stream, seeded from the scenario's `faults.seed`: the same seed gives the same
faults, the same board answers and the same `u_sha256`. Nothing ever waits for a timeout: the
injector knows what it delivered and predicts exactly which answers the board sends (its
sequence rules, PROTOCOL.md / MAVLINK.md: accepted -> one reply; a repeat of the last
stepped sample -> the last reply again; stale -> none; with MAVLink signing, a frame whose
timestamp is not newer than the last accepted -> refused as a replay), and reads exactly
those. A reply the board does not send is a LinkError naming the step.

What the vehicle does (protocol/FAULTS.md):
* the ESC (modelled here, between the board's THRUST and the plant) applies the newest
  command it received; without a new one it holds the last for at most `esc_hold_s`, then
  goes to neutral (0 N). The plant integrates throughout (afsmc.sim does not know faults).
* the board's clock in lockstep comes from the simulator: with faults on, every step first
  sends the simulation time (SIM_TIME / AFSMC_SIM_TIME), which no fault touches (it stands for
  the board's own oscillator), so the watchdog trips on board time even when no sample comes.
* the host's recovery, `faults.rearm`: a board seen not ARMED (FAILSAFE after the watchdog or
  bus-off, DISARMED after a reset) is re-armed once the link has been good for `after_link_s`:
  replies with no gap longer than the board's watchdog time (after a reset it is configured
  again first); "never" leaves it so.
* the control plane (configuration, ARM, status requests) is not faulted: the host's requests
  are idempotent and resent anyway; a fault there would only cost real time.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field
from typing import Any, Callable

from afsmc.controller import ControlInput, ControlOutput
from afsmc.errors import UserError
from afsmc.faultspec import FaultConfig, Window
from afsmc.firmware import convert
from afsmc import params
from afsmc.firmware.convert import RawInput
from afsmc.transport.base import (BoardLink, BoardMode, LinkError, Sample, SensorWords, StepReply,
                                  arm, configure_board)

THR_US_NEUTRAL = 1500   # the ESC's neutral pulse (firmware/thrust/thrust_map.h THR_US_NEUTRAL)

DIRS = ("to_board", "from_board")
COUNTED = ("loss", "burst_loss", "delay", "duplicate", "reorder", "corrupt", "outage", "bus_off")


def _applies(direction: str, d: str) -> bool:
    return direction == "both" or direction == d


class Channel:
    """The decisions for one direction: a random stream per kind, a Gilbert-Elliott state."""

    def __init__(self, cfg: FaultConfig, direction: str) -> None:
        self.cfg = cfg
        self.dir = direction
        seed = cfg.seed

        def rng(kind: str) -> random.Random:
            return random.Random(f"afsmc-faults:{seed}:{kind}:{direction}")

        self.r = {k: rng(k) for k in ("loss", "burst_loss", "delay", "duplicate", "reorder",
                                      "corrupt", "bits")}
        self.bad = False  # Gilbert-Elliott state
        self.count = {k: 0 for k in COUNTED}

    def _on(self, kind: str):
        v = getattr(self.cfg, kind)
        return v if v is not None and _applies(v.direction, self.dir) else None

    def part_fate(self, nbits: int) -> tuple[bool, list[int] | None]:
        """(lost, corrupted bit positions) for one frame / message of nbits bits."""
        lost = False
        b = self._on("burst_loss")
        if b is not None:
            r = self.r["burst_loss"].random()
            self.bad = (r >= b.p_exit) if self.bad else (r < b.p_enter)
            if self.bad:
                lost = True
                self.count["burst_loss"] += 1
        p = self._on("loss")
        if p is not None and self.r["loss"].random() < p.p and not lost:
            lost = True
            self.count["loss"] += 1
        c = self._on("corrupt")
        if c is not None and self.r["corrupt"].random() < c.p and not lost:
            rb = self.r["bits"]
            n = 1 + rb.randrange(2)  # 1 or 2 bit flips: CRC-16/MCRF4XX detects every one
            bits = sorted(rb.sample(range(nbits), n))
            self.count["corrupt"] += 1
            return False, bits
        return lost, None

    def unit_fate(self) -> tuple[int, bool, bool]:
        """(delay in periods, reordered, duplicated) for one unit (a step's sample, a reply)."""
        delay = 0
        d = self._on("delay")
        if d is not None:
            delay = d.periods
            if d.jitter:
                delay += self.r["delay"].randint(-d.jitter, d.jitter)
            delay = max(0, delay)
            if delay:
                self.count["delay"] += 1
        reo = False
        p = self._on("reorder")
        if p is not None and self.r["reorder"].random() < p.p:
            reo = True
            self.count["reorder"] += 1
        dup = False
        p = self._on("duplicate")
        if p is not None and self.r["duplicate"].random() < p.p:
            dup = True
            self.count["duplicate"] += 1
        return delay, reo, dup


@dataclass
class _Unit:
    due: int
    prio: int          # 1: reordered (delivered after the others due the same step)
    order: int
    payload: Any       # to_board: (sample, parts, fates); from_board: StepReply


@dataclass
class FaultStats:
    """What the host saw and did (metrics.json `faults`)."""

    replies_expected: int = 0
    replies_unexpected: int = 0
    corrupt_caught: int = 0             # corrupted replies the host's CRC refused (MAVLink)
    corrupt_undetected: int = 0         # ... that it did not (must stay 0)
    esc_hold_steps: int = 0
    esc_neutral_steps: int = 0
    esc_stale_ignored: int = 0          # replies older than the ESC's last command
    failsafe_entries: int = 0           # board seen entering FAILSAFE (replies)
    failsafe_steps: int = 0
    not_armed_steps: int = 0
    disarmed_seen: int = 0              # board seen DISARMED (after a reset)
    rearms: int = 0
    reconfigures: int = 0
    board_resets: int = 0
    probes: int = 0
    events: list[dict] = field(default_factory=list)


class FaultyLinkController:
    """The Controller of a lockstep SIL run with faults (afsmc.controller): each step goes
    through the injector to the board and back, then through the ESC model to the plant."""

    name = "fixed"

    def __init__(self, link: BoardLink, cfg: FaultConfig, control_dt_s: float,
                 values: dict[str, int], wdg_s: float,
                 restart: Callable[[], None] | None = None, reply_timeout_s: float = 5.0) -> None:
        if cfg.bus_off and not link.fault_can_bus:
            raise UserError(f"faults.bus_off: a CAN fault; the {link.name} link has no bus")
        self.link = link
        self.cfg = cfg
        self.dt = control_dt_s
        self.values = values
        self.wdg_s = wdg_s
        self.restart = restart
        self.timeout = reply_timeout_s
        self.ch = {d: Channel(cfg, d) for d in DIRS}
        self.stats = FaultStats()
        self.k = 0
        self.seq = 0
        self._order = 0
        self.to_q: list[_Unit] = []
        self.from_q: list[_Unit] = []
        self.M = link.seq_modulus
        self._resets = list(cfg.board_reset)
        # the board as the host models it (its sequence rule)
        self._last_seq: int | None = None
        self._stepped: tuple[int, Any] | None = None
        self._full: dict[int, int] = {}          # seq mod M -> full seq of the last delivered
        # the ESC
        self._cmd_seq = -1
        self._cmd_t: float | None = None
        self._cmd_word = 0
        self._cmd_esc = THR_US_NEUTRAL   # the sensor mode's ESC pulse (us) with that word
        self._tel = (0, 0, 0)
        # the host's view and recovery
        self.known_mode: BoardMode | str = BoardMode.ARMED
        self.last_mode: BoardMode | str | None = None
        self._good_since: float | None = None
        self._last_reply_t: float | None = None
        self._last_state_t: float | None = None   # board time of the last sample it accepted
        self._probe_done = False
        self._busoff_state = False
        self.late_replies = 0
        self.stale_setpoints = 0

    # ---- the board's sequence rule, as the host models it ----
    def _board_takes(self, seq_mod: int, raw) -> bool:
        """True if the board answers this (intact, delivered) sample; updates the model."""
        mask = self.M - 1
        if self._last_seq is None:
            d = 1
        else:
            d = (seq_mod - self._last_seq) & mask
        if d == 0:
            return self._stepped == (seq_mod, raw)  # a repeat of the last stepped: answered again
        if d > (mask >> 1):
            return False  # stale: dropped, no answer
        self._last_seq = seq_mod
        self._stepped = (seq_mod, raw)
        return True

    def _push(self, q: list[_Unit], due: int, prio: int, payload: Any) -> None:
        self._order += 1
        q.append(_Unit(due, prio, self._order, payload))

    def _pop_due(self, q: list[_Unit]) -> list[_Unit]:
        due = sorted((u for u in q if u.due <= self.k), key=lambda u: (u.due, u.prio, u.order))
        if due:
            keep = [u for u in q if u.due > self.k]
            q[:] = keep
        return due

    @staticmethod
    def _in(windows: tuple[Window, ...], t: float) -> Window | None:
        for w in windows:
            if w.holds(t):
                return w
        return None

    def _event(self, t: float, kind: str, **more) -> None:
        self.stats.events.append({"t_s": round(t, 6), "event": kind, **more})

    # ---- one control step ----
    def step(self, inp: ControlInput) -> ControlOutput:
        """The state mode: the state sample out, the thrust (through the ESC model) back."""
        sample = Sample(seq=self.seq, time_us=convert.round_half_away(inp.t_s * 1e6),
                        raw=convert.quantise_input(inp))
        word, _esc = self._exchange(inp.t_s, sample)
        s_q4, d_hat, kk = self._tel
        return ControlOutput(u_N=convert.thrust_N(word), s_m_s=convert.s_m_s(s_q4),
                             d_hat_N=convert.force_N(d_hat), K_N=convert.force_N(kk), u_raw=word)

    def step_sensor(self, inp) -> "object":
        """The sensor mode (afsmc.sensor_mode.SensorInput): the setpoint and the raw sensor
        words of one period out, through the same injector (on CAN a step is SETPOINT_POS,
        SETPOINT_ACC, SENSOR_BARO when a conversion ended, SENSOR_IMU, the trigger, last; on
        MAVLink one AFSMC_SENSOR_SAMPLE); the thrust word and the ESC command back (one
        reply: THRUST and its ESC), through the ESC model: the pulse held as the thrust is,
        then neutral."""
        from afsmc.sensor_mode import SensorOutput

        raw = RawInput(0, 0, convert.quantise(inp.z_d_m, convert.UM),
                       convert.quantise(inp.z_d_dot_m_s, convert.UM),
                       convert.quantise(inp.z_d_ddot_m_s2, convert.UM))
        sample = Sample(seq=self.seq, time_us=convert.round_half_away(inp.t_s * 1e6), raw=raw,
                        sensor=SensorWords(inp.d1, inp.d2, inp.acc_raw))
        word, esc = self._exchange(inp.t_s, sample)
        s_q4, d_hat, kk = self._tel
        return SensorOutput(u_N=convert.thrust_N(word), esc_us=float(esc), s_m_s=convert.s_m_s(s_q4),
                            d_hat_N=convert.force_N(d_hat), K_N=convert.force_N(kk),
                            depth_est_m=math.nan, velocity_est_m_s=math.nan, u_raw=word,
                            esc_raw=esc)

    def _exchange(self, t: float, sample: Sample) -> tuple[int, int]:
        """One step through the injector; the (thrust word, ESC pulse in us) the plant gets."""
        k = self.k
        link = self.link
        st = self.stats
        if self._resets and t >= self._resets[0] - 1e-9:
            self._resets.pop(0)
            self._board_reset(t)
        cut = self._in(self.cfg.outage, t)
        busoff = self._in(self.cfg.bus_off, t)
        if busoff is not None and not self._busoff_state:
            link.fault_bus_event("bus_off")
            self._busoff_state = True
            self._event(t, "bus_off")
        elif busoff is None and self._busoff_state:
            link.fault_bus_event("restarted")
            self._busoff_state = False
            self._event(t, "bus_restarted")
        cut = cut or busoff
        t_us = sample.time_us
        # to the board: this step's unit, decided now, delivered when due
        parts = link.fault_pack(sample)
        ch = self.ch["to_board"]
        fates = []
        for p in parts:
            if cut is not None:
                ch.count["bus_off" if busoff is not None else "outage"] += 1
                fates.append((True, None))
            else:
                fates.append(ch.part_fate(link.fault_part_bits(p)))
        delay, reo, dup = (0, False, False) if cut is not None else ch.unit_fate()
        self._push(self.to_q, k + delay + (1 if reo else 0), 1 if reo else 0, (sample, parts, fates))
        if dup:
            self._push(self.to_q, k + delay + (1 if reo else 0), 1, (sample, parts, fates))
        expected: list[int] = []
        sends: list[tuple[Any, list[int] | None]] = []
        owners: list[tuple[Sample, bool]] = []
        for u in self._pop_due(self.to_q):
            s, ps, fs = u.payload
            if cut is not None:  # in flight when the outage began: lost too
                ch.count["bus_off" if busoff is not None else "outage"] += sum(
                    not lost for lost, _ in fs)
                continue
            for i, (p, (lost, bits)) in enumerate(zip(ps, fs)):
                if lost:
                    continue
                sends.append((p, bits))
                owners.append((s, i == len(ps) - 1))
        taken = link.fault_send(sends, t_us)
        delivered_state = False
        for (s, is_state), (p, bits), ok in zip(owners, sends, taken):
            if not is_state or bits is not None or not ok:
                continue
            sm = s.seq % self.M
            if self._board_takes(sm, (s.raw, s.sensor)):
                expected.append(sm)
                self._full[sm] = s.seq
                delivered_state = True
        if delivered_state:
            self._last_state_t = t
            self._probe_done = False
        # from the board: exactly the replies it sends
        fr = self.ch["from_board"]
        st.replies_expected += len(expected)
        while expected:
            got = link.fault_recv(self.timeout)
            if got is None:
                raise LinkError(f"{link.name}: faults: no reply to sample seq "
                                f"{sorted(expected)} at t = {t:.3f} s within {self.timeout:g} s "
                                f"(the injector's model of the board expected one)")
            reply, raw = got
            if sample.sensor is not None and reply.esc_us is None:
                raise LinkError(f"{link.name}: faults: the board answered sample seq {reply.seq} "
                                f"at t = {t:.3f} s without an ESC command: is "
                                f"{params.by_host_role('board_mode').name} = 1 (sensor mode)?")
            if reply.seq not in expected:
                st.replies_unexpected += 1
                continue
            expected.remove(reply.seq)
            if cut is not None:
                fr.count["bus_off" if busoff is not None else "outage"] += 1
                continue
            lost, bits = fr.part_fate(link.fault_part_bits(raw))
            if lost:
                continue
            if bits is not None:
                if link.fault_corrupt_reply(raw, bits):
                    st.corrupt_caught += 1
                    continue
                st.corrupt_undetected += 1
            delay, reo, dup = fr.unit_fate()
            self._push(self.from_q, k + delay + (1 if reo else 0), 1 if reo else 0, reply)
            if dup:
                self._push(self.from_q, k + delay + (1 if reo else 0), 1, reply)
        # the ESC
        applied = False
        for u in self._pop_due(self.from_q):
            r: StepReply = u.payload
            if cut is not None:  # in flight when the outage began: lost too
                fr.count["bus_off" if busoff is not None else "outage"] += 1
                continue
            full = self._full.get(r.seq, -1)
            if full <= self._cmd_seq:
                st.esc_stale_ignored += 1
                continue
            self._cmd_seq = full
            self._cmd_t = t
            self._cmd_word = int(r.thrust_uN)
            self._cmd_esc = THR_US_NEUTRAL if r.esc_us is None else int(r.esc_us)
            applied = True
            self.last_mode = r.mode
            self._seen_mode(t, r.mode)
            if r.setpoint_stale:
                self.stale_setpoints += 1
            if r.s_q4 is not None:
                self._tel = (r.s_q4, r.d_hat_uN or 0, r.k_uN or 0)
        if applied:
            word, esc = self._cmd_word, self._cmd_esc
        elif self._cmd_t is not None and t - self._cmd_t < self.cfg.esc_hold_s - 1e-9:
            # non-neutral until exactly esc_hold_s after the last command (whole periods)
            word, esc = self._cmd_word, self._cmd_esc
            st.esc_hold_steps += 1
        else:
            word, esc = 0, THR_US_NEUTRAL
            st.esc_neutral_steps += 1
        # the bench's probe of the watchdog (not the host's policy: status requests are
        # not faulted): once no sample has reached the board for about its watchdog time
        if (not delivered_state and not self._probe_done and self.known_mode == BoardMode.ARMED
                and self._last_state_t is not None and t - self._last_state_t >= self.wdg_s - 0.5 * self.dt):
            self._probe(t)
        if self.known_mode == BoardMode.FAILSAFE:
            st.failsafe_steps += 1
        if self.known_mode != BoardMode.ARMED:
            st.not_armed_steps += 1
            self._recover(t, applied)
        self.k += 1
        self.seq += 1
        return word, esc

    def _seen_mode(self, t: float, mode) -> None:
        if mode == self.known_mode:
            return
        if mode == BoardMode.FAILSAFE:
            self.stats.failsafe_entries += 1
            self._event(t, "failsafe_seen")
        elif mode == BoardMode.DISARMED:
            self.stats.disarmed_seen += 1
            self._event(t, "disarmed_seen")
        self.known_mode = mode
        self._good_since = None

    def _probe(self, t: float) -> None:
        self._probe_done = False
        self.stats.probes += 1
        rep = self.link.report(1.0)
        if rep.mode == BoardMode.FAILSAFE:
            self._probe_done = True
            after = rep.board_time_s - self._last_state_t
            self._event(t, "failsafe_probe", board_time_s=round(rep.board_time_s, 6),
                        last_sample_s=round(self._last_state_t, 6),
                        after_last_sample_s=round(after, 6),
                        watchdog_trips=int(rep.counters.get("watchdog_trips", 0)))

    def _recover(self, t: float, good: bool) -> None:
        """The link is good while no gap between replies exceeds the board's watchdog time
        (what the board itself tolerates); re-arm once it has been good for after_link_s."""
        after = self.cfg.rearm_after_s
        if after is None:
            return
        if good:
            if self._good_since is None:
                self._good_since = t
            self._last_reply_t = t
        elif self._last_reply_t is None or t - self._last_reply_t > self.wdg_s + 1e-9:
            self._good_since = None
        if self._good_since is None or t - self._good_since < after - 1e-9:
            return
        mode = self.known_mode
        if mode == BoardMode.DISARMED:
            configure_board(self.link, self.values)
            self.stats.reconfigures += 1
        arm(self.link)
        self.stats.rearms += 1
        self._event(t, "rearmed", was=str(mode))
        self._last_seq = None      # ARM resets the board's sequence trackers
        self._stepped = None
        self.known_mode = BoardMode.ARMED
        self._good_since = None

    def _board_reset(self, t: float) -> None:
        if self.restart is None:
            raise UserError("faults.board_reset: this run cannot restart the board")
        self.restart()
        self.stats.board_resets += 1
        self._event(t, "board_reset")
        self._last_seq = None
        self._stepped = None
        self.link.fault_board_restarted()

    def close(self) -> None:
        pass

    # ---- the report ----
    def injected(self) -> dict[str, dict[str, int]]:
        out: dict[str, dict[str, int]] = {}
        for kind in COUNTED:
            row = {d: self.ch[d].count[kind] for d in DIRS}
            if any(row.values()) or getattr(self.cfg, kind):
                out[kind] = row
        if self.cfg.board_reset:
            out["board_reset"] = {"both": self.stats.board_resets}
        return out
