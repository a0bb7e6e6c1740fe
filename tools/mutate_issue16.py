"""The 15 mutants that survived the suite when issue 16 was filed, applied one at a time to a
copy of the repository (build/mutate/issue16-tree): each must now be killed, and the test
that kills it is printed (it should be named for the behaviour it protects).

    python tools/mutate_issue16.py
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import mutate_c  # noqa: E402

TREE = mutate_c.WORK / "issue16-tree"
PY = [a for a in mutate_c.PYTEST if a != "-x"]   # every failing test, not only the first
CORE = [PY + ["tests/test_core_exact.py", "tests/test_golden_outputs.py"]]
BOARD = [PY + ["tests/test_board_edges.py"]]
MAV = [PY + ["tests/test_mavlink_inproc.py"]]
HOST = [PY + ["tests/test_host_exact.py"]]

# (what it means, module to build, file, text, mutated text, tests)
MUTANTS = [
    ("sub_sat32: the negative clamp gives INT32_MAX - 1", "core", "firmware/core/afsmc.c",
     "r = ((uint32_t)a >> 31) + 0x7fffffffu;", "r = 0x7fffffffu - ((uint32_t)a >> 31);", CORE),
    ("thrust word truncated instead of rounded", "core", "firmware/core/afsmc.c",
     "u = fx_shr_lo32(u30 + ((int64_t)1 << 29), 30u);", "u = fx_shr_lo32(u30, 30u);", CORE),
    ("thrust-limit clamp >= becomes >", "core", "firmware/core/afsmc.c",
     "if (u30 >= cfg->thrust_hi_f30) {", "if (u30 > cfg->thrust_hi_f30) {", CORE),
    ("a_r saturation counted as drag", "core", "firmware/core/afsmc.c",
     "BIT(AFSMC_SAT_AR));", "BIT(AFSMC_SAT_DRAG));", CORE),
    ("board lower thrust clamp uses -THR_MAX", "board", "firmware/board/board.c",
     "} else if (u < b->param[BOARD_P_THR_MIN]) {\n        u = b->param[BOARD_P_THR_MIN];",
     "} else if (u < -b->param[BOARD_P_THR_MAX]) {\n        u = -b->param[BOARD_P_THR_MAX];", BOARD),
    # the table is generated from protocol/parameters.toml since issue 10: mutated there, the
    # board, the DBC and the documented table all change together, so only a test that
    # knows the range by itself can see it
    ("the mu parameter's max 655360 becomes 655359", "board", "protocol/parameters.toml",
     "min = 65536\nmax = 655360\n", "min = 65536\nmax = 655359\n", BOARD),
    ("the watchdog parameter's max 1 s becomes 0.1 s", "board", "protocol/parameters.toml",
     "min = 1000\nmax = 1000000\n", "min = 1000\nmax = 100000\n", BOARD),
    ("sequence window d > mask/2 becomes >= (board.c, state and setpoint)", "board",
     "firmware/board/board.c", "if (d > (b->seq_mask >> 1)) {", "if (d >= (b->seq_mask >> 1)) {",
     BOARD),
    ("sequence window d > mask/2 becomes >= (board_can.c, setpoint first half)", "board",
     "firmware/board/board_can.c", "if (d > (b->seq_mask >> 1)) {",
     "if (d >= (b->seq_mask >> 1)) {", BOARD),
    ("an old-timestamp frame counted as a bad signature, not a replay", "mavlink",
     "firmware/mavlink/mav_link.c",
     "} else if (li->signing.last_status == MAVLINK_SIGNING_STATUS_REPLAY ||\n"
     "                       li->signing.last_status == MAVLINK_SIGNING_STATUS_OLD_TIMESTAMP) {",
     "} else if (li->signing.last_status == MAVLINK_SIGNING_STATUS_REPLAY) {", MAV),
    ("the signing clock never moves forward", "mavlink", "firmware/mavlink/mav_link.c",
     "li->signing.timestamp = timestamp_10us;\n    }\n}",
     "(void)li;\n    }\n}", MAV),
    ("recorded d(t) sampled one plant step late", None, "host/afsmc/sim.py",
     "out.d_hat_N, disturbance(t), out.K_N,", "out.d_hat_N, disturbance(t + h), out.K_N,", HOST),
    ("TV(u) without abs", None, "host/afsmc/metrics.py",
     "du = np.abs(np.diff(trace.u))", "du = np.diff(trace.u)", HOST),
    ("Remark-1 region 2 phi becomes phi", None, "host/afsmc/metrics.py",
     "(np.abs(trace.error_dot) <= 2.0 * c.phi)", "(np.abs(trace.error_dot) <= c.phi)", HOST),
    ("scenario: equal centres accepted", None, "host/afsmc/scenario.py",
     "if any(b <= a for a, b in zip(centers, centers[1:])):",
     "if any(b < a for a, b in zip(centers, centers[1:])):", HOST),
    ("scenario: the duration bound x10", None, "host/afsmc/scenario.py",
     "MAX_DURATION_S = 1.0e5", "MAX_DURATION_S = 1.0e6", HOST),
]


def main() -> int:
    mutate_c.prepare_tree(TREE)
    results = []
    for what, module, rel, old, new, tests in MUTANTS:
        path = TREE / rel
        original = path.read_text()
        assert original.count(old) == 1, (rel, old)
        path.write_text(original.replace(old, new))
        try:
            env = mutate_c.env_for(module or "core", TREE)
            if module is not None:
                ok, out = mutate_c.build(module, env, TREE)
                assert ok, out
            p = subprocess.run(tests[0], cwd=TREE, env=env, capture_output=True, text=True,
                               timeout=600)
        finally:
            path.write_text(original)
        failed = sorted({re.sub(r"\[.*", "", f) for f in
                         re.findall(r"^(?:FAILED|ERROR) (\S+)", p.stdout, flags=re.M)})
        status = "killed" if p.returncode != 0 else "survived"
        results.append({"mutant": what, "file": rel, "status": status, "killed_by": failed})
        print(f"{status:9s} {what}:", file=sys.stderr, flush=True)
        for f in failed:
            print(f"            {f}", file=sys.stderr, flush=True)
    print(json.dumps(results, indent=1))
    return 0 if all(r["status"] == "killed" for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
