"""SocketCAN where the kernel has none: run a command inside a small VM.

On a normal Linux box vcan0 exists (or root can create it): everything runs natively. On
these machines the kernel has no SocketCAN (socket(AF_CAN) fails with EAFNOSUPPORT), so the
command runs inside a VM over the host's own root filesystem, which loads vcan, brings up the
interface, runs the command in the same working directory and exits with its status. The
guest can write only into the folders named as rwdirs: results come back through them.

Two backends (AFSMC_VM chooses; by default the first that can run):
    uml   User-mode Linux (afsmc.uml): boots in 2-5 s, the guest's code runs natively, a
          system call costs ~40-50 us. Lockstep SIL at 1.3-1.8x real time here.
    qemu  virtme-ng booting the installed Debian kernel under QEMU's TCG (no KVM): 30 s of
          boot, every instruction emulated. Lockstep SIL at 0.1-0.2x real time here.

    needs_vm(channel)            True if this kernel cannot give us `channel`
    ensure_native_vcan(channel)  create/bring up a native vcan interface (root), or raise
    run_in_vm(argv, rwdirs=...)  boot once, run argv, return its exit status
"""

from __future__ import annotations

import errno
import logging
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

from afsmc import paths, uml
from afsmc.errors import UserError

log = logging.getLogger("afsmc.vm")  # not __name__: it is __main__ under python -m afsmc.vm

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
KERNEL_ENV = "AFSMC_VM_KERNEL"     # override the kernel image (QEMU backend)
# Which VM: "uml" (User-mode Linux, afsmc.uml: boots in 2 s, runs code natively) or "qemu"
# (virtme-ng with QEMU under TCG: boots in 30 s, emulates every instruction). Default: uml
# where it can run, else qemu.
BACKEND_ENV = "AFSMC_VM"
BACKENDS = ("uml", "qemu")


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


def backend() -> str:
    """The VM backend that run_in_vm uses (AFSMC_VM, else uml where it can run, else qemu)."""
    chosen = os.environ.get(BACKEND_ENV, "").strip().lower()
    if chosen:
        if chosen not in BACKENDS:
            raise VMError(f"{BACKEND_ENV}={chosen!r}: not a VM backend (one of {', '.join(BACKENDS)})")
        return chosen
    return "uml" if uml.unavailable_reason() is None else "qemu"


def vm_unavailable_reason() -> str | None:
    """None if a VM can be booted here, else why not."""
    try:
        chosen = backend()
    except VMError as exc:
        return str(exc)
    if chosen == "uml":
        return uml.unavailable_reason()
    return _qemu_unavailable_reason()


def _qemu_unavailable_reason() -> str | None:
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


def _guest_body(argv: list[str], cwd: Path, env: dict[str, str], channel: str,
                rc_file: Path) -> str:
    """The part of the guest's script that both backends run, as the body of a shell function
    (it returns, never exits: under UML the script is PID 1): the interface, the environment,
    the command, its exit status in rc_file."""
    exports = "\n".join(f"export {k}={shlex.quote(v)}" for k, v in env.items())
    cmd = " ".join(shlex.quote(a) for a in argv)
    rc = shlex.quote(str(rc_file))
    return f"""echo "afsmc: VM up after $(cut -d' ' -f1 /proc/uptime) s of boot; setting up {channel}" >&2
if ! ip link show {channel} >/dev/null 2>&1; then
  ip link add dev {channel} type vcan || {{ echo "guest: cannot create {channel}" >&2; echo 125 > {rc}; return 125; }}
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
cd {shlex.quote(str(cwd))} || {{ echo 125 > {rc}; return 125; }}
# one stream, and a pipe: the guest's stdout and stderr reach the host through two separate
# virtio ports (QEMU), where lines written to both at once came out interleaved mid-line;
# merged here, in order. Through a pipe the command prints plain progress lines: UML's console
# is a terminal, where it would draw a bar that the host, copying whole lines, shows only at
# the end.
{{ {cmd} 2>&1; echo $? > {rc}; }} | cat
return $(cat {rc})"""


def _qemu_guest_script(body: str) -> str:
    return f"""#!/bin/sh
# generated by afsmc.vm: runs inside the virtme-ng guest
modprobe vcan 2>/dev/null
modprobe can_raw 2>/dev/null
run() {{
{body}
}}
run
exit $?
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


def _run_piped(cmd: list[str], env: dict[str, str], sink, timeout_s: float | None,
               console_fd: int | None = None, log_path: Path | None = None,
               cpu: int | None = None) -> int:
    """Runs the VM with the guest's output on a pipe and copies it to `sink` line by line.

    Never hand QEMU our own stdout: vng gives the guest's stdout and stderr ports to QEMU as
    `file` chardevs on /proc/self/fd/1 and /proc/self/fd/2, and QEMU opens them anew, each with
    its own offset at 0. Where our stdout is a file (a log, a redirect) the two ports then wrote
    over the host's earlier lines and over each other, cutting lines in two. A pipe has no
    offset: through one, every line arrives whole and in order.

    console_fd: the guest's console is this fd in the child (UML: `con0=null,fd:N`); the pipe
    is passed there, and the VM's own stdout and stderr (the UML kernel's messages) go to
    log_path instead. Without it, the VM's stdout and stderr are the pipe (vng).

    cpu: the VM's processes run on this CPU only (see uml_cpu)."""
    import threading

    log = open(log_path, "wb") if log_path is not None else subprocess.DEVNULL
    read_fd, write_fd = os.pipe()
    try:
        def _child() -> None:  # in the child, before exec
            if console_fd is not None:
                os.dup2(write_fd, console_fd)
            if cpu is not None:
                os.sched_setaffinity(0, {cpu})

        if console_fd is not None:
            kw = dict(stdout=log, stderr=subprocess.STDOUT, pass_fds=(console_fd,),
                      preexec_fn=_child)
        else:
            kw = dict(stdout=write_fd, stderr=subprocess.STDOUT, preexec_fn=_child)
        proc = subprocess.Popen(cmd, env=env, stdin=subprocess.DEVNULL, start_new_session=True,
                                **kw)  # type: ignore[call-overload]
    finally:
        os.close(write_fd)
        if log is not subprocess.DEVNULL:
            log.close()  # type: ignore[union-attr]
    expired = threading.Event()

    def _expire() -> None:  # a silent, hung guest still ends at the timeout
        expired.set()
        try:
            os.killpg(proc.pid, 9)  # vng, virtme-run and QEMU, or UML's processes: the group
        except ProcessLookupError:
            pass

    timer = threading.Timer(timeout_s, _expire) if timeout_s is not None else None
    if timer is not None:
        timer.daemon = True
        timer.start()
    try:
        binary = hasattr(sink, "buffer") or "b" in getattr(sink, "mode", "")
        out = getattr(sink, "buffer", sink) if binary else sink
        with os.fdopen(read_fd, "rb") as lines:
            for line in lines:
                out.write(line if binary else line.decode(errors="replace"))
                out.flush()
        rc = proc.wait()
    finally:
        if timer is not None:
            timer.cancel()
        if proc.poll() is None:
            os.killpg(proc.pid, 9)
            proc.wait()
    if expired.is_set():
        raise subprocess.TimeoutExpired(cmd, timeout_s or 0.0)
    return rc


# the fd of the UML guest's console in linux.uml (any fd above 2 that is free in the child)
UML_CONSOLE_FD = 3


def uml_cpu() -> int | None:
    """The CPU for the UML guest's processes, where there are several: the last one allowed.
    UML's kernel and the process it runs hand over to each other at every system call and
    every switch; on one CPU that needs no cross-CPU wake-up (lockstep over vcan: 1.44x against
    1.26-1.34x real time on this 2-core machine, loaded). The host's own work (the reference
    digests beside the VM) keeps the other CPUs."""
    allowed = sorted(os.sched_getaffinity(0))
    return allowed[-1] if len(allowed) > 1 else None


def run_in_vm(argv: list[str], rwdirs: list[Path] | tuple[Path, ...] = (), cwd: Path | None = None,
              env: dict[str, str] | None = None, channel: str = "vcan0",
              timeout_s: float | None = None, cpus: int = 2, memory: str = "2G",
              stdout=None, quiet: bool = False) -> int:
    """Boots the VM once, runs argv in it, returns argv's exit status (125 if the guest could
    not run it, 124 on timeout). Only `rwdirs` (and a scratch folder) are writable. `cpus`
    applies to the QEMU backend (UML has one CPU)."""
    reason = vm_unavailable_reason()
    if reason:
        raise VMError(f"cannot start the vcan VM: {reason}")
    which = backend()
    cwd = Path(cwd or os.getcwd()).resolve()
    scratch_root = paths.build_path("vm")
    scratch_root.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix="run-", dir=scratch_root))
    rc_file = scratch / "rc"
    script = scratch / "guest.sh"
    _prepare_font_cache()
    dirs = [scratch, MPL_DIR, *[Path(d).resolve() for d in rwdirs]]
    dirs = sorted(set(dirs), key=lambda d: len(d.parts))  # a parent share before its children
    for d in dirs:
        d.mkdir(parents=True, exist_ok=True)
    penv = dict(os.environ)
    penv["PATH"] = f"{_venv_bin()}:{penv.get('PATH', '/usr/bin:/bin')}"
    # the guest finds the same build as this process, whatever its working directory
    genv = {paths.ENV_VAR: str(paths.build_dir()), **(env or {}), "AFSMC_VM_BACKEND": which}
    body = _guest_body(argv, cwd, genv, channel, rc_file)
    boot_log = scratch / "kernel.log"
    if which == "uml":
        script.write_text(uml.guest_script(body, dirs, penv["PATH"], scratch / "tmp"))
        cmd = uml.command(script, memory, UML_CONSOLE_FD)
        penv.update(uml.tmpdir_env(scratch, memory))
        what = f"User-mode Linux {uml.kernel_version()}, 1 CPU"
    else:
        script.write_text(_qemu_guest_script(body))
        cmd = vng_command(script, dirs, cpus, memory)
        what = f"QEMU, {find_kernel().name}, TCG, {cpus} CPUs"
    script.chmod(0o755)
    t0 = time.monotonic()
    if not quiet:
        log.info("no SocketCAN in this kernel: running in a VM (%s)", what)
    cpu = uml_cpu() if which == "uml" else None
    allowed = os.sched_getaffinity(0)
    if cpu is not None:  # this process (the host's work beside the VM) keeps off the VM's CPU
        os.sched_setaffinity(0, allowed - {cpu})
    try:
        vm_rc = _run_piped(cmd, penv, stdout if stdout is not None else sys.stdout, timeout_s,
                           console_fd=UML_CONSOLE_FD if which == "uml" else None,
                           log_path=boot_log if which == "uml" else None, cpu=cpu)
    except subprocess.TimeoutExpired:
        return 124
    finally:
        os.sched_setaffinity(0, allowed)
        elapsed = time.monotonic() - t0
        if not quiet:
            log.info("VM run took %.1f s", elapsed)
    try:
        rc = int(rc_file.read_text().strip())
    except (OSError, ValueError):
        rc = 125 if vm_rc == 0 else vm_rc
        # the guest never ran the command: what the kernel said is the only clue
        if boot_log.exists():
            tail = boot_log.read_text(errors="replace").splitlines()[-30:]
            hint = (f"\n(where User-mode Linux cannot run, {BACKEND_ENV}=qemu uses the QEMU VM)"
                    if which == "uml" else "")
            log.error("the VM did not run the command; last lines of %s's log:\n%s%s", which,
                      "\n".join(tail), hint)
    shutil.rmtree(scratch, ignore_errors=True)
    return rc


def main(argv: list[str] | None = None) -> int:
    """`python -m afsmc.vm [--rwdir DIR]... [--channel vcan0] -- CMD ARGS...`: runs CMD where
    `channel` exists: natively if this kernel can give it, else inside the VM (one boot), with
    the DIRs writable; exits with CMD's status."""
    import argparse

    from afsmc import log as afsmc_log

    afsmc_log.setup("afsmc")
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
