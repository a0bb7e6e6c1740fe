"""Processor in the loop (issue 13): the board's Cortex-M image itself, under QEMU, closes the
loop over its UART. Each target gives the in-process fixed-point run's thrust words bit for
bit; the image reports what it measured on itself (instructions per step, stack high-water
mark, UART bytes); bad bytes on the UART are dropped and counted and change no thrust word.
Short cases (0.4-1 s of simulated time): QEMU's UART costs about 0.06-0.1 ms of wall time per
received byte here, so a step takes several milliseconds of wall time."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from afsmc import qemu
from afsmc.commands.pil import run_pil
from afsmc.commands.sil import _reference_sha
from afsmc.scenario import load_scenario
from afsmc.transport.mavlink_tcp import MavlinkTcpLink, frame_length

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def images():
    if shutil.which("arm-none-eabi-gcc") is None or shutil.which("qemu-system-arm") is None:
        pytest.skip("arm-none-eabi-gcc or qemu-system-arm missing (scripts/install-system-deps.sh)")
    subprocess.run(["make", "-s", "pil"], cwd=ROOT, check=True)
    return True


def _case(duration_s: float):
    return load_scenario("paper-known", [], duration_s)


@pytest.mark.parametrize("target", ["cortex-m4", "cortex-m3", "cortex-m0plus"])
def test_pil_lockstep_gives_the_in_process_fixed_point_thrust_words(images, target, tmp_path):
    sc = _case(0.6 if target != "cortex-m4" else 1.0)
    m = run_pil(sc, qemu.target(target), tmp_path, figures=False)["metrics"]
    assert m["transport"] == "pil-uart" and m["target"] == target
    assert m["u_sha256"] == _reference_sha(sc, progress=False)
    assert m["qemu"]["exit_status"] in (0, -15)  # stopped by SIGTERM, not by a fault (3)
    on_disk = json.loads((tmp_path / "metrics.json").read_text())
    assert on_disk["u_sha256"] == m["u_sha256"] and "target_metrics" in on_disk
    assert (tmp_path / "link.tlog").stat().st_size > 0
    assert (tmp_path / "qemu.stderr").exists()


def test_target_metrics_count_instructions_stack_and_uart_bytes_per_step(images, tmp_path):
    sc = _case(0.4)
    m = run_pil(sc, qemu.target("cortex-m4"), tmp_path, figures=False)["metrics"]
    tm = m["target_metrics"]
    steps = m["board"]["counters"]["steps"]
    assert steps == 200
    assert tm["instructions_per_tick"] == 40  # 25 MHz SysTick, 1 ns per instruction
    assert tm["step_instructions"]["count"] == steps
    assert tm["core_instructions"]["count"] == steps
    # the core alone: what make bench-mcu counts on M4 (-O2, about 300-400 per step)
    assert 200 < tm["core_instructions"]["mean"] < 500
    # a whole step (parse, CRC, board layer, core, pack, transmit) costs far more
    assert tm["step_instructions"]["mean"] > 5 * tm["core_instructions"]["mean"]
    assert tm["step_instructions"]["max"] >= tm["step_instructions"]["mean"] >= tm["step_instructions"]["min"]
    # no reading goes back or jumps by a SysTick period (1 ms = 1e6 instructions here)
    assert tm["core_instructions"]["max"] < 1000 and tm["step_instructions"]["max"] < 100_000
    assert 0 < tm["timer_overhead_instructions"] < 40
    assert tm["timer_backsteps_at_reset"] == 0  # monotonic across SysTick reloads
    assert sum(b[2] for b in tm["step_instructions_histogram"]["bins"]) == steps
    assert 256 < tm["stack_hwm_bytes"] < tm["stack_size_bytes"]
    # at least one AFSMC_STATE_SAMPLE in and one AFSMC_THRUST out per step
    assert tm["uart_bytes_per_step"]["rx"] >= 12 + 30
    assert tm["uart_bytes_per_step"]["tx"] >= 12 + 30
    assert tm["uart_rx_overruns"] == 0 and tm["uart_ring_drops"] == 0


def test_bad_uart_bytes_are_dropped_and_counted_and_change_no_thrust_word(images, tmp_path):
    from afsmc.transport import mavlink_dialect as md

    d = md.load()
    mav = d.MAVLink(None, srcSystem=255, srcComponent=190)
    heartbeat = d.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav)
    corrupt = bytearray(heartbeat)
    corrupt[-1] ^= 0xFF  # a whole frame with a bad CRC
    garbage = bytes(range(0x20, 0x60))  # 64 bytes, no start byte among them
    truncated = heartbeat[:15]  # cut: its length runs into the first sample's frame
    sc = _case(0.4)
    m = run_pil(sc, qemu.target("cortex-m4"), tmp_path, figures=False,
                bad_bytes=garbage + bytes(corrupt) + truncated)["metrics"]
    assert m["u_sha256"] == _reference_sha(sc, progress=False)
    c = m["board"]["counters"]
    assert c["link_rx_garbage"] >= len(garbage)
    assert c["link_rx_bad_crc"] >= 2            # the corrupt frame, the truncated one
    assert m["target_metrics"]["stream_resyncs"] >= 2
    assert c["steps"] == 200
    # the sample after the truncated frame was found in the stream, not resent after a silence
    assert m["board"]["samples_sent"] == 200


def test_every_byte_value_reaches_the_uart_the_mux_escape_sequences_too(images, tmp_path):
    """QEMU's chardev mux sits between the socket and the UART (afsmc.qemu.UART_CHARDEV) with
    its escape character out of the byte range (-echr 256): Ctrl-A followed by x (which would
    quit QEMU), c (switch the focus away from the UART), h (help text into the stream), t, b are
    data like any other bytes, dropped and counted by the link; QEMU runs on and no thrust word
    changes. Every other byte value too (all but the MAVLink start bytes)."""
    escapes = b"".join(b"\x01" + bytes([c]) for c in b"xchtb?s\x01")
    values = bytes(b for b in range(256) if b not in (0xFD, 0xFE))
    sc = _case(0.4)
    m = run_pil(sc, qemu.target("cortex-m4"), tmp_path, figures=False,
                bad_bytes=escapes + values)["metrics"]
    assert "-echr" in m["qemu"]["argv"] and "mux=on" in " ".join(m["qemu"]["argv"])
    assert m["u_sha256"] == _reference_sha(sc, progress=False)
    assert m["qemu"]["exit_status"] in (0, -15)  # not quit by Ctrl-A x
    assert m["board"]["counters"]["link_rx_garbage"] >= len(escapes) + len(values)
    assert m["board"]["counters"]["steps"] == 200
    assert m["board"]["samples_sent"] == 200
    assert m["target_metrics"]["uart_rx_bytes"] >= len(escapes) + len(values) + 200 * 46


def test_a_qemu_that_exits_before_serving_the_uart_is_named_with_its_message(images, tmp_path,
                                                                            monkeypatch):
    from afsmc.errors import UserError

    fake = tmp_path / "qemu-system-arm"
    fake.write_text("#!/bin/sh\necho 'qemu-system-arm: no such machine' >&2\nexit 1\n")
    fake.chmod(0o755)
    monkeypatch.setattr(qemu, "qemu_binary", lambda: str(fake))
    with pytest.raises(UserError, match=r"exited \(1\) before serving the UART.*no such machine"):
        qemu.QemuBoard(qemu.target("cortex-m4"), tmp_path / "out")


def test_host_cuts_the_uart_stream_into_frames_and_skips_garbage():
    from afsmc.transport import mavlink_dialect as md

    d = md.load()
    mav = d.MAVLink(None, srcSystem=1, srcComponent=1)
    a = d.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav)
    b = d.MAVLink_param_request_list_message(1, 1).pack(mav)
    link = MavlinkTcpLink("tcp:127.0.0.1:5760")
    link._rx += b"\x01\x02" + a + b[:5]
    assert link._cut_frame() == a
    assert link._cut_frame() is None  # b's header is incomplete
    link._rx += b[5:]
    assert link._cut_frame() == b
    assert link.stream_garbage_bytes == 2
    assert frame_length(a) == len(a)


def test_pil_refuses_an_unknown_target_and_a_bad_endpoint_by_name():
    r = subprocess.run([sys.executable, "-m", "afsmc.cli", "pil", "paper-known", "--target",
                        "cortex-m7"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and "cortex-m7" in r.stderr
    from afsmc.transport.base import LinkError

    with pytest.raises(LinkError, match="tcp:HOST:PORT"):
        MavlinkTcpLink("tcp:127.0.0.1:notaport")


def test_pil_without_the_image_says_which_make_target_builds_it(tmp_path):
    r = subprocess.run([sys.executable, "-m", "afsmc.cli", "--build", str(tmp_path), "pil",
                        "paper-known", "--target", "cortex-m3", "--no-reference",
                        "--out", str(tmp_path / "out")], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2
    assert "cortex-m3/pil_board.elf not found" in r.stderr and "make pil" in r.stderr


def test_pil_realtime_board_steps_on_its_own_systick_and_reports_its_lateness(images, tmp_path):
    """--realtime: QEMU without icount; the image's SysTick loop steps the latest sample every
    period whether or not a new one came (emulation timing: only the mechanism is checked)."""
    sc = _case(1.0)
    m = run_pil(sc, qemu.target("cortex-m0plus"), tmp_path, figures=False, realtime=True)["metrics"]
    assert m["sil_mode"] == "realtime"
    assert "-icount" not in m["qemu"]["argv"]
    steps = m["board"]["counters"]["steps"]
    assert steps > 50                       # stepped by its timer (500 per second of it)
    assert m["board"]["timing"]["jitter_max_s"] > 0
    assert m["target_metrics"]["core_time_us"]["count"] == steps
    assert "step_instructions" not in m["target_metrics"]


def test_a_fault_in_the_image_is_reported_with_its_pc_and_stops_qemu_with_status_3(images, tmp_path):
    """The PIL images' fault handler (firmware/hal/cortexm/startup.c), in a small image whose
    main reads from an address with no memory behind it."""
    main = tmp_path / "fault_main.c"
    main.write_text(
        "#include <stdint.h>\n"
        "void SysTick_Handler(void);\nvoid SysTick_Handler(void) {}\n"
        "int main(void);\n"
        "int main(void) { return (int)*(volatile uint32_t *)0xF0000000u; }\n")
    elf = tmp_path / "fault.elf"
    cm = ROOT / "firmware" / "hal" / "cortexm"
    subprocess.run(["arm-none-eabi-gcc", "-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=soft",
                    "-std=c99", "-Os", "-ffreestanding", "-nostdlib", "-nostartfiles",
                    "-Wall", "-Wextra", "-Werror", f"-I{cm}", f"-I{ROOT / 'firmware' / 'mcu'}",
                    f"-L{ROOT / 'firmware' / 'mcu'}", "-T", "mem_mps2.ld",
                    str(cm / "startup.c"), str(cm / "stack.c"),
                    str(ROOT / "firmware" / "mcu" / "semihost.c"), str(main), "-o", str(elf)],
                   check=True)
    r = subprocess.run(["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-monitor", "none",
                        "-serial", "none", "-semihosting-config", "enable=on,target=native",
                        "-kernel", str(elf)], capture_output=True, text=True, timeout=60)
    out = r.stdout + r.stderr
    assert r.returncode == qemu.EXIT_FAULT, out
    line = next(x for x in out.splitlines() if x.startswith("pil: fault"))
    assert "exception 0x00000003" in line or "exception 0x00000005" in line  # HardFault/BusFault
    pc = int(line.split(" pc ")[1].split()[0], 16)
    nm = subprocess.run(["arm-none-eabi-nm", str(elf)], capture_output=True, text=True).stdout
    main_addr = next(int(x.split()[0], 16) for x in nm.splitlines() if x.endswith(" main"))
    assert main_addr <= pc < main_addr + 32  # the faulting load in main


def test_qemu_is_stopped_when_the_run_fails_midway(images, tmp_path, monkeypatch):
    from afsmc.commands import pil as pil_cmd
    from afsmc.transport.base import LinkError

    started = []

    class Recorded(qemu.QemuBoard):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            started.append(self)

    def refuse(link, values, *a, **k):
        raise LinkError("refused by the test")

    monkeypatch.setattr(qemu, "QemuBoard", Recorded)
    monkeypatch.setattr(pil_cmd, "configure_and_arm", refuse)
    with pytest.raises(LinkError, match="refused by the test"):
        run_pil(_case(0.1), qemu.target("cortex-m4"), tmp_path, figures=False)
    assert len(started) == 1
    assert started[0].proc.poll() is not None          # QEMU is gone
    assert (tmp_path / "qemu.stderr").read_text()       # and its output is kept


def test_uart_receive_ring_drops_and_counts_what_finds_it_full_and_keeps_order(tmp_path):
    """firmware/hal/cortexm/rx_ring.c on the host: a receive burst larger than the ring (an
    interrupt outrunning the main loop; QEMU's UARTs back-pressure and never do) keeps the
    first RX_RING_BYTES bytes in order and counts every other one as dropped."""
    if shutil.which("cc") is None:
        pytest.skip("no host C compiler")
    harness = tmp_path / "ring_main.c"
    harness.write_text(r'''
#include <stdio.h>
#include "rx_ring.h"
static rx_ring_t r;
int main(void) {
    unsigned i, bad = 0; uint8_t out[1024]; size_t n;
    for (i = 0; i < RX_RING_BYTES + 88u; i++) rx_ring_put(&r, (uint8_t)i);
    n = rx_ring_take(&r, out, sizeof out);
    for (i = 0; i < n; i++) bad += out[i] != (uint8_t)i;
    rx_ring_put(&r, 7u);  /* room again after the take */
    printf("%u %u %u %u %u\n", (unsigned)n, (unsigned)r.drops, (unsigned)r.bytes, bad,
           (unsigned)rx_ring_used(&r));
    return 0;
}
''')
    exe = tmp_path / "ring"
    cm = ROOT / "firmware" / "hal" / "cortexm"
    subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Wconversion", "-Werror", f"-I{cm}",
                    str(cm / "rx_ring.c"), str(harness), "-o", str(exe)], check=True)
    n, drops, seen, bad, used = map(int, subprocess.run([str(exe)], capture_output=True,
                                                        text=True, check=True).stdout.split())
    assert (n, drops, seen, bad, used) == (512, 88, 600 + 1, 0, 1)


def test_stream_framer_finds_the_frame_after_a_truncated_one_and_passes_garbage_on(tmp_path):
    """firmware/mavlink/mav_stream.c on the host: garbage is handed to the link as one run; a
    truncated frame whose length runs into the next frame is refused by the link (here: the
    harness refuses any candidate that is not one of the frames it sent) and the framer finds
    the next frame inside the refused bytes; a frame split over two feeds is whole; MAVLink 1
    frames are cut by their own header."""
    if shutil.which("cc") is None:
        pytest.skip("no host C compiler")
    harness = tmp_path / "stream_main.c"
    harness.write_text(r'''
#include <stdio.h>
#include <string.h>
#include "mav_stream.h"
/* A: v2, payload 3; B: v2 header saying payload 9, cut after 6 bytes; C: v2, payload 2;
   D: v1, payload 2 */
static const uint8_t A[] = {0xFD,3,0,0,1,1,1,0,0,0, 7,8,9, 0x11,0x22};
static const uint8_t B[] = {0xFD,9,0,0,2,1,1,0,0,0};
static const uint8_t C[] = {0xFD,2,0,0,3,1,1,0,0,0, 5,6, 0x33,0x44};
static const uint8_t D[] = {0xFE,2,4,1,1,0, 1,2, 0x55,0x66};
static int known(const uint8_t *b, size_t n, const uint8_t *f, size_t fn)
{ return n == fn && memcmp(b, f, n) == 0; }
static int deliver(void *ctx, const uint8_t *b, size_t n)
{
    (void)ctx;
    if (b[0] != 0xFD && b[0] != 0xFE) { printf("garbage %u\n", (unsigned)n); return 0; }
    if (known(b, n, A, sizeof A)) { printf("A\n"); return 1; }
    if (known(b, n, C, sizeof C)) { printf("C\n"); return 1; }
    if (known(b, n, D, sizeof D)) { printf("D\n"); return 1; }
    printf("refused %u\n", (unsigned)n);
    return 0;
}
static _Bool cb(void *ctx, const uint8_t *b, size_t n) { return deliver(ctx, b, n) != 0; }
int main(void)
{
    static mav_stream_t s;
    static const uint8_t junk[] = {'a', 'b', 'c'};
    mav_stream_init(&s);
    mav_stream_feed(&s, junk, sizeof junk, cb, NULL);
    mav_stream_feed(&s, A, 5, cb, NULL);              /* A split over two feeds */
    mav_stream_feed(&s, A + 5, sizeof A - 5, cb, NULL);
    mav_stream_feed(&s, B, 6, cb, NULL);              /* B truncated */
    mav_stream_feed(&s, C, sizeof C, cb, NULL);
    mav_stream_feed(&s, D, sizeof D, cb, NULL);
    printf("frames %u resyncs %u\n", (unsigned)s.frames, (unsigned)s.resyncs);
    return 0;
}
''')
    exe = tmp_path / "stream"
    subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Wconversion", "-Werror",
                    f"-I{ROOT / 'firmware' / 'mavlink'}", str(ROOT / "firmware" / "mavlink" / "mav_stream.c"),
                    str(harness), "-o", str(exe)], check=True)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split("\n")
    # B's header asks for 21 bytes: its 6 and C's first 15 (all of C, and D's first one), the
    # link refuses them; C is found inside at its start byte, and D after it
    assert out[:5] == ["garbage 3", "A", "refused 21", "C", "D"], out
    assert out[5] == "frames 4 resyncs 1"  # candidates A, B+C, C, D; garbage is no frame


@pytest.mark.parametrize("target", ["cortex-m4", "cortex-m0plus"])
def test_pil_over_slcan_gives_the_in_process_thrust_words_with_the_can_link_code(images, target,
                                                                                 tmp_path):
    """--link slcan: the DBC's frames as SLCAN lines on the same UART, the board's CAN adapter
    on the image, python-can's slcan interface and the vcan link's code on the host."""
    from afsmc.commands.pil import run_pil_slcan

    sc = _case(0.4)
    m = run_pil_slcan(sc, qemu.target(target), tmp_path, figures=False)["metrics"]
    assert m["transport"] == "pil-slcan" and m["target"] == target
    assert m["u_sha256"] == _reference_sha(sc, progress=False)
    assert (tmp_path / "bus.log").stat().st_size > 0


def test_slcan_lines_commands_frames_and_refusals(tmp_path):
    """firmware/hal/cortexm/slcan.c on the host: commands answered '\\r', frames parsed only
    while open and acknowledged 'z\\r', malformed and unknown lines refused with '\\a' and
    counted, an overlong line refused whole; a board frame formatted as Lawicel writes it."""
    if shutil.which("cc") is None:
        pytest.skip("no host C compiler")
    harness = tmp_path / "slcan_main.c"
    harness.write_text(r'''
#include <stdio.h>
#include <string.h>
#include "slcan.h"
static void on_frame(void *ctx, const board_can_frame_t *f)
{
    unsigned i;
    (void)ctx;
    printf("[frame %03X %u", (unsigned)f->id, (unsigned)f->len);
    for (i = 0; i < f->len; i++) printf(" %02X", f->data[i]);
    printf("]");
}
static void wr(void *ctx, const uint8_t *b, size_t n)
{
    size_t i;
    (void)ctx;
    for (i = 0; i < n; i++) printf(b[i] == '\r' ? "<CR>" : b[i] == '\a' ? "<BEL>" : "%c", b[i]);
}
int main(void)
{
    static slcan_t s;
    static const char in[] = "t1232AABB\rS6\rO\rt1232AABB\rt12\rq\rt12390\r"
                             "t1238000102030405060708090A0B\rV\r";
    board_can_frame_t f = {0x321u, 3u, false, false, false, {1, 2, 0xFE, 0, 0, 0, 0, 0}};
    char line[SLCAN_LINE_MAX];
    size_t n;
    slcan_init(&s, on_frame, wr, NULL);
    slcan_feed(&s, (const uint8_t *)in, sizeof in - 1u);
    n = slcan_format(&f, line);
    printf("\n%.*s|%u %u\n", (int)(n - 1u), line, (unsigned)s.frames, (unsigned)s.bad_lines);
    return 0;
}
''')
    exe = tmp_path / "slcan"
    fw = ROOT / "firmware"
    subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Wconversion", "-Werror",
                    f"-I{fw / 'hal' / 'cortexm'}", f"-I{fw / 'board'}", f"-I{fw / 'include'}",
                    f"-I{fw / 'sensor'}", f"-I{fw / 'estimator'}", f"-I{fw / 'thrust'}",
                    f"-I{ROOT / 'build' / 'generated'}", str(fw / "hal" / "cortexm" / "slcan.c"),
                    str(harness), "-o", str(exe)], check=True)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    replies, summary = out.split("\n")[:2]
    assert replies == ("<BEL>"                         # a frame before O: refused
                       "<CR>" "<CR>"                   # S6, O
                       "z<CR>[frame 123 2 AA BB]"      # acknowledged, handed over
                       "<BEL>" "<BEL>" "<BEL>"         # t12 (short), q (unknown), t12390 (9 > 8)
                       "<BEL>"                         # overlong
                       "V1013<CR>")
    assert summary == "t32130102FE|1 5"
