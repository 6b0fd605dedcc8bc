"""DSM2/DSMX frames, the PX4-style stream decoder and the firmware count mappings."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_corridor.protocols import dsm, dsm_stream
from uav_corridor.protocols.dsm import (
    ARDUPILOT,
    BETAFLIGHT,
    FIRMWARE_MAPPINGS,
    PX4,
    DsmFormat,
    DsmFrameError,
)
from uav_corridor.protocols.dsm_stream import DsmStreamDecoder
from uav_corridor.util.paths import DataNotFoundError, require_shared_data


def independent_decode(frame: bytes, bits: int) -> dict[int, int]:
    """Written from the protocol description (not dsm.py): 16 bytes = fades, system, then
    seven big-endian words; 10-bit: id = bits 15..10, value = bits 9..0; 11-bit: bit 15
    phase, id = bits 14..11, value = bits 10..0; 0xFFFF empty."""
    assert len(frame) == 16
    out = {}
    for k in range(7):
        hi, lo = frame[2 + 2 * k], frame[3 + 2 * k]
        if hi == 0xFF and lo == 0xFF:
            continue
        if bits == 10:
            out[hi >> 2] = ((hi & 0x03) << 8) | lo
        else:
            out[(hi >> 3) & 0x0F] = ((hi & 0x07) << 8) | lo
    return out


@pytest.mark.parametrize("fmt", [DsmFormat.DSM2_1024_22MS, DsmFormat.DSM2_2048_11MS])
def test_encoded_frame_decodes_independently(fmt: DsmFormat) -> None:
    counts = {0: 17, 1: fmt.max_count, 2: 0, 3: 500, 4: 1000, 5: 3, 6: 777}
    (frame,) = dsm.encode_frames(counts, fmt)
    assert frame[1] == fmt.system
    assert independent_decode(frame, fmt.bits) == counts


def test_frame_pair_sets_the_phase_bit_and_fill_repeats_channels() -> None:
    counts = {ch: 100 + ch for ch in range(10)}
    first, second = dsm.encode_frames(counts, DsmFormat.DSM2_2048_11MS, fill=True)
    assert not dsm.decode_frame(first, 11).phase
    decoded = dsm.decode_frame(second, 11)
    assert decoded.phase
    assert set(decoded.channels) == {7, 8, 9, 0, 1, 2, 3}
    assert b"\xff\xff" not in second[2:]
    unfilled = dsm.encode_frames(counts, DsmFormat.DSM2_2048_11MS)[1]
    assert unfilled.endswith(b"\xff\xff" * 4)


@pytest.mark.parametrize(("counts", "fmt", "match"), [
    ({}, DsmFormat.DSM2_2048_11MS, "no channels"),
    ({12: 5}, DsmFormat.DSM2_2048_11MS, "channel 12 out of range"),
    ({0: 2048}, DsmFormat.DSM2_2048_11MS, "count 2048 out of range"),
    ({0: 1024}, DsmFormat.DSM2_1024_22MS, "count 1024 out of range"),
    ({ch: 1 for ch in range(15)}, DsmFormat.DSM2_1024_22MS, "do not fit"),
])
def test_encode_rejects_bad_input(counts: dict[int, int], fmt: DsmFormat, match: str) -> None:
    with pytest.raises(DsmFrameError, match=match):
        dsm.encode_frames(counts, fmt)


def test_decode_rejects_bad_frames() -> None:
    with pytest.raises(DsmFrameError, match="16 bytes"):
        dsm.decode_frame(b"\x00" * 15, 11)
    with pytest.raises(DsmFrameError, match="10 or 11"):
        dsm.decode_frame(b"\x00" * 16, 12)
    with pytest.raises(DsmFrameError, match="twice"):
        dsm.decode_frame(b"\x00\x12" + b"\x08\x01" * 7, 11)


def test_xplus_slot() -> None:
    # README of the DX9 capture: raw word 0x6100 is X-Plus channel 12 = 1024
    frame = bytes.fromhex("3EB20BFF2C0013FF215636AA54006100")
    assert dsm.decode_frame(frame, 11).channels[12] == 1024
    assert dsm_stream.px4_channel_word(0x6100, 11) == (12, 1500)
    assert dsm_stream.px4_channel_word(0xE100, 11)[0] == 16  # phase bit adds 4


@given(st.dictionaries(st.integers(0, 11), st.integers(0, 2047), min_size=1, max_size=14),
       st.sampled_from([DsmFormat.DSM2_2048_11MS, DsmFormat.DSMX_2048_22MS]))
def test_encode_decode_round_trip_11bit(counts: dict[int, int], fmt: DsmFormat) -> None:
    merged: dict[int, int] = {}
    for frame in dsm.encode_frames(counts, fmt):
        merged.update(dsm.decode_frame(frame, 11).channels)
    assert merged == counts


@given(st.binary(min_size=16, max_size=16), st.sampled_from([10, 11]))
def test_decode_frame_never_fails_otherwise(frame: bytes, bits: int) -> None:
    try:
        decoded = dsm.decode_frame(frame, bits)
    except DsmFrameError as exc:
        assert "twice" in str(exc)
        return
    assert all(0 <= v <= 2047 for v in decoded.channels.values())


@settings(deadline=None)  # timing-free: the machine is shared
@given(st.binary(max_size=400), st.floats(0, 1e7))
def test_stream_decoder_survives_any_bytes(data: bytes, start_us: float) -> None:
    decoder = DsmStreamDecoder()
    for result in decoder.feed_bytes(data, start_us, byte_time_us=3000.0):
        assert all(903 <= v <= 2097 for v in result.values_us)


# --- firmware mappings -----------------------------------------------------------------------

@pytest.mark.parametrize(("mapping", "bits", "count", "us"), [
    (PX4, 11, 1024, 1500), (PX4, 11, 0, 903), (PX4, 11, 2047, 2096), (PX4, 11, 342, 1102),
    (PX4, 11, 1706, 1898), (PX4, 10, 512, 1500), (PX4, 10, 1023, 2096),
    (ARDUPILOT, 11, 1024, 1500), (ARDUPILOT, 11, 0, 898), (ARDUPILOT, 11, 2047, 2101),
    (ARDUPILOT, 11, 1023, 1500), (ARDUPILOT, 11, 1021, 1499), (ARDUPILOT, 10, 512, 1500),
    (BETAFLIGHT, 11, 1024, 1500), (BETAFLIGHT, 11, 1023, 1499), (BETAFLIGHT, 11, 0, 988),
    (BETAFLIGHT, 10, 512, 1500), (BETAFLIGHT, 10, 1023, 2011),
])
def test_firmware_formulas(mapping: dsm.FirmwareMapping, bits: int, count: int,
                           us: int) -> None:
    assert mapping.to_us(count, bits) == us


@pytest.mark.parametrize("name", sorted(FIRMWARE_MAPPINGS))
@pytest.mark.parametrize("bits", [10, 11])
@settings(deadline=None, max_examples=50)
@given(us=st.floats(800.0, 2200.0))
def test_to_count_picks_the_nearest_count(name: str, bits: int, us: float) -> None:
    mapping = FIRMWARE_MAPPINGS[name]
    count = mapping.to_count(us, bits)
    best = min(abs(mapping.to_us(c, bits) - us) for c in range(1 << bits))
    assert abs(mapping.to_us(count, bits) - us) == best


def test_mapping_errors() -> None:
    with pytest.raises(ValueError, match="not finite"):
        PX4.to_count(float("nan"))
    with pytest.raises(DsmFrameError, match="10 or 11"):
        PX4.to_us(5, bits=9)
    with pytest.raises(ValueError, match="no count->us formula"):
        dsm.FirmwareMapping("spektrum", "")
    with pytest.raises(DsmFrameError, match="unknown DSM format"):
        DsmFormat.from_name("dsm3")
    assert DsmFormat.from_system(0x12) is DsmFormat.DSM2_2048_11MS
    assert DsmFormat.from_system(0x77) is None


# --- the PX4-style stream decoder on the real receiver captures ------------------------------

def _capture(name: str) -> list[dsm_stream.CapturedByte]:
    try:
        path = require_shared_data("px4-dsm", name)
    except DataNotFoundError as exc:
        pytest.skip(str(exc))
    return dsm_stream.read_capture(path, skip_lines=20)  # PX4's test trashes the first 20 lines


@pytest.mark.realdata
@pytest.mark.parametrize(("name", "channels", "drops", "chan0", "results", "first"), [
    ("dsm_x_data.txt", 10, 2, 1500, 27,
     (1500, 1500, 1109, 1500, 1898, 1898, 1898, 1500, 1500, 1500)),
    ("dsm_x_dx9_px4_binding_data.txt", 16, 1, 1499, 211,
     (1499, 1499, 1104, 1499, 1102, 1500, 1898, 1557, 1898, 1500, 1500, 1500, 1500, 1500,
      1500, 1500)),
])
def test_stream_decoder_reproduces_px4_on_real_captures(
        name: str, channels: int, drops: int, chan0: int, results: int,
        first: tuple[int, ...]) -> None:
    data = _capture(name)
    decoder = DsmStreamDecoder()
    got = []
    for fed, item in enumerate(data):
        result = decoder.feed(item.value, dsm_stream.px4_time_us(item.time_s))
        if result is None:
            continue
        got.append(result)
        assert abs(result.values_us[0] - chan0) < 30  # PX4's per-result check
        if fed > 16 * 20:
            assert len(result.values_us) == channels
    assert decoder.channel_count == channels
    assert decoder.drops == drops
    assert decoder.bits == 11 or name == "dsm_x_data.txt"  # that one ends out of sync
    assert len(got) == results
    assert got[0].values_us == first


@pytest.mark.realdata
def test_damaged_frames_in_the_10ch_capture_are_counted_once() -> None:
    decoder, results = dsm_stream.decode_capture(_capture("dsm_x_data.txt"))
    # the second drop is the damaged 14-byte frame at 9.909878 s (+2 bytes of the next)
    assert results[-1].time_us == pytest.approx(9.900184e6, abs=2)
    assert results[-1].drops == 1 and decoder.drops == 2


def test_capture_reader_errors(tmp_path) -> None:
    bad = tmp_path / "bad.txt"
    bad.write_text("Time [s],Value,Parity Error,Framing Error\n0.1,0x1FF,,\n")
    with pytest.raises(DsmFrameError, match="out of range"):
        dsm_stream.read_capture(bad)
    bad.write_text("0.1,zz,,\n")
    with pytest.raises(DsmFrameError, match="not 'time,value'"):
        dsm_stream.read_capture(bad)


@pytest.mark.parametrize("fmt", [DsmFormat.DSM2_1024_22MS, DsmFormat.DSM2_2048_11MS])
@pytest.mark.parametrize("channel_count", [7, 10])
def test_own_frames_decode_like_px4_would(fmt: DsmFormat, channel_count: int) -> None:
    """Frames as the bridge builds them (full slots), sent at the format's period over
    115200 baud, decode through the PX4-style stream decoder to the PX4 microseconds."""
    counts = {ch: (97 * ch + 300) % fmt.max_count for ch in range(channel_count)}
    frames = dsm.encode_frames(counts, fmt, fill=True)
    stream = dsm_stream.serial_schedule((frames[k % len(frames)] for k in range(80)),
                                 fmt.period_s, start_s=0.5)
    decoder, results = dsm_stream.decode_capture(stream)
    assert results, "no result decoded"
    assert decoder.drops == 1  # PX4's lock-time artefact, nothing else
    assert decoder.bits == fmt.bits
    expected = tuple(PX4.to_us(counts[ch], fmt.bits) for ch in range(channel_count))
    assert results[-1].spektrum_us == expected
