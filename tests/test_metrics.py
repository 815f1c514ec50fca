import os

import pytest

from sumo_svo.metrics import CsvLog, MetricsWriteError, read_metadata, read_rows

COLS = ["episode", "scenario", "success"]


def test_header_once_rows_flushed_and_metadata(tmp_path):  # M1
    path = tmp_path / "m.csv"
    log = CsvLog(path, COLS, {"seed": 3})
    for k in range(3):
        log.write({"episode": k, "scenario": "merge", "success": 0.1 * k})
        assert len(read_rows(path)) == k + 1  # readable from another handle right away
    log.close()
    assert read_metadata(path)["seed"] == 3
    assert [r["episode"] for r in read_rows(path)] == ["0", "1", "2"]
    assert path.read_text().count("episode,scenario,success") == 1


def test_missing_column_is_an_error(tmp_path):
    with CsvLog(tmp_path / "m.csv", COLS, {}) as log, pytest.raises(KeyError, match="success"):
        log.write({"episode": 0, "scenario": "x"})


def test_resume_drops_a_half_written_line(tmp_path):  # M3
    path = tmp_path / "m.csv"
    with CsvLog(path, COLS, {}) as log:
        log.write({"episode": 0, "scenario": "a", "success": 1.0})
    with open(path, "a") as fh:
        fh.write("1,a,0.")  # interrupted mid-row
    log = CsvLog(path, COLS, {}, resume=True)
    assert log.dropped_partial
    log.write({"episode": 1, "scenario": "a", "success": 0.5})
    log.close()
    assert [(r["episode"], r["success"]) for r in read_rows(path)] == [("0", "1.0"), ("1", "0.5")]


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs Linux /dev/full")
def test_disk_full_is_reported(tmp_path):  # M2
    with pytest.raises(MetricsWriteError, match="No space left"):
        CsvLog("/dev/full", COLS, {})


def test_commas_and_non_ascii_are_quoted(tmp_path):  # M5
    path = tmp_path / "m.csv"
    with CsvLog(path, COLS, {}) as log:
        log.write({"episode": 0, "scenario": "Kreuzung, Köln \"Ost\"", "success": 1.0})
    assert read_rows(path)[0]["scenario"] == 'Kreuzung, Köln "Ost"'


def test_resume_under_a_wider_header_migrates_the_old_rows(tmp_path):
    path = tmp_path / "m.csv"
    with CsvLog(path, ["a", "b"], {"v": 1}) as log:
        log.write({"a": 1, "b": 2})
    with CsvLog(path, ["a", "x", "b"], {"v": 1}, resume=True) as log:  # a column added since
        log.write({"a": 3, "x": "new", "b": 4})
    assert read_rows(path) == [{"a": "1", "x": "", "b": "2"}, {"a": "3", "x": "new", "b": "4"}]
    assert read_metadata(path) == {"v": 1}
    with pytest.raises(MetricsWriteError, match=r"columns \['x'\] that this version does not write"):
        CsvLog(path, ["a", "b"], {"v": 1}, resume=True)
