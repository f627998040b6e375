"""The AK80-9 CAN codec and the bridge wire protocol: golden vectors derived from the protocol
by hand, round trips, and property-based fuzzing (any bytes: a value or a clean error)."""

from __future__ import annotations

import contextlib
import math
import re
import struct
import zlib
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from exotwin.backends import ak80
from exotwin.backends.ak80 import (
    ENTER_MOTOR_MODE,
    FIRMWARES,
    SPECIAL_FRAMES,
    MitCommand,
    ProtocolError,
    float_to_uint,
    pack_command,
    pack_command_v3,
    pack_reply,
    pack_servo_reply_v3,
    params_for,
    uint_to_float,
    unpack_command,
    unpack_command_v3,
    unpack_reply,
    unpack_servo_reply_v3,
)
from exotwin.backends.bridge_protocol import (
    HEADER,
    CommandPayload,
    FrameParser,
    FrameType,
    SensorPayload,
    decode_frame,
    encode_frame,
)
from exotwin.errors import ConfigError

LEGACY = FIRMWARES["legacy"]
SETTINGS = settings(max_examples=300, deadline=None, derandomize=True)


# -- golden vectors, worked by hand from the reference's packing rules -------------------------
def test_torque_only_zero_command_golden() -> None:
    # p=0 -> int(12.5*65535/25)=32767=0x7FFF; v=0 -> int(50*4095/100)=2047=0x7FF; kp=kd=0;
    # t=0 -> int(18*4095/36)=2047=0x7FF
    assert pack_command(MitCommand(), LEGACY).hex() == "7fff7ff0000007ff"


def test_torque_9nm_position_1rad_golden() -> None:
    # p=1 -> int(13.5*65535/25)=35388=0x8A3C; t=9 -> int(27*4095/36)=3071=0xBFF
    assert pack_command(MitCommand(position_rad=1.0, torque_nm=9.0), LEGACY).hex() == "8a3c7ff000000bff"


def test_gains_golden_and_v3_kp_first_layout() -> None:
    cmd = MitCommand(kp=500.0, kd=5.0)  # both full scale: 0xFFF
    # kp = kd = 0xFFF: b3 = 0xF0 | 0xF, b4 = 0xFF, b5 = 0xFF, b6 = 0xF0 | (t >> 8 = 7)
    assert pack_command(cmd, LEGACY).hex() == "7fff7ffffffff7ff"
    v3 = pack_command_v3(MitCommand(kp=500.0, kd=0.0, torque_nm=0.0), FIRMWARES["v3"])
    assert v3[:3].hex() == "fff000" and v3[3:5].hex() == "7fff"


def test_reply_golden_decode() -> None:
    # id 1, p16=0x8000 (+0.0002 rad), v12=0x7FF, i12=0x800, temp 40, error 0
    r = unpack_reply(bytes.fromhex("0180007ff8002800"), LEGACY)
    assert r.motor_id == 1 and r.angle_rad == pytest.approx(25 / 65535 * 32768 - 12.5)
    assert r.velocity_rad_s == pytest.approx(2047 * 100 / 4095 - 50)
    assert r.torque_nm == pytest.approx(2048 * 36 / 4095 - 18)
    assert r.temperature_c == 40 and r.error_code == 0
    hot = unpack_reply(bytes.fromhex("0180007ff8002800"), params_for("legacy", temperature_offset_c=40))
    assert hot.temperature_c == 0  # the +40 offset firmware: room temperature, not 40 C


def test_six_byte_reply_has_no_temperature() -> None:
    r = unpack_reply(bytes.fromhex("0280007ff800"), LEGACY)
    assert r.motor_id == 2 and math.isnan(r.temperature_c) and r.error_code == 0


def test_v3_servo_feedback_units() -> None:
    arb, data = pack_servo_reply_v3(3, math.radians(90.0), 0.0, 0.0, 31.0, 1)
    assert arb == 0x2903
    assert struct.unpack(">h", data[:2])[0] == 900  # 0.1 deg per LSB
    r = unpack_servo_reply_v3(arb, data)
    assert r.motor_id == 3 and r.angle_rad == pytest.approx(math.pi / 2) and r.error == "over-temperature"
    # 10 ERPM per LSB, 21 pole pairs, 9:1: 1 LSB = 10/21/9 rpm at the output
    one = unpack_servo_reply_v3(arb, struct.pack(">hhhbB", 0, 1, 0, 0, 0))
    assert one.velocity_rad_s == pytest.approx(10 / 21 / 9 * 2 * math.pi / 60)


def test_velocity_range_is_a_per_firmware_parameter() -> None:
    cmd = MitCommand(velocity_rad_s=20.0)
    for fw, vmax in (("legacy", 50.0), ("v1.1", 22.5), ("v2.0", 25.64)):
        p = params_for(fw)
        assert p.v_max_rad_s == vmax
        assert unpack_command(pack_command(cmd, p), p).velocity_rad_s == pytest.approx(20.0, abs=2 * vmax / 4095)
    with pytest.raises(ConfigError, match="unknown AK80-9 firmware"):
        params_for("v9")


def test_torque_only_commands_never_look_like_special_frames() -> None:
    for i in range(-1800, 1801):
        assert pack_command(MitCommand(torque_nm=i / 100), LEGACY) not in SPECIAL_FRAMES
    assert ENTER_MOTOR_MODE.hex() == "fffffffffffffffc"


def test_non_finite_values_are_refused_not_packed() -> None:
    with pytest.raises(ProtocolError, match="non-finite"):
        pack_command(MitCommand(torque_nm=float("nan")), LEGACY)


# -- properties --------------------------------------------------------------------------------
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@SETTINGS
@given(p=finite, v=finite, kp=finite, kd=finite, t=finite, fw=st.sampled_from(["legacy", "v1.1", "v2.0", "v3"]))
def test_command_round_trip_within_one_lsb_after_clamping(p, v, kp, kd, t, fw) -> None:
    par = params_for(fw)
    cmd = MitCommand(p, v, kp, kd, t)
    enc, dec = (pack_command_v3, unpack_command_v3) if fw == "v3" else (pack_command, unpack_command)
    data = enc(cmd, par)
    assert len(data) == 8
    if data in SPECIAL_FRAMES:
        return  # the all-max corner collides with special frames (documented; never sent torque-only)
    out = dec(data, par)
    for x, y, lo, hi, bits in (
        (p, out.position_rad, -par.p_max_rad, par.p_max_rad, 16),
        (v, out.velocity_rad_s, -par.v_max_rad_s, par.v_max_rad_s, 12),
        (kp, out.kp, 0.0, par.kp_max, 12),
        (kd, out.kd, 0.0, par.kd_max, 12),
        (t, out.torque_nm, -par.t_max_nm, par.t_max_nm, 12),
    ):
        lsb = (hi - lo) / ((1 << bits) - 1)
        assert abs(min(max(x, lo), hi) - y) <= lsb * (1 + 1e-9)


@SETTINGS
@given(x=st.floats(-18, 18), bits=st.sampled_from([12, 16]))
def test_other_drivers_2_pow_bits_scaling_decodes_within_one_lsb(x, bits) -> None:
    lo, hi = -18.0, 18.0
    other = min(int((x - lo) * (1 << bits) / (hi - lo)), (1 << bits) - 1)
    assert abs(uint_to_float(other, lo, hi, bits) - x) <= 2 * (hi - lo) / ((1 << bits) - 1)
    assert abs(float_to_uint(x, lo, hi, bits) - other) <= 1


@SETTINGS
@given(mid=st.integers(1, 127), q=st.floats(-12.5, 12.5), v=st.floats(-50, 50), t=st.floats(-18, 18),
       temp=st.integers(0, 120), err=st.integers(0, 6))  # fmt: skip
def test_reply_round_trip(mid, q, v, t, temp, err) -> None:
    r = unpack_reply(pack_reply(mid, q, v, t, temp, err, LEGACY), LEGACY)
    assert (r.motor_id, r.temperature_c, r.error_code) == (mid, temp, err)
    assert abs(r.angle_rad - q) <= 25 / 65535 and abs(r.velocity_rad_s - v) <= 100 / 4095
    assert abs(r.torque_nm - t) <= 36 / 4095


@SETTINGS
@given(data=st.binary(max_size=16), arb=st.integers(0, 0x1FFFFFFF))
def test_any_bytes_give_a_value_or_a_clean_error(data, arb) -> None:
    for fn in (
        lambda: unpack_reply(data, LEGACY),
        lambda: unpack_command(data, LEGACY),
        lambda: unpack_command_v3(data),
        lambda: unpack_servo_reply_v3(arb, data),
        lambda: decode_frame(data),
    ):
        with contextlib.suppress(ProtocolError):
            fn()


# -- the bridge protocol -----------------------------------------------------------------------
def _sensor(k: float = 1.0) -> SensorPayload:
    return SensorPayload(
        tuple(float(i) * k for i in range(9)),
        tuple(-float(i) for i in range(9)),
        (0.1, 0.2),
        (1.0, -1.0),
        (0.5, 0.25),
        (30.0, 31.0),
        (0, 5),
        3,
        1000,
        2000,
    )


def test_frame_layout_golden() -> None:
    f = encode_frame(FrameType.HEARTBEAT, 7, 123456)
    assert f[:4] == b"EXOT" and f[4] == 1 and f[5] == 3 and f[6:8] == b"\x00\x00"
    assert struct.unpack("<I", f[8:12])[0] == 7 and struct.unpack("<Q", f[12:20])[0] == 123456
    assert struct.unpack("<I", f[20:24])[0] == zlib.crc32(f[:20]) and len(f) == 24
    doc = (Path(__file__).resolve().parents[1] / "docs" / "protocol.md").read_text()
    assert f.hex(" ") in doc, "docs/protocol.md's example frame is out of date"
    assert len(encode_frame(FrameType.SENSOR, 1, 0, _sensor())) == 20 + 116 + 4
    assert len(encode_frame(FrameType.COMMAND, 1, 0, CommandPayload((1.0, 2.0)))) == 20 + 16 + 4


def test_decode_rejects_bad_crc_version_and_length_cleanly() -> None:
    good = bytearray(encode_frame(FrameType.COMMAND, 1, 5, CommandPayload((1.5, -2.0), 9)))
    f = decode_frame(bytes(good))
    assert isinstance(f.payload, CommandPayload) and f.payload.torque_nm == (1.5, -2.0) and f.payload.ack_sequence == 9
    bad = bytearray(good)
    bad[25] ^= 1
    with pytest.raises(ProtocolError, match="CRC"):
        decode_frame(bytes(bad))
    other = bytearray(good)
    other[4] = 2
    with pytest.raises(ProtocolError, match="version 2"):
        decode_frame(bytes(other))
    with pytest.raises(ProtocolError, match="too short"):
        decode_frame(bytes(good[:10]))


def test_parser_resynchronises_after_garbage_and_bad_crc() -> None:
    a = encode_frame(FrameType.SENSOR, 1, 0, _sensor())
    b = bytearray(encode_frame(FrameType.SENSOR, 2, 0, _sensor(2.0)))
    b[-1] ^= 0xFF
    c = encode_frame(FrameType.HEARTBEAT, 3, 0)
    frames, errors = FrameParser().feed(b"junk" + a + bytes(b) + b"EX" + c)
    assert [f.sequence for f in frames] == [1, 3]
    assert any("CRC" in e for e in errors) and any("discarded" in e for e in errors)


@SETTINGS
@given(cuts=st.lists(st.integers(0, 400), max_size=8), noise=st.binary(max_size=40))
def test_parser_any_split_gives_the_same_frames(cuts, noise) -> None:
    stream = b"".join(encode_frame(FrameType.SENSOR, i, i * 10, _sensor(i)) for i in range(3))
    data = noise.replace(b"EXOT", b"") + stream
    parser = FrameParser()
    frames = []
    last = 0
    for c in [*sorted({min(c, len(data)) for c in cuts}), len(data)]:
        got, _ = parser.feed(data[last:c])
        frames += got
        last = c
    assert [f.sequence for f in frames] == [0, 1, 2]
    assert frames[2].payload == SensorPayload.unpack(_sensor(2).pack())  # float32 on the wire


@SETTINGS
@given(data=st.binary(max_size=300))
def test_parser_never_crashes_on_any_bytes(data) -> None:
    frames, errors = FrameParser().feed(b"EXOT\x01" + data)
    assert isinstance(frames, list) and isinstance(errors, list)


def test_firmware_header_matches_the_python_protocol() -> None:
    header = (Path(__file__).resolve().parents[1] / "firmware" / "exotwin_bridge.h").read_text()

    def define(name: str) -> int:
        m = re.search(rf"#define\s+{name}\s+\(?(0x[0-9A-Fa-f]+|\d+)", header)
        assert m, f"{name} missing from firmware/exotwin_bridge.h"
        return int(m.group(1), 0)

    assert define("EXOTWIN_MAGIC") == struct.unpack("<I", b"EXOT")[0]
    assert define("EXOTWIN_VERSION") == 1
    assert define("EXOTWIN_HEADER_SIZE") == HEADER.size
    assert define("EXOTWIN_SENSOR_PAYLOAD_SIZE") == SensorPayload.STRUCT.size
    assert define("EXOTWIN_COMMAND_PAYLOAD_SIZE") == CommandPayload.STRUCT.size
    assert define("EXOTWIN_TYPE_SENSOR") == FrameType.SENSOR and define("EXOTWIN_TYPE_COMMAND") == FrameType.COMMAND
    assert "exotwin_crc32" in header
    assert ak80.V3_FEEDBACK_BASE == 0x2900


def test_firmware_header_compiles_and_writes_the_same_bytes(tmp_path) -> None:
    """gcc compiles firmware/exotwin_bridge.h; its encoder's frames equal the Python encoder's,
    and its checker accepts Python frames and rejects a flipped bit."""
    import shutil
    import subprocess

    gcc = shutil.which("gcc") or shutil.which("cc")
    assert gcc, "a C compiler is needed (the estimator's C kernel needs one too)"
    root = Path(__file__).resolve().parents[1]
    src = tmp_path / "t.c"
    src.write_text(
        '#include "exotwin_bridge.h"\n#include <stdio.h>\n'
        "int main(void){ exotwin_command_t c = {{1.5f, -2.0f}, 9u, EXOTWIN_CMD_ENABLE, 0};\n"
        "uint8_t buf[64]; size_t n = exotwin_encode(buf, EXOTWIN_TYPE_COMMAND, 7u, 123456ull, &c, sizeof c);\n"
        'for (size_t i = 0; i < n; ++i) printf("%02x", buf[i]);\n'
        'int ok = exotwin_check(buf, n); buf[25] ^= 1; printf(" %d %d\\n", ok, exotwin_check(buf, n)); return 0; }\n'
    )
    exe = tmp_path / "t"
    subprocess.run(
        [gcc, "-std=c99", "-Wall", "-Werror", "-I", str(root / "firmware"), str(src), "-o", str(exe)], check=True
    )
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split()
    py = encode_frame(FrameType.COMMAND, 7, 123456, CommandPayload((1.5, -2.0), 9))
    assert out[0] == py.hex()
    assert out[1:] == ["0", "-5"]
