"""Ctrl-C and SIGTERM: one stderr line, exit 130 / 143, no temporary left, earlier outputs intact.

The subprocess tests stop a real ``aogpu bake`` at a known moment with the CLI's test hook
(``AOGPU_TEST_PAUSE_AT``, :func:`aogpu.interrupt.test_pause`): the process writes a marker
file and waits there; the test waits for the marker, then sends the signal. No sleeps guess
how far the process got.
"""

from __future__ import annotations

import os
import signal
import importlib
import subprocess
import sys
import time
from pathlib import Path

import pytest

import aogpu
from aogpu.atomic import STALE_SECONDS, atomic_path, remove_stale
from aogpu.cli import main
from aogpu.export import write
from aogpu.errors import Interrupted
from aogpu.interrupt import deferred, exit_code, handle_signals, interrupted, stderr_line
from conftest import mesh_path

pytestmark = pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="POSIX signals")

SIGNALS = [signal.SIGINT, signal.SIGTERM]
# (stage, output): every stage with .npz; the raw pair (two files, one commit) while writing
CASES = [("load", "k.npz"), ("bake", "k.npz"), ("write", "k.npz"), ("write", "k.raw")]
bake_module = importlib.import_module("aogpu.bake")  # the module, not aogpu.bake the function


@pytest.fixture(scope="module")
def earlier(tmp_path_factory, ctx) -> dict[str, bytes]:
    """Earlier outputs (a different, real bake) that an interrupted bake must leave byte-identical."""
    folder = tmp_path_factory.mktemp("earlier")
    volume = aogpu.bake(mesh_path("spot"), 8, context=ctx)
    files = {}
    for name in ("k.npz", "k.raw"):
        write(volume, folder / name)
    for path in folder.iterdir():
        files[path.name] = path.read_bytes()
    assert set(files) == {"k.npz", "k.raw", "k.json"}
    return files


def _start(out: Path, stage: str, marker: Path) -> subprocess.Popen:
    env = dict(os.environ, AOGPU_TEST_PAUSE_AT=stage, AOGPU_TEST_PAUSE_MARKER=str(marker))
    return subprocess.Popen([sys.executable, "-m", "aogpu.cli", "bake", str(mesh_path("spot")), "-r", "16",
                             "-o", str(out)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for(proc: subprocess.Popen, marker: Path, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while not marker.exists():
        if proc.poll() is not None:
            raise AssertionError(f"aogpu exited ({proc.returncode}) before pausing: {proc.communicate()}")
        if time.monotonic() > deadline:
            proc.kill()
            raise AssertionError("aogpu never reached its pause point")
        time.sleep(0.01)  # polling for the marker, not guessing a moment


def _temporaries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".aogpu-tmp-" in p.name or p.name.endswith(".tmp"))


@pytest.mark.parametrize("stage, out_name", CASES, ids=[f"{s}-{o}" for s, o in CASES])
@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: s.name)
def test_signal_leaves_nothing_and_says_so(tmp_path, earlier, sig, stage, out_name):
    outdir, marker = tmp_path / "out", tmp_path / "paused"
    outdir.mkdir()
    for name, data in earlier.items():
        (outdir / name).write_bytes(data)
    proc = _start(outdir / out_name, stage, marker)
    _wait_for(proc, marker)
    assert marker.read_text().split() == [str(proc.pid), stage]
    if stage == "write":  # the signal really comes while the temporaries exist
        expected = 2 if out_name == "k.raw" else 1
        assert len(_temporaries(outdir)) == expected, sorted(os.listdir(outdir))
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 128 + sig, (proc.returncode, stderr)
    assert stderr.splitlines() == ["aogpu: interrupted"], stderr
    assert stdout == ""
    assert sorted(os.listdir(outdir)) == sorted(earlier), "a temporary or partial file was left"
    for name, data in earlier.items():
        assert (outdir / name).read_bytes() == data, f"{name} changed"


def test_signal_inside_a_gpu_stage_releases_the_context(tmp_path, monkeypatch, capsys):
    """In-process: SIGTERM arrives inside the sweep (not at a pause point); main() returns 143,
    the bake's GPU resources and the command's GL context are released, handlers restored."""
    seen = {}
    real_sweep = bake_module.sweep

    def sweep_then_signal(ctx, *args, **kwargs):
        seen["ctx"] = ctx
        real_sweep(ctx, *args, **kwargs)
        signal.raise_signal(signal.SIGTERM)  # delivered before the next Python statement
        raise AssertionError("SIGTERM did not interrupt the bake")

    monkeypatch.setattr(bake_module, "sweep", sweep_then_signal)
    term_before, int_before = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)
    out = tmp_path / "k.npz"
    rc = main(["bake", str(mesh_path("spot")), "-r", "16", "-o", str(out)])
    captured = capsys.readouterr()
    assert rc == 143
    assert captured.err == "aogpu: interrupted\n" and captured.out == ""
    assert seen["ctx"].released
    assert os.listdir(tmp_path) == []
    assert signal.getsignal(signal.SIGTERM) is term_before
    assert signal.getsignal(signal.SIGINT) is int_before


def test_keyboard_interrupt_in_main_is_exit_130(monkeypatch, capsys):
    def stop(args):
        raise KeyboardInterrupt

    monkeypatch.setattr("aogpu.cli.cmd_info", stop)
    assert main(["info"]) == 130
    assert capsys.readouterr().err == "aogpu: interrupted\n"


def test_a_second_signal_does_not_cut_the_cleanup_short():
    cleaned = []
    with pytest.raises(Interrupted) as info:
        with handle_signals():
            try:
                signal.raise_signal(signal.SIGTERM)
            finally:
                signal.raise_signal(signal.SIGINT)  # ignored: the first one is being handled
                cleaned.append(True)
    assert info.value.signum == signal.SIGTERM and cleaned == [True]
    assert exit_code(info.value) == 143


def test_deferred_delivers_after_the_block():
    steps = []
    with pytest.raises(KeyboardInterrupt):  # the default handler, after the block
        with deferred():
            signal.raise_signal(signal.SIGINT)
            steps.append("still running")
    assert steps == ["still running"]
    with pytest.raises(Interrupted) as info:
        with handle_signals():
            with deferred():
                signal.raise_signal(signal.SIGTERM)
                steps.append("held")
    assert steps[-1] == "held" and info.value.signum == signal.SIGTERM


def test_interrupted_atomic_write_removes_its_temporary(tmp_path):
    target = tmp_path / "k.txt"
    target.write_text("earlier")
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            assert ".k.txt.aogpu-tmp-" in tmp.name
            raise KeyboardInterrupt
    assert os.listdir(tmp_path) == ["k.txt"] and target.read_text() == "earlier"


def test_batch_names_what_it_did_not_do():
    exc = interrupted(Interrupted(signal.SIGTERM), ["b.obj", "c.obj"])
    assert stderr_line(exc) == "aogpu: interrupted; not done: b.obj, c.obj" and exit_code(exc) == 143
    plain = interrupted(KeyboardInterrupt(), ["c.obj"])
    assert exit_code(plain) == 130 and plain.not_done == ("c.obj",)


def _touch(path: Path, age: float, data: bytes = b"left over") -> Path:
    path.write_bytes(data)
    then = time.time() - age
    os.utime(path, (then, then))
    return path


def test_next_write_removes_only_stale_temporaries_of_its_target(tmp_path):
    old = STALE_SECONDS * 2
    stale = [
        _touch(tmp_path / ".k.npz.aogpu-tmp-0123abcd.npz", old),
        _touch(tmp_path / ".k.npz.aogpu-tmp-89abcdef", old),
        _touch(tmp_path / ".k.npz.ab_cd123.tmp.npz", old),  # the mkstemp name of earlier versions
    ]
    kept = [
        _touch(tmp_path / ".k.npz.aogpu-tmp-fedcba98.npz", 1.0),  # fresh: another writer's, still working
        _touch(tmp_path / ".other.npz.aogpu-tmp-0123abcd.npz", old),  # another target's
        _touch(tmp_path / ".k.npz.aogpu-tmp-0123abc.npz", old),  # not our pattern
        _touch(tmp_path / ".k.npz.notes", old),
        _touch(tmp_path / "k.npz.aogpu-tmp-0123abcd.npz", old),  # not hidden: not ours
        _touch(tmp_path / "unrelated.txt", old),
    ]
    (tmp_path / ".k.npz.aogpu-tmp-00000000.npz").mkdir()  # a folder, not a file
    kept.append(tmp_path / ".k.npz.aogpu-tmp-00000000.npz")
    link = tmp_path / ".k.npz.aogpu-tmp-11111111.npz"
    link.symlink_to(kept[-2])
    os.utime(link, (time.time() - old,) * 2, follow_symlinks=False)
    kept.append(link)

    rc = main(["bake", str(mesh_path("spot")), "-r", "8", "-o", str(tmp_path / "k.npz")])
    assert rc == 0
    for path in stale:
        assert not path.exists(), f"{path.name} should have been removed"
    for path in kept:
        assert path.exists() or path.is_symlink(), f"{path.name} should have been kept"
    assert aogpu.load(tmp_path / "k.npz").resolution == (8, 8, 8)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([p.name for p in kept] + ["k.npz"])


def test_remove_stale_is_per_target_and_by_age(tmp_path):
    path = _touch(tmp_path / ".a.png.aogpu-tmp-0123abcd.png", 10.0)
    assert remove_stale(tmp_path, "a.png") == []  # 10 s old: kept
    assert remove_stale(tmp_path, "b.png", now=time.time() + 3600) == []
    assert remove_stale(tmp_path, "a.png", now=time.time() + 3600) == [path]
    assert not path.exists()
