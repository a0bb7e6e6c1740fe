"""SocketCAN where the kernel has none: run a command inside a small VM.

On a normal Linux box vcan0 exists (or root can create it): everything runs natively. On
these machines the kernel has no SocketCAN (socket(AF_CAN) fails with EAFNOSUPPORT), so the
command runs inside a virtme-ng guest that boots the installed Debian kernel (TCG, no KVM)
over the host's own root filesystem, loads vcan, brings up the interface, runs the command
in the same working directory and exits with its status. The guest can write only into the
folders named as rwdirs: results come back through them.

    needs_vm(channel)            True if this kernel cannot give us `channel`
    ensure_native_vcan(channel)  create/bring up a native vcan interface (root), or raise
    run_in_vm(argv, rwdirs=...)  boot once, run argv, return its exit status
"""

from __future__ import annotations

import errno
import os
import re
import shlex
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from afsmc import paths
from afsmc.errors import UserError

IN_VM_ENV = "AFSMC_IN_VM"          # set to 1 inside the guest
# The guest's CPU: QEMU's "max" without AVX, AVX2 and FMA. QEMU 7.2's TCG (Debian 12's)
# emulates the AVX masked loads (VMASKMOVPS/PD, VPMASKMOVD/Q) by reading every lane, so a
# masked-off lane on an unmapped page faults where a real CPU does not. numpy's AVX2 loops
# (np.exp, np.log, ...) read an array's tail with exactly those loads: an array that ends just
# before an unmapped page killed the interpreter with SIGSEGV, intermittently, depending on
# where the allocator put the array (issue 8: `afsmc sil` in the VM, after its figures).
# Without AVX in CPUID, numpy, OpenBLAS and glibc take their SSE paths, which have no such
# loads. tests/test_vm_guest_cpu.py shows the fault and that this model avoids it.
GUEST_CPU = "max,avx=off,avx2=off,fma=off"
KERNEL_ENV = "AFSMC_VM_KERNEL"     # override the kernel image


class VMError(UserError):
    """The VM could not be started (missing qemu, kernel, virtme-ng, busybox)."""


def in_vm() -> bool:
    return os.environ.get(IN_VM_ENV) == "1"


def socketcan_supported() -> bool:
    try:
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    except OSError as exc:
        if exc.errno in (errno.EAFNOSUPPORT, errno.EPROTONOSUPPORT):
            # the module may only need loading
            if os.geteuid() == 0 and shutil.which("modprobe"):
                subprocess.run(["modprobe", "can_raw"], capture_output=True)
                subprocess.run(["modprobe", "vcan"], capture_output=True)
                try:
                    socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
                    return True
                except OSError:
                    return False
            return False
        raise
    s.close()
    return True


def interface_exists(channel: str) -> bool:
    return Path("/sys/class/net", channel).exists()


def ensure_native_vcan(channel: str = "vcan0", txqueuelen: int = 1000) -> None:
    """Makes `channel` usable here: it exists and is up. Creates a vcan interface as root."""
    if not socketcan_supported():
        raise UserError(f"this kernel has no SocketCAN: {channel} needs the VM "
                        "(afsmc runs it there by itself; see afsmc.vm)")
    if not interface_exists(channel):
        if os.geteuid() != 0:
            raise UserError(f"no CAN interface {channel}; as root: ip link add dev {channel} type vcan")
        subprocess.run(["modprobe", "vcan"], capture_output=True)
        r = subprocess.run(["ip", "link", "add", "dev", channel, "type", "vcan"],
                           capture_output=True, text=True)
        if r.returncode != 0:
            raise UserError(f"cannot create {channel}: {r.stderr.strip()}")
    if os.geteuid() == 0:
        subprocess.run(["ip", "link", "set", channel, "txqueuelen", str(txqueuelen), "up"],
                       capture_output=True)


def needs_vm(channel: str = "vcan0") -> bool:
    """True when `channel` cannot be had natively (no SocketCAN, or no interface and not root)."""
    if in_vm():
        return False
    if not socketcan_supported():
        return True
    return not interface_exists(channel) and os.geteuid() != 0


def _kernel_version_key(path: Path) -> tuple:
    v = path.name.removeprefix("vmlinuz-")
    return tuple(int(x) if x.isdigit() else x for x in re.split(r"[.-]", v))


def find_kernel() -> Path:
    env = os.environ.get(KERNEL_ENV)
    if env:
        return Path(env)
    images = sorted(Path("/boot").glob("vmlinuz-*"), key=_kernel_version_key)
    if not images:
        raise VMError("no kernel image in /boot: install linux-image-amd64 "
                      "(scripts/install-system-deps.sh)")
    return images[-1]


def _venv_bin() -> Path:
    return Path(sys.executable).parent


def vm_unavailable_reason() -> str | None:
    """None if a VM can be booted here, else why not."""
    vng = _venv_bin() / "vng"
    if not vng.exists() and not shutil.which("vng"):
        return "virtme-ng (vng) is not installed: pip install -e 'host[vm]'"
    if not shutil.which("qemu-system-x86_64"):
        return "qemu-system-x86_64 missing: scripts/install-system-deps.sh"
    if not any(shutil.which(b) for b in ("busybox", "busybox-static")):
        return "busybox missing (virtme-ng builds its initramfs with it): apt-get install busybox-static"
    try:
        k = find_kernel()
    except VMError as exc:
        return str(exc)
    if not os.access(k, os.R_OK):
        return f"kernel image {k} is not readable"
    return None


MPL_DIR = paths.build_path("vm/mplconfig")


def _prepare_font_cache(mpl_dir: Path = MPL_DIR) -> None:
    """Builds matplotlib's font cache on the host, at native speed, in a folder the guest may
    write: the guest then finds it on every boot instead of building it under TCG (about a
    minute of "Matplotlib is building the font cache" before the first figure)."""
    mpl_dir.mkdir(parents=True, exist_ok=True)
    if any(mpl_dir.glob("fontlist-*.json")):
        return
    env = {**os.environ, "MPLCONFIGDIR": str(mpl_dir), "MPLBACKEND": "Agg"}
    subprocess.run([sys.executable, "-c", "import matplotlib.font_manager"], env=env,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _guest_script(argv: list[str], cwd: Path, env: dict[str, str], channel: str,
                  rc_file: Path) -> str:
    exports = "\n".join(f"export {k}={shlex.quote(v)}" for k, v in env.items())
    cmd = " ".join(shlex.quote(a) for a in argv)
    return f"""#!/bin/sh
# generated by afsmc.vm: runs inside the virtme-ng guest
echo "afsmc: VM up after $(cut -d' ' -f1 /proc/uptime) s of boot; setting up {channel}" >&2
modprobe vcan 2>/dev/null
modprobe can_raw 2>/dev/null
if ! ip link show {channel} >/dev/null 2>&1; then
  ip link add dev {channel} type vcan || {{ echo "guest: cannot create {channel}" >&2; echo 125 > {shlex.quote(str(rc_file))}; exit 125; }}
fi
ip link set {channel} txqueuelen 1000 up
export {IN_VM_ENV}=1
export PYTHONDONTWRITEBYTECODE=1
export MPLCONFIGDIR={shlex.quote(str(MPL_DIR))}
export MPLBACKEND=Agg
# a crash of the interpreter prints the Python stack of every thread, not only the shell's
# "Segmentation fault"
export PYTHONFAULTHANDLER=1
{exports}
cd {shlex.quote(str(cwd))} || exit 125
# one stream: the guest's stdout and stderr reach the host through two separate virtio ports,
# and lines written to both at once came out interleaved mid-line; merged here, in order
{cmd} 2>&1
rc=$?
echo $rc > {shlex.quote(str(rc_file))}
exit $rc
"""


def vng_command(script: Path, rwdirs: list[Path], cpus: int = 2, memory: str = "2G") -> list[str]:
    """The virtme-ng command that boots the guest and runs `script` in it."""
    vng = _venv_bin() / "vng"
    cmd = [str(vng) if vng.exists() else "vng", "--disable-kvm", "--force-9p",
           "--cpus", str(cpus), "--memory", memory, "--run", str(find_kernel()), "--user", "root",
           # after vng's own "-cpu max": QEMU takes the last -cpu
           f"--qemu-opts=-cpu {GUEST_CPU}"]
    for d in rwdirs:
        cmd += ["--rwdir", str(d)]
    return cmd + ["--exec", str(script)]


def _run_piped(cmd: list[str], env: dict[str, str], sink, timeout_s: float | None) -> int:
    """Runs vng with its output on a pipe and copies it to `sink` line by line.

    Never hand QEMU our own stdout: vng gives the guest's stdout and stderr ports to QEMU as
    `file` chardevs on /proc/self/fd/1 and /proc/self/fd/2, and QEMU opens them anew, each with
    its own offset at 0. Where our stdout is a file (a log, a redirect) the two ports then wrote
    over the host's earlier lines and over each other, cutting lines in two. A pipe has no
    offset: through one, every line arrives whole and in order."""
    import threading

    with subprocess.Popen(cmd, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, start_new_session=True) as proc:
        assert proc.stdout is not None
        expired = threading.Event()

        def _expire() -> None:  # a silent, hung guest still ends at the timeout
            expired.set()
            try:
                os.killpg(proc.pid, 9)  # vng, virtme-run and QEMU: the whole group
            except ProcessLookupError:
                pass

        timer = threading.Timer(timeout_s, _expire) if timeout_s is not None else None
        if timer is not None:
            timer.daemon = True
            timer.start()
        try:
            binary = hasattr(sink, "buffer") or "b" in getattr(sink, "mode", "")
            out = getattr(sink, "buffer", sink) if binary else sink
            for line in proc.stdout:
                out.write(line if binary else line.decode(errors="replace"))
                out.flush()
            rc = proc.wait()
        finally:
            if timer is not None:
                timer.cancel()
        if expired.is_set():
            raise subprocess.TimeoutExpired(cmd, timeout_s or 0.0)
        return rc


def run_in_vm(argv: list[str], rwdirs: list[Path] | tuple[Path, ...] = (), cwd: Path | None = None,
              env: dict[str, str] | None = None, channel: str = "vcan0",
              timeout_s: float | None = None, cpus: int = 2, memory: str = "2G",
              stdout=None, quiet: bool = False) -> int:
    """Boots the VM once, runs argv in it, returns argv's exit status (125 if the guest could
    not run it, 124 on timeout). Only `rwdirs` (and a scratch folder) are writable."""
    reason = vm_unavailable_reason()
    if reason:
        raise VMError(f"cannot start the vcan VM: {reason}")
    cwd = Path(cwd or os.getcwd()).resolve()
    scratch_root = paths.build_path("vm")
    scratch_root.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix="run-", dir=scratch_root))
    rc_file = scratch / "rc"
    script = scratch / "guest.sh"
    script.write_text(_guest_script(argv, cwd, env or {}, channel, rc_file))
    script.chmod(0o755)
    _prepare_font_cache()
    dirs = [scratch, MPL_DIR, *[Path(d).resolve() for d in rwdirs]]
    dirs = sorted(set(dirs), key=lambda d: len(d.parts))  # a parent share before its children
    for d in dirs:
        d.mkdir(parents=True, exist_ok=True)
    cmd = vng_command(script, dirs, cpus, memory)
    penv = dict(os.environ)
    penv["PATH"] = f"{_venv_bin()}:{penv.get('PATH', '/usr/bin:/bin')}"
    t0 = time.monotonic()
    if not quiet:
        print(f"afsmc: no SocketCAN in this kernel: running in a VM ({find_kernel().name}, "
              f"TCG, {cpus} CPUs)", file=sys.stderr, flush=True)
    try:
        vng_rc = _run_piped(cmd, penv, stdout if stdout is not None else sys.stdout, timeout_s)
    except subprocess.TimeoutExpired:
        return 124
    finally:
        elapsed = time.monotonic() - t0
        if not quiet:
            print(f"afsmc: VM run took {elapsed:.1f} s", file=sys.stderr, flush=True)
    try:
        rc = int(rc_file.read_text().strip())
    except (OSError, ValueError):
        rc = 125 if vng_rc == 0 else vng_rc
    shutil.rmtree(scratch, ignore_errors=True)
    return rc


def main(argv: list[str] | None = None) -> int:
    """`python -m afsmc.vm [--rwdir DIR]... [--channel vcan0] -- CMD ARGS...`: runs CMD where
    `channel` exists: natively if this kernel can give it, else inside the VM (one boot), with
    the DIRs writable; exits with CMD's status."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m afsmc.vm", description=main.__doc__)
    p.add_argument("--rwdir", action="append", default=[], type=Path)
    p.add_argument("--channel", default="vcan0")
    p.add_argument("cmd", nargs=argparse.REMAINDER)
    args = p.parse_args(argv)
    cmd = args.cmd[1:] if args.cmd[:1] == ["--"] else args.cmd
    if not cmd:
        p.error("no command")
    try:
        if needs_vm(args.channel):
            return run_in_vm(cmd, rwdirs=args.rwdir, channel=args.channel)
        ensure_native_vcan(args.channel)
        return subprocess.run(cmd).returncode
    except UserError as exc:
        print(f"afsmc.vm: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
