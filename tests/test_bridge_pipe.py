"""The framing of the bridge's pipes (bridge.pipe): frames survive any split into reads, a full pipe refuses a
frame whole instead of blocking or writing part of it, EOF comes only after every whole frame, and a corrupt length
is an error, not a giant allocation."""

from __future__ import annotations

import os
import struct
import threading

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from origami_haptics.bridge.pipe import ATOMIC, MAX_FRAME, FrameReader, frame, try_write, write_all
from origami_haptics.errors import OrigamiHapticsError

values = st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=40),
                      lambda inner: st.lists(inner, max_size=5) | st.tuples(inner, inner), max_leaves=20)


@pytest.fixture
def pipe():
    r, w = os.pipe()
    os.set_blocking(r, False)
    os.set_blocking(w, False)
    yield r, w
    for fd in (r, w):
        try:
            os.close(fd)
        except OSError:
            pass


@settings(max_examples=60, deadline=None)
@given(st.lists(values, min_size=1, max_size=8), st.lists(st.integers(1, 97), min_size=1, max_size=20))
def test_frames_survive_any_split_into_reads(objs, cuts):
    data = b"".join(frame(("msg", o)) for o in objs)
    r, w = os.pipe()
    os.set_blocking(r, False)
    try:
        reader = FrameReader(r, chunk=7)
        got, pos, k = [], 0, 0
        while (pos < len(data) or len(got) < len(objs)) and k < 100_000:
            n = cuts[k % len(cuts)]
            k += 1
            if pos < len(data):
                os.write(w, data[pos:pos + n])
                pos += n
            got += reader.read()
        assert got == [("msg", o) for o in objs]
        assert reader.read() == [] and not reader.pending()
    finally:
        os.close(r)
        os.close(w)


def test_a_full_pipe_refuses_a_frame_whole_and_write_all_waits_for_room(pipe):
    r, w = pipe
    small = frame(("pongs", [(1, 2)], 0.5, 7, 1.0))
    assert len(small) <= ATOMIC
    n = 0
    while try_write(w, small):  # fill the pipe: every write whole, until one is refused (never a part)
        n += 1
    assert n > 0
    reader = FrameReader(r)
    got = []
    while True:
        items = reader.read()
        if not items:
            break
        got += items
    assert got == [("pongs", [(1, 2)], 0.5, 7, 1.0)] * n and not reader.pending()
    assert not try_write(w, b"x" * (ATOMIC + 1))  # too large to be atomic: never tried
    # a frame larger than the pipe: write_all waits for room while a reader drains it
    big = ("trace", 1, [(i, 0.1, 0.2, 0.3, 0.4) for i in range(20000)])
    out = []

    def drain():
        rd = FrameReader(r)
        while not out:
            out.extend(rd.read())

    t = threading.Thread(target=drain)
    t.start()
    write_all(w, frame(big))
    t.join(30)
    assert out == [big]


def test_eof_comes_after_every_whole_frame(pipe):
    r, w = pipe
    os.write(w, frame(("a",)) + frame(("b",)) + frame(("c",))[:5])  # two whole frames, then a cut one
    os.close(w)
    reader = FrameReader(r)
    assert reader.read() == [("a",), ("b",)]
    with pytest.raises(EOFError):
        reader.read()


def test_a_corrupt_length_is_an_error(pipe):
    r, w = pipe
    os.write(w, struct.pack("!I", MAX_FRAME + 1) + b"xx")
    with pytest.raises(OrigamiHapticsError, match="over the"):
        FrameReader(r).read()
