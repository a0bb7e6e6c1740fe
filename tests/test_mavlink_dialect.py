"""The project's MAVLink dialect: its own message IDs collide with nothing pymavlink ships,
the C headers and the host module are generated from the same XML (nothing committed)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

from afsmc.transport import mavlink_dialect as md

ROOT = Path(__file__).resolve().parents[1]
DIALECT_XML = ROOT / "protocol" / "afsmc_board.xml"


def _ids(xml: Path) -> set[int]:
    return {int(m) for m in re.findall(r'<message id="(\d+)"', xml.read_text())}


def test_dialect_ids_collide_with_no_xml_that_pymavlink_ships():
    own = _ids(DIALECT_XML)   # the XML is the one list of the dialect's messages
    assert {54100, 54101, 54102, 54103, 54104} <= own
    shipped = sorted(md.shipped_xml_dir().glob("*.xml"))
    names = {p.name for p in shipped}
    assert {"common.xml", "ardupilotmega.xml"} <= names
    for xml in shipped:
        assert not own & _ids(xml), f"{xml.name} uses {sorted(own & _ids(xml))}"


def test_dialect_includes_common_and_the_host_module_knows_common_and_own_messages():
    assert "<include>common.xml</include>" in DIALECT_XML.read_text()
    mod = md.load()
    assert mod.MAVLINK_MSG_ID_HEARTBEAT == 0
    assert mod.MAVLINK_MSG_ID_PARAM_SET == 23
    assert mod.MAVLINK_MSG_ID_AFSMC_STATE_SAMPLE == 54100
    assert mod.MAVLINK_MSG_ID_AFSMC_THRUST == 54101
    assert mod.MAVLINK_MSG_ID_AFSMC_LINK_STATUS == 54102


def test_c_headers_are_generated_into_build_and_none_is_committed():
    subprocess.run(["make", "-s", "mavlink-headers"], cwd=ROOT, check=True)
    gen = ROOT / "build" / "mavlink" / "include" / "afsmc_board"
    assert (gen / "mavlink_msg_afsmc_state_sample.h").exists()
    tracked = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                             check=True).stdout
    assert "firmware/core/afsmc.c" in tracked  # the listing is real, not empty
    assert "mavlink_msg_" not in tracked and "afsmc_board.py" not in tracked
    # the C CRC_EXTRA of the dialect messages equals the host module's: same XML, same wire
    text = (gen / "mavlink_msg_afsmc_thrust.h").read_text()
    crc = int(re.search(r"MAVLINK_MSG_ID_AFSMC_THRUST_CRC (\d+)", text).group(1))
    assert crc == md.load().MAVLink_afsmc_thrust_message.crc_extra


def test_dialect_command_id_collides_with_no_mav_cmd_that_pymavlink_ships():
    def cmds(text: str) -> set[int]:
        out: set[int] = set()
        for m in re.finditer(r'<enum name="MAV_CMD"[^>]*>(.*?)</enum>', text, re.S):
            out |= {int(v) for v in re.findall(r'<entry value="(\d+)"', m.group(1))}
        return out

    own = cmds(DIALECT_XML.read_text())
    assert own == {54100}
    for xml in md.shipped_xml_dir().glob("*.xml"):
        assert not own & cmds(xml.read_text()), xml.name
