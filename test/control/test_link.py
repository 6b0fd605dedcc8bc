"""Link URLs and the UDP link."""

from __future__ import annotations

import pytest

from uav_corridor.control.link import LinkError, LinkUrl, open_link


@pytest.mark.parametrize(("url", "match"), [
    ("tcp:127.0.0.1:5760", "is not udpout"), ("udpout:127.0.0.1", "is not udpout"),
    ("udpout:127.0.0.1:x", "not a number"), ("udpout:127.0.0.1:0", "out of range"),
    ("serial:/dev/null:1234", "unsupported baud"),
    ("serial:/nonexistent/tty:115200", "cannot open serial port"),
    ("serial:/dev/null:115200", "not a serial port"),
])
def test_bad_links(url: str, match: str) -> None:
    with pytest.raises(LinkError, match=match):
        open_link(url)


def test_udp_links_talk_both_ways() -> None:
    server = open_link("udpin:127.0.0.1:0")
    client = open_link(f"udpout:127.0.0.1:{server.local_port}")
    try:
        assert server.write(b"nobody yet") == 0  # udpin answers whoever spoke last
        client.write(b"hello")
        assert server.read(1.0) == b"hello"
        server.write(b"back")
        assert client.read(1.0) == b"back"
        assert client.read(0.01) == b""
    finally:
        server.close()
        client.close()
    assert LinkUrl.parse("serial:/dev/ttyUSB0:57600").port_or_baud == 57600
