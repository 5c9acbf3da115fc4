"""Protocol 2.0 layer against the ROBOTIS e-Manual's worked examples and dynamixel-sdk.

Every vector below is copied from the e-Manual page "DYNAMIXEL Protocol 2.0"
(emanual.robotis.com/docs/en/dxl/protocol2/, Instruction Details examples).
"""

from __future__ import annotations

import pytest
from dynamixel_sdk import Protocol2PacketHandler

from hexapod_driver import protocol as p


def hexbytes(text: str) -> bytes:
    return bytes(int(b, 16) for b in text.split())


#: (description, full packet) pairs from the e-Manual.
EMANUAL_PACKETS = [
    ('ping ID 1', 'FF FF FD 00 01 03 00 01 19 4E'),
    ('ping status ID 1, model 1030, fw 38', 'FF FF FD 00 01 07 00 55 00 06 04 26 65 5D'),
    ('ping status ID 2', 'FF FF FD 00 02 07 00 55 00 06 04 26 6F 6D'),
    ('broadcast ping', 'FF FF FD 00 FE 03 00 01 31 42'),
    ('read Present Position ID 1', 'FF FF FD 00 01 07 00 02 84 00 04 00 1D 15'),
    ('read status 166', 'FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0'),
    ('write Goal Position 512', 'FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89'),
    ('empty status', 'FF FF FD 00 01 04 00 55 00 A1 0C'),
    ('reg write', 'FF FF FD 00 01 09 00 04 68 00 C8 00 00 00 AE 8E'),
    ('action', 'FF FF FD 00 01 03 00 05 02 CE'),
    ('reboot', 'FF FF FD 00 01 03 00 08 2F 4E'),
    ('sync read IDs 1, 2', 'FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA'),
    ('sync read status ID 2', 'FF FF FD 00 02 08 00 55 00 1F 08 00 00 BA BE'),
    ('sync write', 'FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00 82 87'),
    ('bulk read', 'FF FF FD 00 FE 0D 00 92 01 90 00 02 00 02 92 00 01 00 1A 05'),
    ('bulk read status ID 1', 'FF FF FD 00 01 06 00 55 00 77 00 C3 69'),
    ('fast sync read IDs 3, 7, 4',
     'FF FF FD 00 FE 0A 00 8A 84 00 04 00 03 07 04 20 F2'),
]


@pytest.mark.parametrize(('what', 'packet'), EMANUAL_PACKETS, ids=[w for w, _ in EMANUAL_PACKETS])
def test_crc_matches_emanual_examples(what: str, packet: str) -> None:
    data = hexbytes(packet)
    crc = data[-2] | (data[-1] << 8)
    assert p.crc16(data[:-2]) == crc
    # and the SDK's own table agrees
    assert Protocol2PacketHandler().updateCRC(0, list(data[:-2]), len(data) - 2) == crc
    parsed = p.parse_packet(data)
    assert parsed.id == data[4]


def test_builders_reproduce_emanual_instruction_packets() -> None:
    assert p.build_instruction(1, p.Instruction.PING) == hexbytes(EMANUAL_PACKETS[0][1])
    assert p.build_instruction(1, p.Instruction.READ, bytes([0x84, 0, 4, 0])) == hexbytes(
        'FF FF FD 00 01 07 00 02 84 00 04 00 1D 15')
    assert p.build_instruction(1, p.Instruction.WRITE, bytes([0x74, 0, 0, 2, 0, 0])) == (
        hexbytes('FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89'))
    sync_write = bytes([0x74, 0, 4, 0, 1, 0x96, 0, 0, 0, 2, 0xAA, 0, 0, 0])
    assert p.build_instruction(p.BROADCAST_ID, p.Instruction.SYNC_WRITE, sync_write) == (
        hexbytes(EMANUAL_PACKETS[13][1]))


def test_status_builder_and_parser_agree_with_emanual() -> None:
    assert p.build_status(1, 0, bytes([0x06, 0x04, 0x26])) == hexbytes(EMANUAL_PACKETS[1][1])
    status = p.parse_packet(hexbytes('FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0'))
    assert status.is_status and status.error == 0
    assert p.X_SERIES['present_position'].decode(status.params) == 166


def test_fast_sync_status_matches_emanual_example() -> None:
    """Running CRC per device block, packet CRC last (e-Manual, Fast Sync Read 0x8A)."""
    expected = hexbytes(
        'FF FF FD 00 FE 19 00 55 '
        '00 03 A6 00 00 00 84 08 '
        '00 07 1F 08 00 00 16 CA '
        '00 04 FF 03 00 00 D1 9E')
    blocks = [(3, 0, (166).to_bytes(4, 'little')), (7, 0, (2079).to_bytes(4, 'little')),
              (4, 0, (1023).to_bytes(4, 'little'))]
    assert p.build_fast_sync_status(blocks) == expected
    packet = p.parse_packet(expected)
    assert packet.id == p.BROADCAST_ID and packet.error == 0
    # what the SDK's fastSyncReadRx returns starts at the first error byte
    decoded = p.parse_fast_sync_payload(expected[8:], [3, 7, 4], 4)
    assert {i: int.from_bytes(d, 'little') for i, (_, d) in decoded.items()} == {
        3: 166, 7: 2079, 4: 1023}


def test_fast_sync_payload_rejects_wrong_ids_and_sizes() -> None:
    payload = p.build_fast_sync_status([(1, 0, b'\x00\x00'), (2, 0, b'\x00\x00')])[8:]
    with pytest.raises(p.FramingError, match='carries ID 2, expected 3'):
        p.parse_fast_sync_payload(payload, [1, 3], 2)
    with pytest.raises(p.FramingError, match='bytes'):
        p.parse_fast_sync_payload(payload[:-1], [1, 2], 2)


def test_byte_stuffing_follows_the_emanual_rule() -> None:
    params = bytes([0xFF, 0xFF, 0xFD, 0x01])
    packet = p.build_instruction(1, p.Instruction.WRITE, bytes([0x74, 0x00]) + params)
    assert b'\xff\xff\xfd\xfd\x01' in packet  # the stuffed 0xFD
    assert packet[5] | (packet[6] << 8) == 3 + 2 + len(params) + 1  # length counts it
    assert p.parse_packet(packet).params == bytes([0x74, 0x00]) + params
    # the SDK stuffs the same way
    sdk = Protocol2PacketHandler()
    raw = [0] * 7 + [p.Instruction.WRITE, 0x74, 0x00] + list(params) + [0, 0]
    raw[5], raw[6] = 3 + 2 + len(params), 0
    stuffed = sdk.addStuffing(raw)
    assert bytes(stuffed[7:-2]) == packet[7:-2]


def test_sdk_transmits_exactly_our_packets() -> None:
    """The SDK's txPacket output equals build_instruction, so the emulator parses it."""
    class CapturePort:
        is_using = False

        def __init__(self) -> None:
            self.sent = b''

        def clearPort(self) -> None:  # noqa: N802 (SDK port API)
            pass

        def writePort(self, packet) -> int:  # noqa: N802
            self.sent = bytes(packet)
            return len(packet)

    port = CapturePort()
    sdk = Protocol2PacketHandler()
    sdk.write4ByteTxOnly(port, 7, 116, 0x01FFFFFD)
    assert p.parse_packet(port.sent) == p.Packet(7, p.Instruction.WRITE,
                                                 bytes([116, 0, 0xFD, 0xFF, 0xFF, 0x01]))
    assert port.sent == p.build_instruction(7, p.Instruction.WRITE,
                                            bytes([116, 0, 0xFD, 0xFF, 0xFF, 0x01]))


@pytest.mark.parametrize(('data', 'error'), [
    (hexbytes('FF FF FD 00 01 03 00 01 19 4F'), p.CrcError),
    (hexbytes('FF FF FD 01 01 03 00 01 19 4E'), p.FramingError),
    (hexbytes('FF FF FD 00 FD 03 00 01 19 4E'), p.FramingError),
    (hexbytes('FF FF FD 00 01 02 00 01 19'), p.FramingError),
    (hexbytes('FF FF FD 00 01 03 00 01 19'), p.IncompletePacketError),
    (hexbytes('FF FF'), p.IncompletePacketError),
    (hexbytes('FF FF FD 00 01 03 00 01 19 4E 00'), p.FramingError),
    (hexbytes('00 FF FD 00 01 03 00 01 19 4E'), p.FramingError),
    (hexbytes('FF FF FD 00 01 FF 0F 01 19 4E'), p.FramingError),
])
def test_parse_rejects_bad_packets_with_typed_errors(data: bytes, error: type) -> None:
    with pytest.raises(error):
        p.parse_packet(data)


def test_split_stream_skips_garbage_and_keeps_partial_tail() -> None:
    ping = p.build_instruction(1, p.Instruction.PING)
    read = p.build_instruction(2, p.Instruction.READ, bytes([132, 0, 4, 0]))
    bad = bytearray(ping)
    bad[-1] ^= 0x01
    stream = b'\x00\x13' + ping + bytes(bad) + read + read[:5]
    packets, consumed, rejected = p.split_stream(stream)
    assert [pk.id for pk in packets] == [1, 2]
    assert rejected == 1
    assert stream[consumed:] == read[:5]


def test_hardware_error_bits_are_named() -> None:
    assert p.decode_hardware_error(0x20) == ['overload error']
    assert p.decode_hardware_error(0x25) == ['input voltage error', 'overheating error',
                                             'overload error']
    assert p.decode_hardware_error(0x42) == ['unknown bits 0x42']
    assert p.describe_status_error(0x87) == 'access error, alert (hardware error)'
    assert p.describe_status_error(0) == 'ok'


def test_control_table_matches_design_addresses() -> None:
    """docs/design.md §8 addresses and sizes."""
    table = {name: (item.address, item.size) for name, item in p.X_SERIES.items()}
    assert table['operating_mode'] == (11, 1)
    assert table['return_delay_time'] == (9, 1)
    assert table['current_limit'] == (38, 2)
    assert table['shutdown'] == (63, 1)
    assert table['torque_enable'] == (64, 1)
    assert table['hardware_error_status'] == (70, 1)
    assert table['bus_watchdog'] == (98, 1)
    assert table['goal_current'] == (102, 2)
    assert table['goal_position'] == (116, 4)
    assert table['present_current'] == (126, 2)
    assert table['present_velocity'] == (128, 4)
    assert table['present_position'] == (132, 4)
    assert (p.STATE_BLOCK_ADDRESS, p.STATE_BLOCK_LENGTH) == (126, 10)


def test_signed_items_round_trip_and_overflow() -> None:
    current = p.X_SERIES['goal_current']
    assert current.encode(-1) == b'\xff\xff'
    assert current.decode(b'\x00\x80') == -32768
    assert p.X_SERIES['bus_watchdog'].decode(b'\xff') == -1
    with pytest.raises(OverflowError):
        current.encode(40000)
    with pytest.raises(p.FramingError):
        current.decode(b'\x00')
    block = (-5).to_bytes(2, 'little', signed=True) + (7).to_bytes(4, 'little') + (
        3000).to_bytes(4, 'little')
    assert p.decode_state_block(block) == (-5, 7, 3000)
