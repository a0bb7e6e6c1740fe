"""protocol/parameters.toml is the one source of the board's parameters: what the build
generates from it is never committed, the build's copies are what the generator makes from the
committed sources, the generator refuses a broken table by name, and the table covers the
core's parameter struct exactly."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

from afsmc import params
from afsmc.firmware import lib

REPO = Path(__file__).resolve().parents[1]
GEN_DIR = REPO / "build" / "generated"
TOML = REPO / "protocol" / "parameters.toml"
DBC_IN = REPO / "protocol" / "thruster_board.dbc.in"


def _generator():
    spec = importlib.util.spec_from_file_location("gen_params", REPO / "tools" / "gen_params.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["gen_params"] = mod
    spec.loader.exec_module(mod)
    return mod


gen = _generator()


def test_no_generated_file_is_committed():
    tracked = subprocess.run(["git", "ls-files"], cwd=REPO, check=True, capture_output=True,
                             text=True).stdout.split()
    names = set(gen.outputs(TOML, DBC_IN))
    committed = [f for f in tracked if Path(f).name in names or f.startswith("build/")]
    assert committed == []


def test_the_builds_generated_files_are_what_the_committed_sources_make():
    for name, text in gen.outputs(TOML, DBC_IN).items():
        assert (GEN_DIR / name).read_text() == text, f"{name}: run `make generated`"


def test_the_generated_dbc_names_every_parameter_by_index_where_an_index_is_carried():
    import cantools

    db = cantools.database.load_file(str(GEN_DIR / "thruster_board.dbc"))
    want = {p.index: p.name for p in params.table()}
    for msg in ("PARAM_READ", "PARAM_WRITE", "PARAM_ACK"):
        sig = db.get_message_by_name(msg).get_signal_by_name("index")
        assert {int(k): str(v) for k, v in sig.choices.items()} == want


def test_the_table_fills_every_field_of_the_cores_parameter_struct_once():
    covered: dict[str, list[int | None]] = {}
    for p in params.table():
        if p.core is not None:
            field, i = params.split_field(p.core)
            covered.setdefault(field, []).append(i)
    want = {}
    for name, ctype in lib.Params._fields_:
        length = getattr(ctype, "_length_", None)
        want[name] = list(range(length)) if length else [None]
    assert covered == want


def _write(tmp: Path, edit) -> Path:
    text = edit(TOML.read_text())
    path = tmp / "parameters.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("edit,message", [
    (lambda t: t.replace("index = 8\n", "index = 80\n"), "CTL_GAMMA has index 80, expected 8"),
    (lambda t: t.replace('name = "CTL_GAMMA"', 'name = "CTL_GAMMA_IS_FAR_TOO_LONG"'),
     "<= 16 characters"),
    (lambda t: t.replace('name = "BRD_HB_MS"', 'name = "CTL_HB_MS"'), "starts with BRD_"),
    (lambda t: t.replace("default = 9830400", "default = 655360001"), "min <= default <= max"),
    (lambda t: t.replace('core_type = "uint32_t"\ndescription = "Control period',
                         'core_type = "uint32_t"\ndescription = "Control period').replace(
                             "min = 100\n", "min = -1\n"), "unsigned core field"),
    (lambda t: t.replace('core = "phi_q4"', 'core = "eta_q4"'), "share core 'eta_q4'"),
    (lambda t: t.replace('si = "gamma"', 'si = "gamma"\nsacle = 3'), "unknown keys ['sacle']"),
    (lambda t: t.replace('si = "gamma"', 'si = "gamma"\nhost_role = "telemetry_divider"'),
     "share host_role 'telemetry_divider'"),
    (lambda t: t.replace('host_role = "telemetry_divider"', 'host_role = "Telemetry"'),
     "host_role must be a lower-case identifier"),
])
def test_the_generator_refuses_a_broken_table_naming_the_entry(tmp_path, edit, message):
    bad = _write(tmp_path, edit)
    r = subprocess.run([sys.executable, str(REPO / "tools" / "gen_params.py"), "--toml", str(bad),
                        "--dbc-template", str(DBC_IN), "--out", str(tmp_path / "out")],
                       capture_output=True, text=True)
    assert r.returncode == 1 and message in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()


def test_a_new_parameter_in_the_source_reaches_every_generated_file(tmp_path):
    n = TOML.read_text().count("[[param]]")   # the next index
    extra = (f'\n[[param]]\nname = "BRD_TEST_ONLY"\nindex = {n}\ngroup = "board"\nunit = "s"\n'
             'format = "ms"\nscale = { mult = 1000, div = 1, exp2 = 0 }\nmin = 1\nmax = 9\n'
             'default = 3\ndescription = "A parameter added in one place."\n')
    src = _write(tmp_path, lambda t: t + extra)
    files = gen.outputs(src, DBC_IN)
    assert f"BOARD_P_TEST_ONLY = {n}," in files["board_params.h"]
    assert f"BOARD_NPARAMS = {n + 1}" in files["board_params.h"]
    assert '{"BRD_TEST_ONLY", "s", 1, 9, 3, 1000u, 1u, 0},' in files["board_params_table.h"]
    assert files["thruster_board.dbc"].count(f'{n} "BRD_TEST_ONLY"') == 3
    assert '"name": "BRD_TEST_ONLY"' in files["parameters.json"]
    assert f"| {n} | BRD_TEST_ONLY |" in files["PARAMETERS.md"]


def test_the_host_finds_the_parameters_it_needs_by_role_not_by_name():
    from afsmc import params
    from afsmc.errors import UserError

    assert params.by_host_role("telemetry_divider").name == "BRD_TELEM_DIV"
    with pytest.raises(UserError, match="no parameter with host_role 'no_such_role'"):
        params.by_host_role("no_such_role")


def test_every_parameter_name_is_written_in_one_hand_written_source_only():
    """Issue 10's rule, kept: outside tests and Markdown, a parameter's name appears only in
    protocol/parameters.toml. A second mention (a comment, a prose line of the dialect or the
    DBC, a default copied into a self-test) is a second place to change when the name does."""
    import tomllib

    names = [p["name"] for p in tomllib.loads(TOML.read_text())["param"]]
    assert len(names) > 60
    found = subprocess.run(
        ["git", "grep", "-n", "-w", *[a for n in names for a in ("-e", n)], "--",
         ":!tests", ":!*.md", ":!protocol/parameters.toml"],
        cwd=REPO, capture_output=True, text=True)
    assert found.returncode in (0, 1), found.stderr
    assert found.stdout == "", "parameter names written outside parameters.toml:\n" + found.stdout
