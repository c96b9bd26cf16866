"""Text exports as DAQs write them: layouts, time columns, dropouts, and each malformed input as exit 2."""

import errno
import os

import numpy as np
import pytest
from measured_helpers import raw_export, short_export, stop_after_first_block

from trainbridge_ros.measured.bags import read_strain
from trainbridge_ros.measured.delimited import DelimitedReader, read_delimited
from trainbridge_ros.measured.recording import MeasuredDataError
from trainbridge_ros.measured.textlayout import SNIFF_LINES
from trainbridge_ros.measured.units import Bridge, ChannelUnit
from trainbridge_ros.tools import import_strain

T = np.arange(5) * 0.001
UE = np.array([[1534.2, 1948.1], [1534.5, 1948.3], [1534.9, 1948.0], [1535.1, 1947.7], [1534.4, 1948.2]])


def test_decimal_comma_semicolon_with_unit_row_and_offsets(tmp_path):
    p = raw_export(tmp_path / "catman.csv", T, UE, header="Zeit;SG1;SG2", unit_row="s;µm/m;µm/m",
                   encoding="cp1252", newline="\r\n")
    rec = read_delimited(p, encoding="cp1252")
    assert rec.names == ["SG1", "SG2"]
    assert np.allclose(rec.strain, 1e-6 * UE) and np.allclose(rec.t, T)
    reader = DelimitedReader(p, encoding="cp1252")
    assert reader.layout.decimal == "," and reader.layout.delimiter == ";" and reader.units_in_file == ["µm/m"] * 2


def test_given_decimal_and_delimiter(tmp_path):
    p = raw_export(tmp_path / "x.txt", T, UE, delimiter="\t", header=None)
    rec = read_delimited(p, decimal=",", delimiter="\t")
    assert np.allclose(rec.strain, 1e-6 * UE)


def test_bom_without_header_keeps_the_first_row(tmp_path):
    p = tmp_path / "bom.csv"
    p.write_bytes("\ufeff0.0,1500.5,1800\r\n0.001,1501,1801\r\n0.002,1502,1802\r\n".encode())
    rec = read_delimited(p)
    assert rec.names == ["ch1", "ch2"] and len(rec.t) == 3 and rec.strain[0, 0] == pytest.approx(1500.5e-6)


def test_iso_time_whitespace_and_hash_header(tmp_path):
    p = tmp_path / "ni.txt"
    p.write_text("# NI export\n# channels a b\n2026-12-15T10:00:00.000250 1 2\n2026-12-15T10:00:00.001250 3 4\n"
                 "2026-12-15T10:00:00.002250 5 6\n")
    reader = DelimitedReader(p)
    rec = read_delimited(p)
    assert np.allclose(rec.t, [0, 0.001, 0.002], atol=1e-12) and rec.strain[2, 1] == pytest.approx(6e-6)
    list(reader.blocks())
    assert reader.start_ns % 10**9 == 250_000


@pytest.mark.parametrize("cells", [["15.12.2026 10:00:00,000", "15.12.2026 10:00:00,500", "15.12.2026 10:00:01,000"],
                                   ["2026-12-15 10:00:00.000", "2026-12-15 10:00:00.500", "2026-12-15 10:00:01.000"]])
def test_european_and_iso_date_time_with_a_space(tmp_path, cells):
    p = raw_export(tmp_path / "eu.csv", np.zeros(3), np.ones((3, 2)), decimal=".", time_cells=cells)
    assert np.allclose(read_delimited(p).t, [0, 0.5, 1.0])
    q = tmp_path / "eu.txt"
    q.write_text("".join(f"{c} 1.0\n" for c in cells))
    assert np.allclose(read_delimited(q).t, [0, 0.5, 1.0])


def test_epoch_ns_time(tmp_path):
    p = tmp_path / "ns.csv"
    p.write_text("t,a\n1765792800000000000,1\n1765792800000976562,2\n1765792800001953125,3\n")
    rec = read_delimited(p)
    assert rec.t[1] == pytest.approx(976562e-9, abs=1e-12) and rec.rate_hz == pytest.approx(1024, rel=1e-6)


def test_column_selection_and_dropouts_kept_as_gaps(tmp_path, capsys):
    p = tmp_path / "d.csv"
    p.write_text("t,a,dead,b\n0,1,0,1\n0.1,,0,2\n0.2,NaN,0,3\n0.3,4,0,\n0.4,5,0,5\n")
    rec = read_delimited(p, columns=["a", "b"])
    assert rec.names == ["a", "b"] and np.isnan(rec.strain[1:3, 0]).all() and np.isnan(rec.strain[3, 1])
    out = tmp_path / "bag"
    assert import_strain.main([str(p), "--out", str(out), "--columns", "a,b", "--unit", "microstrain"]) == 0
    assert "a: 2 dropouts in 1 gaps; b: 1 dropouts in 1 gaps" in capsys.readouterr().out
    bag = read_strain(out)
    assert np.isnan(bag.strain[1, 0]) and bag.metadata["dropouts"]["a"] == {"samples": 5, "dropouts": 2, "gaps": 1}


def test_dropouts_across_block_boundaries_count_once(tmp_path):
    p = tmp_path / "d.csv"
    p.write_text("t,a\n" + "".join(f"{k * 0.01:.2f},{'' if 3 <= k <= 6 else 1}\n" for k in range(10)))
    reader = DelimitedReader(p, block_rows=4)
    from trainbridge_ros.measured.textimport import ChannelTally
    tally = ChannelTally()
    for b in reader.blocks():
        tally.add(b.values[:, 0])
    assert (tally.dropouts, tally.gaps) == (4, 1)


@pytest.mark.parametrize("text,line,fragment", [
    ("# only a comment\ntime,a\n", None, "no data row"),
    ("time,a,b\n0.0,1,2\n0.1,1\n", 3, "2 fields where the first data row (line 2) has 3"),
    ("t,a,b\n0,1,2\n0.1,1,2,3\n0.2,1\n", 3, "4 fields where the first data row (line 2) has 3"),  # sizes add up
    ("t a b\n0 1 2\n\n0.1 1 2 3\n0.2 1\n", 4, "4 fields where the first data row (line 2) has 3"),
    ("t,a\n0.0,1\n0.2,1\n0.1,1\n", 4, "does not increase"),
    ("t,a\n0.0,1\n0.1,x\n", 3, "non-numeric"),
    ("t,a\n0.0,1\nnan,2\n0.2,3\n", 3, "not a finite number"),
    ("t,a\n0.0,1\ninf,2\n", 3, "not a finite number"),
    ("t,a\n0,1\n3000000000,2\n", 3, "beyond a ROS stamp"),
    ("t,a\n2026-12-15T10:00:00,1\n15.13.2026 10:00:00,2\n", 3, "not a datetime value"),
])
def test_malformed_input_names_file_and_line(tmp_path, text, line, fragment):
    p = tmp_path / "daq.csv"
    p.write_text(text)
    with pytest.raises(MeasuredDataError) as exc:
        read_delimited(p)
    msg = str(exc.value)
    assert fragment in msg and msg.startswith(f"{p}:{line}" if line else f"{p}:")


def test_ns_time_column_read_as_seconds_is_refused(tmp_path, capsys):
    p = tmp_path / "ns.csv"
    p.write_text("t,a\n1000000000,1\n3200000000000,2\n")  # relative ns spanning 3200 s, read as s
    assert import_strain.main([str(p), "--out", str(tmp_path / "b")]) == 2
    assert "give --time-unit" in capsys.readouterr().err
    assert import_strain.main([str(p), "--out", str(tmp_path / "b"), "--time-unit", "ns"]) == 0
    assert read_strain(tmp_path / "b").t[-1] == pytest.approx(3199.0)


@pytest.mark.parametrize("rows", [1])
def test_one_row_is_refused_by_import(tmp_path, capsys, rows):
    p = tmp_path / "one.csv"
    p.write_text("t,a\n0,100\n")
    assert import_strain.main([str(p), "--out", str(tmp_path / "b")]) == 2
    assert "at least two" in capsys.readouterr().err and not (tmp_path / "b").exists()


def test_wrong_encoding_and_bad_meta_exit_2_naming_the_input(tmp_path, capsys):
    p = raw_export(tmp_path / "c.csv", T, UE, unit_row="s;µm/m;µm/m", encoding="cp1252")
    out = tmp_path / "o" / "bag"
    assert import_strain.main([str(p), "--out", str(out)]) == 2
    assert "give --encoding" in capsys.readouterr().err
    for text, fragment in [("positions_m: 2.5\n", "positions_m: 2.5 is not list"),
                           ("time_column: [1]\n", "time_column: [1] is not int or str"),
                           ("time_column: clock\n", "no column named 'clock'"),
                           ("colour: red\n", "unknown keys ['colour']"), ("- a\n", "a YAML mapping expected")]:
        meta = tmp_path / "m.yaml"
        meta.write_text(text)
        assert import_strain.main([str(p), "--encoding", "cp1252", "--meta", str(meta), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert fragment in err, err
    assert not out.exists() and not list((tmp_path / "o").glob(".import-*"))


def test_time_column_by_name_and_none_with_rate(tmp_path):
    p = tmp_path / "x.csv"
    p.write_text("a,clock,b\n1,0.0,2\n3,0.5,4\n")
    rec = read_delimited(p, time_column="clock")
    assert rec.names == ["a", "b"] and np.allclose(rec.t, [0, 0.5])
    q = tmp_path / "daq.txt"
    q.write_text("% DAQ export\n1.0 2.0\n3.0 4.0\n5.0 6.0\n")
    rec = read_delimited(q, unit="strain", time_column=None, rate_hz=100.0)
    assert np.allclose(rec.t, [0.0, 0.01, 0.02]) and rec.names == ["ch1", "ch2"]


def test_ctrl_c_during_import_exits_130_and_leaves_nothing(tmp_path, monkeypatch, capsys):
    p = short_export(tmp_path / "long.csv")

    def interrupt() -> None:
        raise KeyboardInterrupt

    stop_after_first_block(monkeypatch, interrupt)
    out = tmp_path / "o" / "bag"
    assert import_strain.main([str(p), "--out", str(out)]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert not out.exists() and not list((tmp_path / "o").glob(".import-*"))


def test_a_full_disk_during_import_exits_1_naming_the_bag_and_leaves_nothing(tmp_path, monkeypatch, capsys):
    """Tried on a 300 kB tmpfs: exit 2 (bad input) with only "[Errno 28] No space left on device"; the input was
    fine and the bag is what failed. Nothing is left either way."""
    p = short_export(tmp_path / "long.csv")

    def disk_full() -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    stop_after_first_block(monkeypatch, disk_full)
    out = tmp_path / "o" / "bag"
    assert import_strain.main([str(p), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert f"writing {out}: No space left on device; nothing written" in err
    assert not out.exists() and not list((tmp_path / "o").glob(".import-*"))


def test_an_out_that_cannot_be_created_exits_2_before_work(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    p = short_export(tmp_path / "long.csv")
    assert import_strain.main([str(p), "--out", str(blocker / "bag")]) == 2
    assert "cannot create a bag here" in capsys.readouterr().err and blocker.read_text() == "not a folder"


@pytest.mark.parametrize("header,unit_row", [("t;SG1;SG2", "ms;µm/m;µm/m"), ("Time [ms];SG1;SG2", None),
                                             ("time_ms;SG1;SG2", None), ("Zeit (ms);SG1;SG2", "ms;µε;µε")])
def test_time_unit_named_by_the_file_is_used(tmp_path, header, unit_row):
    p = raw_export(tmp_path / "ms.csv", 1000 * T, UE, header=header, unit_row=unit_row)
    assert np.allclose(read_delimited(p).t, T)  # milliseconds read as seconds were a 1000x slower rate


def test_time_unit_contradicting_the_file_is_refused(tmp_path, capsys):
    p = raw_export(tmp_path / "ms.csv", 1000 * T, UE, header="t;SG1;SG2", unit_row="ms;µm/m;µm/m")
    assert import_strain.main([str(p), "--time-unit", "s", "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert "--time-unit s" in err and "'ms'" in err and not (tmp_path / "b").exists()


@pytest.mark.parametrize("unit_row", [None, "s;µm/m;µm/m"])
def test_a_channel_of_only_dropouts_is_refused_naming_it(tmp_path, capsys, unit_row):
    """A dead channel (every cell empty or NaN) was 'largest |value| 0 ... below any gauge's resolution', or
    with a unit row an all-NaN channel in the bag."""
    p = tmp_path / "dead.csv"
    rows = [f"{k * 0.001:.3f};{1500 + k % 7};nan" for k in range(10)]
    p.write_text("\n".join(["t;SG1;SG2", *([unit_row] if unit_row else []), *rows]) + "\n")
    assert import_strain.main([str(p), "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert "channel SG2: all 10 samples are dropouts" in err and "--columns" in err and not (tmp_path / "b").exists()


@pytest.mark.parametrize("unit", ["µV/V", "mm/m", "nm/m"])
def test_a_unit_row_with_an_unknown_unit_is_refused_not_taken_as_the_header(tmp_path, capsys, unit):
    """'µV/V' (quarter bridge, GF 2: 50 for 100 microstrain) was taken as the header row and its numbers as
    microstrain: a factor GF/4 off with exit 0, channels named after the unit."""
    p = raw_export(tmp_path / "uvv.csv", T, 0.5 * (UE - 1500), header="t;SG1;SG2", unit_row=f"s;{unit};{unit}")
    assert import_strain.main([str(p), "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert f"channel SG1: unit {unit!r}" in err and "--unit" in err and not (tmp_path / "b").exists()
    reader = DelimitedReader(p)
    assert reader.names == ["SG1", "SG2"] and reader.units_in_file == [unit, unit]


@pytest.mark.parametrize("args", [["--positions", "nan,3.785"], ["--z", "0.25,inf"]])
def test_non_finite_gauge_positions_exit_2(tmp_path, capsys, args):
    """A NaN position went through the whole import and died in a traceback writing the bag's metadata."""
    p = raw_export(tmp_path / "x.csv", T, UE)
    assert import_strain.main([str(p), *args, "--out", str(tmp_path / "b")]) == 2
    assert f"{args[0]}: not a list of finite numbers" in capsys.readouterr().err and not (tmp_path / "b").exists()


@pytest.mark.parametrize("late", [True, False])
def test_digit_grouping_with_decimal_commas_is_refused_naming_the_line(tmp_path, capsys, late):
    """'1.000' in a decimal-comma export is a thousand microstrain with a grouping dot: it read as 1.0 with exit 0.
    Grouped cells after the first rows stop the import at their line; in the first rows, at the layout."""
    rows = (["0,000;998,5", "0,002;999,0", "0,004;1.000", "0,006;1.001,5"] if late
            else ["0,000;1.534,2", "0,002;1.535,0"])
    p = tmp_path / "grouped.csv"
    p.write_text("Zeit;SG1\ns;µm/m\n" + "\n".join(rows) + "\n", encoding="utf-8")
    out = tmp_path / "b"
    assert import_strain.main([str(p), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "thousands separator" in err and str(p) in err and not out.exists()
    if late:
        assert "grouped.csv:5" in err and "'1.000'" in err
    with pytest.raises(MeasuredDataError, match="thousands separator"):
        read_delimited(p)


@pytest.mark.parametrize("decimal", [",", "."])
def test_quoted_fields_may_hold_the_delimiter(tmp_path, decimal):
    """A spreadsheet's comma-separated export quotes decimal-comma cells: "0,002","1534,2". Split at every comma,
    such a file was refused as 'time does not increase' (or, without a time column, as a dead channel)."""
    cell = (lambda v: f'"{v:.4f}"'.replace(".", ",")) if decimal == "," else (lambda v: f'"{v:.4f}"')
    p = tmp_path / "sheet.csv"
    p.write_text('"Zeit","SG1","SG2"\n' + "".join(",".join(cell(v) for v in (t, *row)) + "\n"
                                                 for t, row in zip(T, UE, strict=True)))
    rec = read_delimited(p)
    assert rec.names == ["SG1", "SG2"] and np.allclose(rec.t, T) and np.allclose(rec.strain, 1e-6 * UE, rtol=1e-12)
    assert DelimitedReader(p).layout.decimal == decimal


@pytest.mark.parametrize("delimiter", [";", ","])
@pytest.mark.parametrize("block_rows", [2, 10_000])  # row by row, and numpy's block parser
def test_a_trailing_delimiter_on_every_line_is_not_a_channel(tmp_path, delimiter, block_rows):
    """Spreadsheets and some DAQ tools end each line with the delimiter ("t;SG1;SG2;"): read as a nameless third
    channel, it was refused as dead (or shifted --positions by one). A row with a value after it is refused."""
    decimal = "," if delimiter == ";" else "."

    def cell(v: float) -> str:
        return f"{v:.4f}".replace(".", decimal)

    p = tmp_path / "trailing.csv"
    p.write_text(f"time_s{delimiter}SG1{delimiter}SG2{delimiter}\n" + "".join(
        delimiter.join(cell(v) for v in (t, *row)) + delimiter + "\n" for t, row in zip(T, UE, strict=True)))
    reader = DelimitedReader(p, block_rows=block_rows)
    rec = read_delimited(p, block_rows=block_rows)
    assert reader.layout.trailing_delimiter and reader.layout.n_fields == 3
    assert rec.names == ["SG1", "SG2"] and np.allclose(rec.t, T) and np.allclose(rec.strain, 1e-6 * UE, rtol=1e-12)
    late = [delimiter.join(cell(v) for v in (0.005 + 0.001 * k, 1534.0, 1948.0)) + delimiter + "\n"
            for k in range(SNIFF_LINES)]  # past the lines the layout is read from
    p.write_text(p.read_text() + "".join(late) + delimiter.join(["9" + decimal + "0", "1", "2", "7"]) + "\n")
    with pytest.raises(MeasuredDataError, match=f"csv:{6 + SNIFF_LINES + 1}: 4 fields where the first data row"):
        read_delimited(p, block_rows=block_rows)


def test_a_column_without_a_name_in_the_header_is_refused(tmp_path):
    """A header with an empty name ("time_s;SG1;;SG3") would give the bag a channel named '' that compare
    cannot match; the file is refused naming the column."""
    p = tmp_path / "blank.csv"
    p.write_text("time_s;SG1;;SG3\n" + "".join(f"{t:.3f};1,0;2,0;3,0\n".replace(".", ",") for t in T))
    with pytest.raises(MeasuredDataError, match="column 2 has no name in the header"):
        read_delimited(p)


def test_an_empty_cell_and_a_space_grouped_one_in_one_block_shift_no_value(tmp_path):
    """numpy's block parser counts the numbers of a whole block: an empty cell (a dropout) on one line and a
    space-grouped '1 534,2' (two numbers) on another filled its size, and without a time column to catch the
    shift every value between them moved one column. Each line must now hold one number per field."""
    p = tmp_path / "shifted.csv"
    rows = ["1534,2;2,5"] * 5 + ["1 534,2;2,5", ";2,4"] + ["1534,2;2,5"] * 5
    p.write_text("SG1;SG2\n" + "\n".join(rows) + "\n")
    with pytest.raises(MeasuredDataError, match="digits grouped by a thousands separator"):
        read_delimited(p, time_column=None, rate_hz=1000.0)


def test_a_unit_in_brackets_after_the_header_name_is_the_channels_unit(tmp_path, capsys):
    """'DMS 1 [mV/V]' with no unit row: the bridge output 0.8121 mV/V was read as 0.8121 microstrain, exit 0
    (1547 microstrain at a quarter bridge, k = 2.1). Other words in brackets are not units; a bracket unit this
    tool does not convert is refused, as in a unit row, and so is one that contradicts the unit row."""
    p = tmp_path / "bracket.csv"
    p.write_text("Zeit [s];DMS 1 [mV/V];DMS 2 (pier 2)\n" + "".join(
        f"{t:.3f};{0.8121 + 1e-4 * k:.4f};{1534.2 + k:.1f}\n".replace(".", ",") for k, t in enumerate(T)))
    reader = DelimitedReader(p)
    assert reader.units_in_file == ["mV/V", None] and reader.names == ["DMS 1 [mV/V]", "DMS 2 (pier 2)"]
    out = tmp_path / "bag"
    assert import_strain.main([str(p), "--out", str(out), "--gauge-factor", "2.1", "--bridge", "quarter"]) == 0
    strain = read_strain(out).strain
    quarter = ChannelUnit("mV/V", 2.1, Bridge.QUARTER).to_strain(np.array([0.8121]))[0]  # units.py's equation
    assert strain[0, 0] == pytest.approx(quarter, rel=1e-12) and quarter == pytest.approx(1549e-6, rel=1e-3)
    assert strain[0, 1] == pytest.approx(1534.2e-6, rel=1e-12)
    p.write_text("t;SG1 [µV/V]\n0,000;1,0\n0,001;1,1\n")
    assert import_strain.main([str(p), "--out", str(tmp_path / "b2")]) == 2
    assert "unit 'µV/V' the file gives is not one this tool converts" in capsys.readouterr().err
    p.write_text("t;SG1 [mV/V]\ns;µm/m\n0,000;1,0\n0,001;1,1\n")
    with pytest.raises(MeasuredDataError, match="its name says 'mV/V' but the unit row says 'µm/m'"):
        DelimitedReader(p)


def test_an_assumed_unit_is_said(tmp_path, capsys):
    """microstrain is the one unit taken without being told (README); the user reads which channels got it."""
    p = tmp_path / "plain.csv"
    rows = "".join(f"{t:.3f};{a:.1f};{b:.1f}\n".replace(".", ",") for t, (a, b) in zip(T, UE, strict=True))
    p.write_text("t;SG1;SG2\n" + rows)
    assert import_strain.main([str(p), "--out", str(tmp_path / "a")]) == 0
    assert "note: no unit in the file, --unit or --meta for SG1, SG2: read as microstrain" in capsys.readouterr().err
    assert import_strain.main([str(p), "--out", str(tmp_path / "b"), "--unit", "microstrain"]) == 0
    assert "note:" not in capsys.readouterr().err
