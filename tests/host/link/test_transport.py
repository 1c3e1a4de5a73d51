"""The transport's direct read (one recv()/read() on the non-blocking descriptor, the daemon having
waited in select() already) gives what pyserial's read gives: the bytes, b"" when nothing came, and
LinkLost with pyserial's own text when the other end went away (that text is recorded)."""

from __future__ import annotations

import os
import select
import socket
import time
import tty

import pytest
from capskin.link import transport as tr
from capskin.link.transport import LinkLost, SerialTransport


def _wait_readable(fd: int) -> None:
    select.select([fd], [], [], 2.0)


def _socket_pair() -> tuple[socket.socket, str]:
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    return srv, f"socket://127.0.0.1:{srv.getsockname()[1]}"


def _no_select(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
    raise AssertionError("select() called by the transport's read")


def _lost_text(t: SerialTransport, fd: int) -> str:
    _wait_readable(fd)
    with pytest.raises(LinkLost) as info:
        for _ in range(100):
            t.read_available()
            time.sleep(0.01)
    return str(info.value)


def test_socket_read_is_one_recv_with_pyserial_outcomes(monkeypatch):
    srv, url = _socket_pair()
    direct, plain = SerialTransport(url), SerialTransport(url)
    plain._read = plain.port.read  # pyserial's own read, the reference
    peers = [srv.accept()[0], srv.accept()[0]]
    try:
        assert tr.direct_reader(direct.port) is not None
        with monkeypatch.context() as m:
            m.setattr(tr.protocol_socket.select, "select", _no_select)
            assert direct.read_available() == b""
        for peer in peers:
            peer.sendall(b"\x01\x02\x00")
        _wait_readable(direct.fileno())
        _wait_readable(plain.fileno())
        with monkeypatch.context() as m:
            m.setattr(tr.protocol_socket.select, "select", _no_select)
            got = direct.read_available()
        assert got == plain.read_available() == b"\x01\x02\x00" and type(got) is bytes
        for peer in peers:
            peer.close()
        assert _lost_text(direct, direct.fileno()) == _lost_text(plain, plain.fileno())
        assert "socket disconnected" in _lost_text(direct, direct.fileno())
    finally:
        direct.close()
        plain.close()
        srv.close()


def test_pty_read_is_one_read_with_pyserial_outcomes(monkeypatch):
    texts = []
    for direct in (True, False):
        master, slave = os.openpty()
        tty.setraw(slave)
        t = SerialTransport(os.ttyname(slave))
        if not direct:
            t._read = t.port.read
        else:
            assert tr.direct_reader(t.port) is not None
        try:
            assert t.read_available() == b""
            os.write(master, b"abc\x00")
            _wait_readable(t.fileno())
            with monkeypatch.context() as m:
                if direct:
                    m.setattr(tr.serialposix.select, "select", _no_select)
                assert t.read_available() == b"abc\x00"
            os.close(master)
            texts.append(_lost_text(t, t.fileno()))
        finally:
            t.close()
            os.close(slave)
    assert texts[0] == texts[1]


def test_ports_without_a_plain_descriptor_keep_pyserial_read():
    t = SerialTransport("loop://")
    assert tr.direct_reader(t.port) is None
    t.write(b"xy")
    assert t.read_available() == b"xy"
    t.close()
