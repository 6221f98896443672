"""Atomic writers: a reader sees the old or the new content, never half; failures leave the old intact."""

from __future__ import annotations

import os
import threading

import pytest

from levee_inspect.io.atomic import atomic_dir, atomic_write_bytes, atomic_write_text, atomic_writer


def _leftovers(d):
    return sorted(p.name for p in d.iterdir() if p.name.startswith("."))


def test_write_bytes_and_text(tmp_path):
    p = atomic_write_bytes(tmp_path / "a.bin", b"\x00\x01abc")
    assert p.read_bytes() == b"\x00\x01abc"
    atomic_write_text(tmp_path / "a.txt", "ß_é\r\nline")
    # no newline translation: the bytes are exactly the UTF-8 of the text
    assert (tmp_path / "a.txt").read_bytes() == "ß_é\r\nline".encode()
    assert _leftovers(tmp_path) == []


def test_writer_raising_midway_keeps_old_file(tmp_path):
    target = tmp_path / "hazards.kmz"
    target.write_bytes(b"OLD CONTENT")
    with pytest.raises(RuntimeError, match="disk full"):
        with atomic_writer(target, "wb") as f:
            f.write(b"NEW PARTIAL " * 1000)
            raise RuntimeError("disk full")
    assert target.read_bytes() == b"OLD CONTENT"
    assert _leftovers(tmp_path) == []


def test_replacing_keeps_mode_new_file_is_0644(tmp_path):
    target = tmp_path / "x.txt"
    atomic_write_text(target, "one")
    assert (target.stat().st_mode & 0o777) == 0o644
    os.chmod(target, 0o600)
    atomic_write_text(target, "two")
    assert target.read_text() == "two"
    assert (target.stat().st_mode & 0o777) == 0o600


def test_concurrent_reader_never_sees_partial(tmp_path):
    target = tmp_path / "big.bin"
    a = b"A" * (1 << 20)
    b = b"B" * (1 << 20)
    atomic_write_bytes(target, a)
    seen = set()
    stop = threading.Event()

    def reader():
        while not stop.is_set():
            data = target.read_bytes()
            seen.add((len(data), data[:1], data[-1:]))

    t = threading.Thread(target=reader)
    t.start()
    try:
        for i in range(30):
            atomic_write_bytes(target, b if i % 2 == 0 else a)
    finally:
        stop.set()
        t.join()
    assert seen <= {(1 << 20, b"A", b"A"), (1 << 20, b"B", b"B")}
    assert seen  # the reader did read


def test_atomic_dir_new_replace_and_failure(tmp_path):
    out = tmp_path / "run"
    with atomic_dir(out) as d:
        (d / "hazards.geojson").write_text("v1")
        (d / "sub").mkdir()
        (d / "sub" / "x").write_text("x")
        assert not out.exists()  # nothing visible until the block ends
    assert (out / "hazards.geojson").read_text() == "v1"

    with atomic_dir(out) as d:
        (d / "hazards.geojson").write_text("v2")
    assert (out / "hazards.geojson").read_text() == "v2"
    assert not (out / "sub").exists()  # replaced as a whole, not merged

    with pytest.raises(ValueError):
        with atomic_dir(out) as d:
            (d / "hazards.geojson").write_text("v3 partial")
            raise ValueError("crash")
    assert (out / "hazards.geojson").read_text() == "v2"
    assert _leftovers(tmp_path) == []


@pytest.mark.parametrize("exchange", [True, False], ids=["renameat2", "fallback"])
def test_atomic_dir_concurrent_publishers(tmp_path, monkeypatch, exchange):
    import levee_inspect.io.atomic as atomic_mod

    if not exchange:
        monkeypatch.setattr(atomic_mod, "_exchange", lambda a, b: False)
    out = tmp_path / "chips"
    errors = []

    def publisher(k):
        try:
            for i in range(15):
                with atomic_dir(out) as d:
                    for j in range(3):
                        (d / f"w{k}_{j}.png").write_bytes(b"%d-%d" % (k, i))
        except Exception as exc:  # noqa: BLE001 - collected and asserted below
            errors.append(exc)

    threads = [threading.Thread(target=publisher, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    names = sorted(p.name for p in out.iterdir())
    k = names[0][1]
    assert names == [f"w{k}_0.png", f"w{k}_1.png", f"w{k}_2.png"]  # one publisher's complete set
    assert _leftovers(tmp_path) == []
