"""sail_bringup.nmea_log writes a scripted round as a noisy 10 Hz NMEA log that nmea_node's parser reads."""

from sail_boat.core.nmea import NmeaConfig, parse_line
from sail_bringup.nmea_log import main


def test_a_round_is_written_as_nmea_sentences(tmp_path):
    path = tmp_path / "round.nmea"
    assert main([str(path)]) == 0
    lines = path.read_text(encoding="ascii").splitlines()
    fixes = [line for line in lines if line.startswith("$GPGGA")]
    assert len(lines) % 4 == 0 and len(fixes) > 0.9 * len(lines) / 4  # an epoch of four lines, few fixes lost
    parsed = parse_line(fixes[-1], NmeaConfig())
    assert parsed.fault is None and parsed.readings
